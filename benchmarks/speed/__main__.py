"""``python -m benchmarks.speed``: the same as ``python -m benchmarks speed``."""

from .cli import main

raise SystemExit(main())
