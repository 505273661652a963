"""The hqp benchmark suite: the experiment of Datas, Chiron & Fourquet (ICARCV 2012).

``python -m benchmarks`` (console script ``hqp-bench``) runs the paper's
seated reaching sequence through every scheme and priority order and writes
``benchmarks/results/report.md`` with figures, per-step data and animations;
``python -m benchmarks calibrate`` tunes the filters toward the captured LI/DI.
Other commands (``speed``, ``playback``) dispatch to their own modules.

Modules: :mod:`~benchmarks.paper` (the paper's numbers), :mod:`~benchmarks.scenario`
(points, placement, conventions), :mod:`~benchmarks.runs` (settings, schemes,
one run), :mod:`~benchmarks.experiment` (all runs and outputs),
:mod:`~benchmarks.figures`, :mod:`~benchmarks.report`,
:mod:`~benchmarks.calibrate`.
"""
