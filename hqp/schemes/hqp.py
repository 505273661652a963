"""The hierarchical QP : strict priorities with joint limits.

Level 0 is hard: the step bounds ``lower ≤ δq ≤ upper`` (joint limits, see
:class:`hqp.StepBounds`). Levels 1..k follow lexicographically (Kanoun et al.
2011): each minimises

    ½‖J_e δq − δX_e‖² + ½ δqᵀ D δq + ½‖w‖²

(equality rows ``e``, the level's SVD filter ``D``, slacks ``w`` of its
inequality rows ``lower ≤ J_I δq − δX_I − w ≤ upper``) subject to the bounds
and to every higher level keeping what it achieved. A last level,
``min ½ δqᵀ W δq``, makes δq unique.

How. In the W metric (``W = L Lᵀ``, ``δq = L⁻ᵀ y``) the cost is Euclidean.
What a level achieves on its equality rows is kept exactly by restricting the
lower levels to the kernel of its projected Jacobian: an orthonormal basis
``Z`` shrinks level by level, as in the analytic stack, so no QP ever sees
linearly dependent equalities (rank-deficient and conflicting stacks are
fine). This holds even when bounds are active: the level's cost depends on δq
only through ``J_e Z u``, so its optimal set is ``{J_e δq = J_e δq*}``.
Inequality rows are carried down as constraints with their optimal slack
fixed. At each level the unconstrained optimum (the analytic stack's step) is
tried first; only when it leaves the bounds does a QP run. Hence, with no
bound active and ``W = I``, ``hqp`` equals ``stack``.

Where it runs. The native executor (default) solves every level exactly in
C++, each bounded level's QP by its own active set warm-started from the
previous step's working set, and hands a level whose active set hits its
iteration cap to the QP back-ends (:mod:`hqp.executors.backend_path`); the
reference executor solves every level exactly in numpy, without warm start
(``docs/mathematics.md`` §4). ``active_set=False`` gives every level's QP to
the back-ends.

QP back-ends: any registered name (``hqp.plugins.available("backend")``), e.g.
``"daqp"`` (:data:`DEFAULT_BACKEND`), ``"proxsuite"`` or ``"qpsolvers:<solver>"``.

When a level's QP fails. The native active set is tried first, then the
back-ends of the fallback chain in order: the scheme's ``backend``, then
those of ``fallback`` (default :data:`DEFAULT_FALLBACK` — ``"daqp"`` then
``"proxsuite"``, those installed, the ``backend`` itself skipped). Each
attempt is named in the level's ``LevelReport.status`` (``"proxsuite:
PROXQP_MAX_ITER_REACHED → daqp: optimal"``). When every one fails at level k,
``on_failure="degrade"`` (default) keeps what levels < k achieved — their
point, then the regularisation over their remaining freedom — reports the
failure in level k's report and sets ``result.status = "degraded"``; the
joint bounds hold in every case. ``on_failure="raise"`` raises
:class:`hqp.errors.NoSolutionFound` instead. Every back-end call has an iteration
budget (and a wall-time budget where the solver has one): an exhausted
budget is a failed attempt.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hqp.concurrency import exclusive_step
from hqp.errors import BackendNotFound, InvalidInputError
from hqp.executors import check_executor
from hqp.executors.constants import NULL_DAMPING, TIE_BREAK
from hqp.executors.native import NativeWarmStart
from hqp.executors.native import run as native_run
from hqp.executors.native import solve_hqp as _native
from hqp.executors.native.run import solve_hqp_levels as _native_levels
from hqp.executors.native.run import solve_on_backends as _native_backends
from hqp.executors.native.step import FusedStep
from hqp.executors.reference.hqp import solve_hqp as _reference
from hqp.filtering import Filter
from hqp.holding import HOLD_ITERATIONS
from hqp.limits import DEFAULT_LIMIT_GAIN, DEFAULT_MAX_JOINT_STEP
from hqp.plugins import make_backend
from hqp.problem import LevelProblem, StepProblem, StepResult
from hqp.qp import QpBackend
from hqp.schemes.base import (
    LINEARITY_FLOOR,
    LINEARITY_RATIO,
    LINEARITY_SHARE,
    LINEARITY_TRIES,
    Scheme,
    _checked_bounds,
)

DEFAULT_BACKEND = "daqp"
"""The default QP back-end, chosen by the robustness benchmark
(``benchmarks/results/robustness.md``): no exception, no degraded step and no
level left to a fallback in 32,000 closed-loop steps on four robots, where
proxsuite needed its fallback on 3 levels and qpsolvers:proxqp on 67; the
median step times of the back-ends are within 4 %. qpsolvers:daqp ties with
daqp on every count, its median step time within the noise of daqp's: daqp
itself is kept, one dependency less (docs/decisions.md)."""

DEFAULT_FILTER = Filter(0.1, 0.1)
"""The filter of the levels that set none (robot-level schemes): continuous,
ε = λ_max = 0.1. Without it a near-singular lower level (σ → 0 of its
projected Jacobian) asks for joint steps up to the trust region (and beyond,
on continuous joints) whose second-order effect moves the met levels above it:
on panda, xarm7, ur5 and kinova, a hand 3 mm from its target ended up to
9 cm off after one step (5 of 120 steps on kinova beyond 1 cm); with this
filter none beyond 1 cm and more progress of the lower level
(docs/decisions.md). ``filter=hqp.Filter()`` asks for none."""

DEFAULT_FALLBACK: tuple[str, ...] = ("daqp", "proxsuite")
"""The back-ends tried after the scheme's own when a level's QP fails, in
this order (those installed; the scheme's back-end is not tried twice)."""

ON_FAILURE = ("degrade", "raise")


def backend_chain(backend: str | QpBackend = DEFAULT_BACKEND,
                  fallback: Sequence[str | QpBackend] | None = None) -> tuple[QpBackend, ...]:
    """The fallback chain: ``backend``, then ``fallback``, as back-end instances.

    Args:
        backend: The first back-end (name or instance).
        fallback: Back-ends tried next, in order (names or instances); None
            for :data:`DEFAULT_FALLBACK` (those installed), ``()`` for none.
            A back-end of the same name as one before it is left out.

    Raises:
        BackendNotFound: A name in ``backend`` or an explicit ``fallback`` is
            not installed.
    """
    chain = [backend if isinstance(backend, QpBackend) else make_backend(backend)]
    if fallback is None:
        # Each default by name: listing every installed back-end would import them
        # all (qpsolvers alone brings in scipy.sparse, about 1 s at a first import).
        fallback = []
        for name in DEFAULT_FALLBACK:
            try:
                fallback.append(make_backend(name))
            except BackendNotFound:  # not installed here: the default chain goes without it
                continue
    elif isinstance(fallback, str | QpBackend):
        raise InvalidInputError(f"fallback must be a sequence of back-ends, got {fallback!r}; "
                                f"write fallback=({fallback!r},)")
    for item in fallback:
        name = item.name if isinstance(item, QpBackend) else str(item)
        if any(b.name == name for b in chain):
            continue
        chain.append(item if isinstance(item, QpBackend) else make_backend(item))
    return tuple(chain)


def _checked_on_failure(on_failure) -> str:
    if on_failure not in ON_FAILURE:
        raise InvalidInputError(f"on_failure must be one of {ON_FAILURE}, got {on_failure!r}")
    return on_failure


def solve_hqp(problem: StepProblem, backend: str | QpBackend = DEFAULT_BACKEND,
              null_damping: float = NULL_DAMPING, warm: NativeWarmStart | None = None,
              active_set: bool = True, executor: str = "native",
              fallback: Sequence[str | QpBackend] | None = None,
              on_failure: str = "degrade") -> StepResult:
    """Solve a hierarchy of levels under the problem's joint bounds, lexicographically.

    Args:
        problem: The step; equality and inequality rows, joint bounds or none.
        backend: QP back-end name or instance, the first of the fallback
            chain (native executor).
        null_damping: μ ≥ 0, weight of ``½ μ ‖δq_free‖²`` in each level's QP,
            ``δq_free`` the part of the step that moves none of the level's
            rows (see :data:`hqp.executors.constants.NULL_DAMPING`); 0 gives
            the exact lexicographic optimum.
        warm: The previous step's ``result.warm`` (native executor), or None.
        active_set: Solve each level's QP by the native active set
            (warm-started, KKT-verified); False: the back-end solves every QP.
        executor: ``"native"`` (default: C++, exact, warm-started; the
            back-end chain only where its active set hits its cap) or
            ``"reference"`` (exact, numpy, no warm start). A filter profile
            without a compiled form runs on the reference executor;
            ``result.executor`` says so.
        fallback: Back-ends tried after ``backend`` when a level's QP fails,
            in order; None for :data:`DEFAULT_FALLBACK`, ``()`` for none (see
            :func:`backend_chain`). A sequence of instances is cheapest.
        on_failure: ``"degrade"`` (default) or ``"raise"`` when every
            back-end fails at a level (see the module docstring).

    Returns:
        The step, with per-level reports including QP status and active
        bounds; ``extras["regularization"]`` reports the last level and
        ``result.warm`` is the next step's warm start. ``result.status`` is
        ``"degraded"`` when a level could not be solved.

    Raises:
        NoSolutionFound: Every back-end failed (``on_failure="raise"``);
            carries the level, the QP, the solvers' statuses and the attempts.
        InvalidInputError: ``executor`` names no executor.
    """
    check_executor(executor)
    mu = _checked_damping(null_damping)
    mode = _checked_on_failure(on_failure)
    if executor == "native":
        chain = (tuple(backend) if isinstance(backend, tuple)
                 else backend_chain(backend, fallback))
        result = _native(problem, mu, chain, mode, warm) if active_set else \
            _native_backends(problem, chain, mu, mode)
        if result is not None:
            return result
        result = _reference(problem, mu)
        result.executor = "reference (a filter profile has no compiled form)"
        return result
    return _reference(problem, mu)


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise InvalidInputError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


def _checked_damping(null_damping) -> float:
    mu = float(null_damping)
    if not (mu >= 0.0 and mu < float("inf")):
        raise InvalidInputError(f"null_damping must be finite and >= 0, got {null_damping!r}")
    return mu


class HqpScheme(Scheme):
    """Hierarchical QP with joint limits as hard constraints (level 0).

    Args:
        robot: The robot (None: matrices only).
        stack: Priority levels; inequality tasks (e.g. ``half_space``)
            allowed at any level.
        W: Joint-space metric of the filter and of the last (regularisation)
            level (see :class:`~hqp.schemes.stack.StackScheme`).
        filter: Default filter for levels that set none; None for
            :data:`DEFAULT_FILTER`, ``hqp.Filter()`` for none.
        limit_gain: ``k_lim`` in (0, 1] of the joint-position bounds.
        dt: Time step [s]; when set, joint speed limits ``|δq| ≤ v_max dt``
            apply too (and acceleration limits with ``a_max``).
        v_max: Speed limits [rad/s], scalar or (nv,); None: the URDF's
            ``<limit velocity>`` (inf where none). Used with ``dt``.
        a_max: Acceleration limits [rad/s²], scalar or (nv,), or None:
            ``|δq − δq_prev| ≤ a_max dt²`` with ``δq_prev`` the previous
            step (:attr:`~hqp.Scheme.dq_prev`, put into the next step's
            bounds). Needs ``dt``.
        max_joint_step: Trust region ``|δq_j| ≤ max_joint_step`` [rad (or m)
            per step] on every tangent coordinate but a free-flyer's
            (revolute, prismatic, continuous, planar, spherical joints),
            added to the box (:data:`hqp.limits.DEFAULT_MAX_JOINT_STEP` =
            0.5); None: none.
        max_base_step: Trust region of a free-flyer base's tangent
            coordinates, ``(translation [m], rotation [rad])`` per step (or
            one value for both); None (default): none (see
            :class:`hqp.StepBounds`).
        joint_limits: False to drop level 0 (then hqp equals stack, with the
            trust region applied as the stack's, by scaling δX).
        backend: A registered QP back-end name or a :class:`hqp.qp.QpBackend`,
            the first of the fallback chain.
        fallback: Back-ends tried next when a level's QP fails (names or
            instances, in order); None for :data:`DEFAULT_FALLBACK`, ``()``
            for none.
        on_failure: ``"degrade"`` (default): when every back-end fails at a
            level, keep what the levels above achieved and return
            ``status="degraded"``; ``"raise"``: raise :class:`hqp.errors.NoSolutionFound`.
        null_damping: μ of the free-motion damping in each QP; 0 for the
            exact lexicographic optimum.
        null_space: Not used by hqp (add a posture task as the last level
            instead); accepted so schemes are interchangeable, must be None.
        active_set: Solve each QP by the native active set, from the previous
            step's working set; False: the back-end solves every QP.
        executor: ``"native"`` (default, the C++ core) or ``"reference"``.
        linearity_ratio: ρ of the predicted-vs-achieved check
            (:data:`hqp.schemes.base.LINEARITY_RATIO` = 1: no checked task ends farther; see
            :class:`~hqp.Scheme`): when a task achieves less than
            ``1 − ρ`` of its predicted error decrease, the δX of the levels
            below it is halved and the step solved again (at most 4 times).
            None: no check (saves two kinematics updates and one task
            evaluation per checked step). Off with ``joint_limits=False``
            (then hqp equals stack).
        linearity_tries: Halvings of that check per step at most
            (:data:`hqp.schemes.base.LINEARITY_TRIES`); when one halving
            removes less than half a task's shortfall, the levels below are
            tried once at rest (scale 0) before the next, and the check stops
            there if that does not help either (if it does, and the next
            halving does not, the step at rest is the answer). When the tasks still disagree,
            ``result.status`` is ``"degraded: linearity check gave up ..."``
            with each level's scale.
        hold: Hold the tasks the step kept met (default True): after the
            step, a Newton projection restores every task that was met before
            it and that the step kept met to first order (the feet, a contact,
            a met inequality) to within :data:`hqp.executors.constants.HOLD_TOLERANCE`,
            under the same joint bounds, and folds it into ``result.dq``
            (:mod:`hqp.holding`); a held task it cannot restore is named in
            ``result.status`` (``"degraded: not held: ..."``). Off with
            ``joint_limits=False`` (then hqp equals stack).
        hold_iterations: Newton projections per step at most
            (:data:`hqp.holding.HOLD_ITERATIONS`).
        time_budget: Wall time [s] after which the step starts no more
            re-solve of the linearity check nor projection of the holding,
            and returns the best step found, ``status`` ``"degraded: budget
            ..."`` when that left a task not held or the check unfinished;
            None (default): the counts above bound the work instead (a wall
            clock makes the step depend on the machine's load).

    Attributes:
        warm: The :class:`~hqp.executors.native.NativeWarmStart` of the next step.
    """

    name = "hqp"
    linear_in_dx = True
    takes_bounds = True
    takes_null_space = False

    def __init__(self, robot, stack=None, *, W=None, filter=None,
                 limit_gain=DEFAULT_LIMIT_GAIN, dt=None, v_max=None, a_max=None,
                 max_joint_step=DEFAULT_MAX_JOINT_STEP, max_base_step=None,
                 joint_limits: bool = True,
                 backend=DEFAULT_BACKEND, null_damping: float = NULL_DAMPING, null_space=None,
                 active_set: bool = True, executor: str = "native",
                 fallback: Sequence[str | QpBackend] | None = None,
                 on_failure: str = "degrade", linearity_ratio: float | None = LINEARITY_RATIO,
                 linearity_tries: int = LINEARITY_TRIES, hold: bool = True,
                 hold_iterations: int = HOLD_ITERATIONS, time_budget: float | None = None):
        if null_space is not None:
            raise InvalidInputError("the hqp scheme takes no null_space term; put a posture "
                                    "task in the last level instead")
        super().__init__(robot, stack, W=W, filter=DEFAULT_FILTER if filter is None else filter,
                         executor=executor)
        if robot is not None:
            self.set_step_limits(limit_gain=limit_gain, dt=dt, v_max=v_max, a_max=a_max,
                                 max_joint_step=max_joint_step, max_base_step=max_base_step)
        self.joint_limits = bool(joint_limits)
        if not joint_limits:
            self.takes_bounds = False  # no level 0: the analytic treatment
        self.backend = make_backend(backend)
        self.backends = backend_chain(self.backend, fallback)
        self.on_failure = _checked_on_failure(on_failure)
        self.null_damping = _checked_damping(null_damping)
        self.active_set = bool(active_set)
        if linearity_ratio is not None and not (0.0 < float(linearity_ratio) < math.inf):
            raise InvalidInputError(f"linearity_ratio must be > 0 (or None for no check), got "
                                    f"{linearity_ratio!r}")
        # Without level 0 hqp is the analytic stack, step for step: no check either.
        self.linearity_ratio = (None if linearity_ratio is None or not joint_limits
                                else float(linearity_ratio))
        self.linearity_tries = _count(linearity_tries, "linearity_tries")
        self.hold = bool(hold) and self.joint_limits
        self.hold_iterations = _count(hold_iterations, "hold_iterations")
        if time_budget is not None and not (float(time_budget) > 0.0):
            raise InvalidInputError(f"time_budget must be > 0 [s] (or None for none), got "
                                    f"{time_budget!r}")
        self.time_budget = None if time_budget is None else float(time_budget)
        self._fused: FusedStep | None = None  # built by prepare(), or at the first step
        self._kept: native_run.KeptHqp | None = None  # the pipeline step's cascade
        if (robot is not None and self.time_budget is None
                and FusedStep.evaluates(self)):
            self._prepare()  # unguarded: the scheme is not shared yet, as the binding above

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_fused"] = None  # C++ state: rebuilt at the copy's first step
        state["_kept"] = None  # the last pipeline step's, of no use to another
        return state

    @exclusive_step  # the fused step's C++ state is the scheme's (hqp.concurrency)
    def prepare(self) -> str:
        """Build the scheme's fused native step now, so that no :meth:`step` builds it.

        The fused step (:mod:`hqp.executors.native.step`: the C++ step object,
        its copy of the robot's model, the self_collision pairs' evaluator, the
        holding's settings) is one-time work of a few milliseconds on a
        humanoid. The constructor calls this when the stack is one the fused
        step evaluates and no :attr:`time_budget` is set (telling so builds
        nothing: :meth:`FusedStep.evaluates`); for any other stack the
        constructor builds nothing, and the first step finds out as before.
        The fused step is built for the layout, the step limits, ``executor``,
        ``joint_limits``, ``active_set`` and the metric as they are: after a
        change to one of them (e.g. :meth:`set_step_limits`), or on a copy or
        unpickled scheme, the next step builds it again unless this is called
        first. When it is built changes no step's numbers.

        Returns:
            "" when the steps may take the fused path; otherwise why they run
            the Python pipeline (a task or filter the core does not evaluate,
            the settings; the steps of a scheme with a :attr:`~hqp.Scheme.timer`
            or a :attr:`time_budget` always run it).

        Raises:
            ConcurrentUseError: The scheme, its robot or a task is in use in another thread.
        """
        return self._prepare()

    def _prepare(self) -> str:
        """:meth:`prepare` without the guards (the caller holds them, or owns the scheme)."""
        if self.robot is None:
            return "no robot (the scheme solves matrices only)"
        fused = self._fused
        if fused is None or not fused.current(self):
            fused = self._fused = FusedStep.of(self, LINEARITY_FLOOR, LINEARITY_SHARE)
        if fused.reason:
            return fused.reason
        fused.prepared(self)  # the holding's settings and the geometry, as a step hands them
        return ""

    def step(self, q: np.ndarray) -> StepResult:
        """See :meth:`hqp.Scheme.step` (same contract, same errors).

        Once the scheme has a fused step (:mod:`hqp.executors.native.step`),
        its :meth:`~hqp.executors.native.step.FusedStep.guarded_step` takes the
        step whole: the same guards, checks and result as ``Scheme.step``,
        without the pipeline's dispatch around the native call.
        """
        fused = self._fused
        if fused is None or fused.reason:
            return Scheme.step(self, q)
        return fused.guarded_step(self, q)

    def _fused_step(self) -> FusedStep | None:
        """The fused native step (:mod:`hqp.executors.native.step`) when this step may take it.

        Built again when the layout, the step limits, the executor,
        ``joint_limits``, ``active_set`` or the metric changed; None with a
        :attr:`~hqp.Scheme.timer` or a :attr:`time_budget` (the pipeline
        times its phases and checks the clock), or when the stack has a task
        or filter the core does not evaluate (``self._fused.reason`` says
        which).
        """
        if self.timer is not None or self.time_budget is not None or self.robot is None:
            return None
        fused = self._fused
        if fused is None or not fused.current(self):
            fused = self._fused = FusedStep.of(self, LINEARITY_FLOOR, LINEARITY_SHARE)
        return None if fused.reason else fused

    def bounds(self, q):
        """The joint step bounds at ``q`` (level 0), or ``(None, None)``.

        The acceleration bound starts from :attr:`~hqp.Scheme.dq_prev`, the
        previous step: it enters the assembled problem's bounds, so
        :meth:`solve` stays a function of its arguments.
        """
        if self.step_bounds is None or not self.joint_limits:
            return None, None
        return _checked_bounds(self.step_bounds, self.robot)(q, self.dq_prev)

    def solve_projection(self, problem: StepProblem, warm: object = None) -> StepResult:
        """A holding projection: :meth:`solve` with a smaller free-motion damping.

        The damping is at most :data:`~hqp.executors.constants.TIE_BREAK`.
        The projection's corrections are small and its last level is the
        minimum-norm regularisation, so the damping the step's QPs need is not
        needed here; at the step's μ = 1e-3 a level with active bounds leaves
        ~1e-3 of the error, which would cost a second projection. ``warm``:
        the ``result.warm`` of a projection of the same shape in the same
        step (None: cold); the answer is the cold one (:meth:`solve`).
        """
        if self.executor != "native" or not isinstance(warm, NativeWarmStart):
            warm = None  # the other executors' projections start cold
        return solve_hqp(problem, self.backends, min(self.null_damping, TIE_BREAK), warm,
                         self.active_set, self.executor, on_failure=self.on_failure)

    def solve_checked_levels(self, levels: list[LevelProblem], lower: np.ndarray | None,
                             upper: np.ndarray | None, joint_names: tuple[str, ...],
                             warm: object = None) -> StepResult | None:
        """:meth:`solve` of the levels' problem, that problem built at its first read.

        For :func:`hqp.solve_levels`: the identity metric, the arguments checked
        (:func:`hqp.problem.check_levels`, :func:`hqp.problem.check_step_arguments`).
        The result is :meth:`solve`'s on ``StepProblem.from_levels(levels,
        lower=lower, upper=upper, joint_names=joint_names)``, bit for bit.

        Returns:
            The step, or None where :meth:`solve` takes another path (the
            reference executor, ``active_set=False``, a filter profile without
            a compiled form): the caller builds the problem and calls :meth:`solve`.
        """
        if self.executor != "native" or not self.active_set:
            return None
        return _native_levels(levels, lower, upper, joint_names, self.null_damping,
                              self.backends, self.on_failure, warm)

    def _solve_step(self, problem: StepProblem, warm: object) -> StepResult:
        """:meth:`solve`, kept for the linearity check's re-solves when it may run.

        The native cascade is kept (:class:`hqp.executors.native.run.KeptHqp`):
        a re-solve starts at the first level whose δX factor changed, as the
        fused step's does, so the pipeline and the fused step agree to rounding.
        """
        self._kept = None
        if (self.linearity_ratio is None or self.executor != "native" or not self.active_set
                or problem.q is None):
            return self.solve(problem, warm)
        kept = native_run.KeptHqp.of(problem, self.null_damping, self.backends,
                                     self.on_failure, warm)
        if kept is None:  # a filter profile without a compiled form
            return self.solve(problem, warm)
        self._kept = kept
        return kept.solve()

    def _solve_again(self, problem: StepProblem, scaled: StepProblem, factors: list[float],
                     warm: object) -> StepResult:
        """A re-solve of the kept step (:meth:`_solve_step`) from the first level it changes."""
        kept = self._kept
        if kept is None or kept.problem is not problem:
            return self.solve(scaled, warm)
        return kept.again(scaled, factors, warm)

    def solve(self, problem: StepProblem, warm: object = None) -> StepResult:
        """The step of ``problem`` from the warm start ``warm`` (a previous ``result.warm``)."""
        if self.executor == "native":
            warm = warm if isinstance(warm, NativeWarmStart) else None
        else:
            warm = None  # the reference executor starts cold
        return solve_hqp(problem, self.backends, self.null_damping, warm, self.active_set,
                         self.executor, on_failure=self.on_failure)
