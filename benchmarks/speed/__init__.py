"""Per-step speed benchmark: hqp's schemes beside placo and pink.

``python -m hqp_benchmarks speed`` times, in one process, the wall and CPU time of a
step (solve plus integrate) of every solver on the same moving targets, and writes
``speed.md``, ``speed.csv``, ``speed_profile.csv``, ``speed_humanoid.csv`` and
``speed_hierarchies.csv`` to the results folder; ``speed.md`` says what each table
measured (problems, solvers and their settings, timing).

Modules, one job each: :mod:`.problems` (tasks and targets; :mod:`.chain` the generated
chain), :mod:`.runners` (one solver stepping along a problem; :mod:`.look_at` pink's gaze
task), :mod:`.solvers` (which solvers run, with their settings), :mod:`.timing` (warm-up,
then interleaved timed blocks with the collector off), :mod:`.floor` (hqp's native work
alone), :mod:`.batch` (:func:`hqp.step_batch`), :mod:`.profile` (phases and cProfile),
:mod:`.humanoid` (the standing Talos), :mod:`.hierarchies` (``hqp.solve_levels`` on
random hierarchies), :mod:`.tables` and :mod:`.report` (the files), :mod:`.console` and
:mod:`.cli` (``main(argv)``); the placo and pink drivers, the machine info and the robot
set-ups come from :mod:`hqp_benchmarks.common`.
"""

from .cli import main, parse_args

__all__ = ["main", "parse_args"]
