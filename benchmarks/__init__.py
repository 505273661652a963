"""The hqp benchmark suite: the experiment of Datas, Chiron & Fourquet (ICARCV 2012).

``python -m hqp_benchmarks`` (console script ``hqp-bench``) runs the paper's
seated reaching sequence through every scheme and priority order and writes
``benchmarks/results/report.md`` with figures, per-step data and animations;
``python -m hqp_benchmarks calibrate`` tunes the filters toward the captured LI/DI.
Every study (``speed``, ``playback``, ``robustness``, ...) is an argparse
sub-command it registers itself (:mod:`~hqp_benchmarks.common.cli`).

One sub-package per study: :mod:`~hqp_benchmarks.paper` (the paper's experiment and
its calibration), :mod:`~hqp_benchmarks.playback` (motion-capture play-back),
:mod:`~hqp_benchmarks.human`, :mod:`~hqp_benchmarks.speed`,
:mod:`~hqp_benchmarks.robustness`; shared tools in :mod:`~hqp_benchmarks.common` (the CLI,
tables, machine info, parallel runs, the placo and pink drivers, the example robots).
"""
