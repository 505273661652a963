"""``python -m hqp_benchmarks.human``: see :mod:`hqp_benchmarks.human`."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
