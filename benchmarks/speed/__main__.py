"""``python -m hqp_benchmarks.speed``: the same as ``python -m hqp_benchmarks speed``."""

from .cli import main

raise SystemExit(main())
