"""Per-step speed benchmark: hqp's schemes beside placo and pink.

``python -m hqp_benchmarks speed`` (or ``python -m hqp_benchmarks.speed``) times, in one
process and on one problem, the wall time of a step — solve plus integrate —
of every solver, and writes ``speed.md`` and ``speed.csv`` (plus
``speed_profile.csv``) to the results folder.

The problem
    The manikin (23 dof) tracks a moving reach: the right palm follows a slow
    3-D figure (0.1 m, 400 steps a lap), the right hand's orientation swings
    about a moving axis (up to ~0.5 rad) and the head looks at the hand
    target (its gaze target glides there from straight ahead during the
    first :data:`GAZE_RAMP` steps, inside the warm-up). Three strict
    levels: translation (3 rows), orientation (3) and gaze (3), joint
    limits on. Every solver sees the same target sequence;
    each step asks for the next sample with gain 1 (tracking). A second
    variant swings the orientation :data:`SWING_AT_LIMITS` times wider, which
    keeps the forearm and wrist at their limits (``hqp`` then solves QPs in
    most steps).

The solvers
    * ``global``, ``stack`` (joint limits through the null-space term
      :class:`hqp.JointLimitAvoidance`, the only way these schemes know them)
      and ``hqp`` (joint limits as hard bounds, ``k_lim = 0.5``) on its default
      QP back-end and on every other installed one.
    * ``placo (via hqp)``: the ``"placo"`` scheme, if installed.
    * ``placo``: placo's own ``KinematicsSolver`` driven directly: position
      task hard, orientation and gaze tasks soft with weights 0.1 and 0.01,
      joint limits on, ``update_kinematics()`` + ``solve(True)`` per step.
      The gaze (2 rows: no roll row) is a position task on a point fixed on
      the sight axis at the target's distance (moved there before each step,
      outside the timed region), masked to the two directions normal to the
      line of sight, as in hqp's placo scheme: placo's axis-align task leaves
      the eye's own motion out of its Jacobian, and with the target
      0.65–0.8 m from the eyes its gaze diverged on the swing ×3 (118°). A
      regularisation task (1e-4) is added.
    * ``pink``: ``pink.solve_ik`` with one weighted QP: a ``FrameTask`` on
      ``right_palm`` with position and orientation costs (``right_palm`` has
      the axes of ``right_hand``, so one frame task carries both the
      translation and the orientation task), and :class:`LookAtTask`, a small
      pink task written here with the same three rows as hqp's ``gaze``
      (sight axis on the target plus head roll), because pink has no gaze
      task; costs 1, 0.32 and 0.1 (the square roots of the placo weights);
      ``ConfigurationLimit`` (gain 0.5, as hqp); ``dt = 1`` so the velocity
      is the step; solvers daqp and proxqp at their default settings
      (``safety_break=False``: ProxQP's default tolerance lets q leave its
      limits by ~1e-6 rad, which pink's next check would raise on).

Timing
    ``time.perf_counter_ns`` around the step only (targets are set outside),
    and this thread's CPU clock around the same interval (it leaves out the
    time the process was descheduled, which dominates the wall p95 on a
    loaded machine); the garbage collector is off while timing. After a warm-up, the steps
    are split into blocks and the solvers run their blocks interleaved, in
    a new random order each round, so that slow phases of a shared machine
    spread over all solvers. Medians and 95th percentiles over all timed
    steps. The tracking error (position, orientation, gaze) is sampled every
    few steps, outside the timing, to show that every solver tracks.

A third problem of the main table: a 7-dof arm (example-robot-data's Panda,
fingers locked), hand translation and orientation along the same figure and
a posture. For every case, hqp's floor: its native step call and its
cascade timed alone on the case's own steps (:mod:`.floor`); and the
throughput of :func:`hqp.step_batch` on manikin schemes on 1 and 2 threads
(:mod:`.batch`).

Also: growth with the number of levels (1 to 6 on the manikin) and of dof
(manikin 23, Talos reduced 32, a generated 60-dof serial chain), and a
profile of ``stack`` and ``hqp``: where the time goes per phase, from the
schemes' timing hook (``scheme.timer = hqp.StepTimer()``), and cProfile's
top entries.

Modules, one job each: :mod:`.problems` (tasks and targets; :mod:`.chain`
the generated chain), :mod:`.runners` (one solver stepping along a problem;
:mod:`.look_at` pink's gaze task), :mod:`.solvers` (which solvers run, with
their settings), :mod:`.timing` (the measurement), :mod:`.floor`, :mod:`.batch`,
:mod:`.profile`,
:mod:`.tables`, :mod:`.report` (the files),
:mod:`.console` and :mod:`.cli` (``main(argv)``); the placo and pink drivers, the
machine info and the Talos set-up come from :mod:`hqp_benchmarks.common`.
"""

from .cli import main, parse_args

__all__ = ["main", "parse_args"]
