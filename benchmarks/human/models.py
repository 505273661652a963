"""Models of human-likeness: how a captured reach is simulated on the manikin.

Every model gets the played-back posture at onset, the played-back hand pose
(TCP position, hand orientation) at offset, the reach target (the gaze
shifts onto it from where the played-back head looks at onset) and the
captured duration (one step per capture sample, ``dt`` = the capture's
period, so the hqp and placo schemes hold the joint speed limits), and
returns the hand
path, the hand orientations and the joint trajectory. The registry
:data:`MODELS` holds, by name:

* the schemes with the paper's trajectories (straight TCP line and
  orientation geodesic on a minimum-jerk law, the filters deciding where the
  hand leaves them) and the capture-fit filters: ``stack-1`` … ``stack-4``
  (the paper's priority orders; ``stack-2`` is *the paper's model with the
  capture-fit filters*), ``hqp`` and ``global`` (case 2), ``placo`` (when
  installed);
* ``paper``: the paper's model (stack, case 2) with the paper-fit filters;
  free parameters ε_T, ε_O (λ_T, λ_O held);
* ``inertia``: stack case 2 with the joint metric W = M(q);
* ``pull``: closed loop toward the end pose only (targets held at the end
  pose from the first step; no trajectory); free parameter: the task gain;
* ``joint-mj``: joint-space minimum jerk from the start posture to the
  predicted end posture (no task control at all; with the inertia criterion
  it is the ``end-posture`` model's path);
* ``comfort`` (proposed): the paper's model with a joint-range comfort
  potential in the null space (:class:`hqp.JointLimitAvoidance`, gradient of
  Σ((q − q̄)/range)²), which pulls the redundant arm toward mid-range
  postures as people do; free parameter: its gain;
* every model of the entry-point group ``hqp.human_models``
  (:mod:`hqp.human.models`: ``geodesic``, ``torque-change``, ``composite``,
  ``end-posture``, and any a plugin adds), given the end hand pose and, for
  a model that needs an end posture (its ``needs_end_posture``, default
  True), the end posture *predicted* from that hand pose by the
  ``end-posture`` model's criterion
  (:func:`hqp.human.models.end_posture.predict_end_posture`, inertia
  criterion: nothing fitted, so nothing of the test participant leaks in);
  a plugin's optional ``grid`` (the parameter points its own fit tries: the
  composite's weights on the simplex) is fitted and cross-validated like the
  grids above.

``posture-prior`` (:attr:`Model.trained`) is fitted on a training
participant and not otherwise: the end posture closest to the prior of that
participant's played-back end postures (per task) that reaches the end hand
pose, joint minimum jerk to it; with ``--fit`` on two or more participants
the sweep runs it on each test participant with the other's prior;
``grouped-prior`` (``commanded-torque-change-prior``) is the ``grouped``
(``commanded-torque-change``) plugin's path to that end posture.

No ranked model reads the played-back end posture ``reach.q[-1]``: the
end hand pose comes from ``reach.palm[-1]`` and ``reach.palm_rotation[-1]``.
The *oracles* (``oracle-joint-mj``, ``oracle-geodesic``,
``oracle-torque-change``, ``oracle-composite``; :attr:`Model.oracle`) are
the same models given the played-back end posture, at their default
parameters: they show what the path model does once the end posture is
right, and the report keeps them out of the ranking and the verdict.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import hqp
import hqp.human
from hqp.human.simulate import Movement, Waypoint, reach, simulate
from hqp.human.trajectories import hold_trajectory

from ..paper.runs import RunSpec, Settings, build_scheme, level_filters, load_settings
from ..paper.scenario import Tasks
from .capture import HAND, PALM, CapturedReach, gaze_task

#: The paper's priority orders (as in :data:`hqp_benchmarks.paper.CASES`).
CASES = {1: ("translation", "gaze", "orientation"), 2: ("gaze", "translation", "orientation"),
         3: ("gaze", "orientation", "translation"), 4: ("orientation", "gaze", "translation")}


# --------------------------------------------------------------- settings shim


@dataclass
class Simulated:
    """A simulated reach.

    Attributes:
        position: TCP path [m], (k, 3), manikin world.
        rotation: Hand orientations, (k, 3, 3).
        q: Joint trajectory [rad], (k, nq).
    """

    position: np.ndarray
    rotation: np.ndarray
    q: np.ndarray


@dataclass(frozen=True)
class Model:
    """One model of a reach.

    Attributes:
        name: Registry key.
        description: One line for the report.
        run: ``run(robot, reach, **params) -> Simulated``.
        params: Default free parameters (name -> value).
        grid: Values tried by the fit: name -> values (every combination), or
            the points themselves (a tuple of name -> value dicts, e.g. a
            simplex of weights); empty: nothing to fit.
        requires: A module the model needs (e.g. ``"placo"``), or None.
        oracle: The model reads the played-back end posture (an upper
            bound on its path model, not a prediction): reported, never
            ranked.
        trained: The model only runs with parameters fitted on training
            participants (given by the sweep; no default run).
    """

    name: str
    description: str
    run: Callable[..., Simulated]
    params: dict[str, float] = field(default_factory=dict)
    grid: dict[str, tuple[float, ...]] | tuple[dict[str, float], ...] = field(
        default_factory=dict)
    requires: str | None = None
    oracle: bool = False
    trained: bool = False

    @property
    def available(self) -> bool:
        """Whether :attr:`requires` is importable."""
        return self.requires is None or importlib.util.find_spec(self.requires) is not None

    def simulate(self, robot: hqp.Robot, reach_: CapturedReach, **params: float) -> Simulated:
        """Run the model with its defaults overridden by ``params``.

        Raises:
            hqp.errors.InvalidInputError: A parameter the model does not have.
        """
        unknown = sorted(set(params) - set(self.params))
        if unknown:
            raise hqp.errors.InvalidInputError(
                f"model {self.name!r} has no parameters {unknown}; its "
                                        f"parameters are {sorted(self.params)}")
        return self.run(robot, reach_, **{**self.params, **params})


# ---------------------------------------------------------------- helpers
def make_tasks(hand: str, target: np.ndarray, gain: float = 1.0) -> Tasks:
    """Translation (palm), orientation (hand) and gaze (head, on ``target``) tasks."""
    return Tasks(
        translation=hqp.make_task("translation", PALM.format(side=hand), gain=gain,
                                  label="translation"),
        orientation=hqp.make_task("orientation", HAND.format(side=hand), gain=gain,
                                  label="orientation"),
        gaze=gaze_task(target, label="gaze"),
    )


def _ends(robot: hqp.Robot, r: CapturedReach) -> tuple[Waypoint, Waypoint]:
    # The played-back hand pose at onset and offset, never the end posture.
    return (Waypoint("onset", r.palm[0].copy(), r.palm_rotation[0].copy()),
            Waypoint("offset", r.palm[-1].copy(), r.palm_rotation[-1].copy()))


#: Predicted end postures, by reach (start posture and end hand pose): the
#: models of one reach share one prediction instead of solving it again.
_PREDICTED: dict[bytes, np.ndarray] = {}


def predicted_end_posture(robot: hqp.Robot, r: CapturedReach) -> np.ndarray:
    """The end posture (nq,) [rad] predicted from the reach's end hand pose.

    The ``end-posture`` model's inertia criterion
    (:func:`hqp.human.models.end_posture.predict_end_posture`) from the
    played-back posture at onset to the played-back palm position and hand
    rotation at offset; ``r.q[-1]`` is not read.

    Raises:
        hqp.human.models.ModelFailed: No posture reaches the hand pose.
    """
    from hqp.human.models import ReachProblem
    from hqp.human.models.end_posture import predict_end_posture

    key = b"".join(np.ascontiguousarray(a, float).tobytes() for a in (
        r.q[0], r.palm[-1], r.palm_rotation[-1], robot.lower, robot.upper)) + \
        r.spec.hand.encode() + ",".join(r.arm).encode()
    if key not in _PREDICTED:
        if len(_PREDICTED) > 64:  # one worker sees one reach at a time
            _PREDICTED.clear()
        problem = ReachProblem(robot=robot, q0=r.q[0], duration=r.steps / r.rate,
                               dt=1.0 / r.rate, hand=r.spec.hand, position=r.palm[-1],
                               rotation=r.palm_rotation[-1], task=r.spec.task,
                               joints=list(r.arm) or None)
        _PREDICTED[key] = predict_end_posture(problem, "inertia")
    return _PREDICTED[key].copy()


def _paper_movement(robot: hqp.Robot, r: CapturedReach, tasks: Tasks) -> Movement:
    start, end = _ends(robot, r)
    return reach(start, end, translation=tasks.translation, orientation=tasks.orientation,
                 gaze=tasks.gaze, gaze_from=r.gaze_start, steps=r.steps, name="reach")


def _record(robot: hqp.Robot, scheme, movement: Movement, r: CapturedReach,
            tasks: Tasks) -> Simulated:
    rec = simulate(robot, scheme, movement, r.q[0], dt=1.0 / r.rate, settle_max_steps=0,
                   tcp=tasks.translation, hand=tasks.orientation, gaze=tasks.gaze,
                   global_tasks=[tasks.translation, tasks.orientation, tasks.gaze])
    rows = rec.rows(0)
    return Simulated(rec.hand_position[rows], rec.hand_rotation[rows], rec.q[rows])


def _levels(tasks: Tasks, case: int, settings: Settings) -> list[hqp.Level]:
    filters = level_filters(settings)
    return [hqp.Level([tasks.by_name(n)], filter=filters[n], name=n) for n in CASES[case]]


# ------------------------------------------------------------------ models
def _scheme_model(scheme: str, case: int | None, settings: str = "capture",
                  metric: str | None = None) -> Callable[..., Simulated]:
    def run(robot: hqp.Robot, r: CapturedReach, **params: float) -> Simulated:
        s = load_settings(settings)
        if metric is not None:
            s = s.replace(metric=metric)
        if "eps_t" in params:
            s = s.replace(translation={"threshold": params["eps_t"],
                                       "max_damping": s.translation.max_damping},
                          orientation={"threshold": params["eps_o"],
                                       "max_damping": s.orientation.max_damping})
        tasks = make_tasks(r.spec.hand, r.target)
        spec = RunSpec(scheme, case if case is not None else s.placo_case
                       if scheme == "placo" else None)
        sch = build_scheme(spec, robot, tasks, s, r.q[0], dt=r.dt)
        return _record(robot, sch, _paper_movement(robot, r, tasks), r, tasks)

    return run


def _pull(robot: hqp.Robot, r: CapturedReach, *, gain: float) -> Simulated:
    s = load_settings("capture")
    tasks = make_tasks(r.spec.hand, r.target, gain=gain)
    _, end = _ends(robot, r)
    move = Movement("reach", [hold_trajectory(tasks.translation, end.position, r.steps),
                              hold_trajectory(tasks.orientation, end.rotation, r.steps),
                              hold_trajectory(tasks.gaze, r.target, r.steps)])
    null = hqp.PostureAttraction(r.q[0], s.posture_gain) if s.posture_gain > 0 else None
    sch = hqp.make_scheme("stack", robot, hqp.Stack(_levels(tasks, 2, s)), null_space=null)
    return _record(robot, sch, move, r, tasks)


def _joint_minimum_jerk(robot: hqp.Robot, r: CapturedReach, given_end: bool = False
                        ) -> Simulated:
    t = np.linspace(0.0, 1.0, r.steps + 1)
    law = 10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5
    end = r.q[-1] if given_end else predicted_end_posture(robot, r)
    dq = robot.difference(r.q[0], end)
    q = np.array([robot.integrate(r.q[0], s * dq) for s in law])
    palm, hand = PALM.format(side=r.spec.hand), HAND.format(side=r.spec.hand)
    pos = np.array([robot.frame_pose(qk, palm).translation for qk in q])
    rot = np.array([robot.frame_pose(qk, hand).rotation for qk in q])
    return Simulated(pos, rot, q)


def _posture_prior(robot: hqp.Robot, r: CapturedReach, *, prior: Any = None) -> Simulated:
    from hqp.human.models import ReachProblem, minimum_jerk_trajectory
    from hqp.human.models.end_posture import predict_end_posture

    if prior is None:
        raise hqp.errors.InvalidInputError(
            "posture-prior needs a prior fitted on training participants: run the benchmark "
            "with --fit on two or more participants")
    problem = ReachProblem(robot=robot, q0=r.q[0], duration=r.steps / r.rate, dt=1.0 / r.rate,
                           hand=r.spec.hand, position=r.palm[-1], rotation=r.palm_rotation[-1],
                           task=r.spec.task, joints=list(r.arm) or None)
    q = minimum_jerk_trajectory(problem, predict_end_posture(problem, "prior", prior))
    palm, hand = PALM.format(side=r.spec.hand), HAND.format(side=r.spec.hand)
    pos = np.array([robot.frame_pose(qk, palm).translation for qk in q])
    rot = np.array([robot.frame_pose(qk, hand).rotation for qk in q])
    return Simulated(pos, rot, q)


def _comfort(robot: hqp.Robot, r: CapturedReach, *, gain: float) -> Simulated:
    s = load_settings("capture")
    tasks = make_tasks(r.spec.hand, r.target)
    sch = hqp.make_scheme("stack", robot, hqp.Stack(_levels(tasks, 2, s)),
                          null_space=hqp.JointLimitAvoidance(gain))
    return _record(robot, sch, _paper_movement(robot, r, tasks), r, tasks)


def _registry() -> dict[str, Model]:
    out: dict[str, Model] = {}
    for case in CASES:
        extra = " (= the paper's model with the capture-fit filters)" if case == 2 else ""
        out[f"stack-{case}"] = Model(
            f"stack-{case}", f"stack scheme, priority case {case} "
            f"({'/'.join(n[0].upper() for n in CASES[case])}), straight line + geodesic on "
            f"minimum jerk, capture-fit filters{extra}", _scheme_model("stack", case))
    out["hqp"] = Model("hqp", "hqp scheme (joint limits as hard constraints), case 2, "
                       "capture-fit filters", _scheme_model("hqp", 2))
    out["global"] = Model("global", "global scheme (one filtered pseudoinverse of all tasks), "
                          "capture-fit filter", _scheme_model("global", None))
    out["placo"] = Model("placo", "placo (outside comparator), case 2: the gaze level and the "
                         "joint limits hard, translation and orientation soft",
                         _scheme_model("placo", None), requires="placo")
    out["paper"] = Model("paper", "the paper's model: stack case 2, straight line + geodesic on "
                         "minimum jerk, paper-fit filters (ε_T, ε_O free; λ_T 0.6, λ_O 1.0)",
                         _scheme_model("stack", 2, "paper"),
                         params={"eps_t": 0.5, "eps_o": 2.2},
                         grid={"eps_t": (0.3, 0.5, 0.7), "eps_o": (1.8, 2.2, 2.6)})
    out["inertia"] = Model("inertia", "stack case 2 with the inertia metric W = M(q), "
                           "capture-fit filters", _scheme_model("stack", 2, metric="inertia"))
    out["pull"] = Model("pull", "closed-loop pull toward the end pose only (held targets, task "
                        "gain free), stack case 2, capture-fit filters", _pull,
                        params={"gain": 0.05}, grid={"gain": (0.05, 0.1, 0.2, 0.5)})
    out["joint-mj"] = Model("joint-mj", "joint-space minimum jerk from the start posture to the "
                            "predicted end posture (inertia criterion: the end-posture model's "
                            "path)", lambda robot, r: _joint_minimum_jerk(robot, r))
    out["comfort"] = Model("comfort", "proposed: the paper's model (stack case 2, capture-fit "
                           "filters) with a joint-range comfort potential in the null space "
                           "(gain free)", _comfort, params={"gain": 0.05},
                           grid={"gain": (0.01, 0.05, 0.2, 0.5)})
    out.update(_plugin_models())
    out["posture-prior"] = Model(
        "posture-prior", "end posture from the posture prior fitted on the training "
        "participant's played-back end postures (per task), joint minimum jerk to it",
        _posture_prior, params={"prior": None}, trained=True)
    out["oracle-joint-mj"] = Model(
        "oracle-joint-mj", "oracle (not ranked): joint-space minimum jerk to the played-back "
        "end posture", lambda robot, r: _joint_minimum_jerk(robot, r, given_end=True),
        oracle=True)
    return out


def _plugin_models() -> dict[str, Model]:
    """The models registered under ``hqp.human_models``, wrapped for a captured reach."""
    from hqp.human.models import ReachProblem, load_models

    def wrap(model, given_end: bool = False, prior_end: bool = False
             ) -> Callable[..., Simulated]:
        needs = bool(getattr(model, "needs_end_posture", True))

        def run(robot: hqp.Robot, r: CapturedReach, **params: Any) -> Simulated:
            if prior_end:  # the end posture of the posture-prior model
                q1 = _posture_prior(robot, r, prior=params.pop("prior")).q[-1]
            else:
                q1 = (r.q[-1] if given_end else predicted_end_posture(robot, r)) if needs \
                    else None
            problem = ReachProblem(robot=robot, q0=r.q[0], duration=r.steps / r.rate,
                                   dt=1.0 / r.rate, hand=r.spec.hand, q1=q1,
                                   position=r.palm[-1], rotation=r.palm_rotation[-1],
                                   task=r.spec.task, joints=list(r.arm) or None)
            q = model(problem, **params)
            palm, hand = PALM.format(side=r.spec.hand), HAND.format(side=r.spec.hand)
            pos = np.array([robot.frame_pose(qk, palm).translation for qk in q])
            rot = np.array([robot.frame_pose(qk, hand).rotation for qk in q])
            return Simulated(pos, rot, q)

        return run

    # A plugin may list the parameter points its fit tries (``grid``, optional):
    # the benchmark cross-validates them as it does its own models' grids.
    out = {}
    for name, model in load_models().items():
        out[name] = Model(name, model.description, wrap(model), params=dict(model.params),
                          grid=tuple(dict(p) for p in getattr(model, "grid", ())))
    for name, model in load_models().items():
        if getattr(model, "needs_end_posture", True):
            # Default parameters only: an oracle bounds the path model, it is not fitted.
            out[f"oracle-{name}"] = Model(
                f"oracle-{name}", f"oracle (not ranked): {model.description}, given the "
                "played-back end posture", wrap(model, given_end=True),
                params=dict(model.params), oracle=True)
    for name in _PRIOR_PATHS:
        if name in out:
            model = load_models()[name]
            out[f"{name}-prior"] = Model(
                f"{name}-prior", f"{model.description}, to the end posture of posture-prior "
                "(the training participant's prior), default weights",
                wrap(model, prior_end=True), params={**model.params, "prior": None},
                trained=True)
    return out


#: The plugins whose path also runs to posture-prior's end posture (``<name>-prior``).
_PRIOR_PATHS = ("grouped", "commanded-torque-change")


#: Every model by name (see the module docstring).
MODELS: dict[str, Model] = _registry()


def get_model(name: str) -> Model:
    """The model called ``name``.

    Raises:
        hqp.errors.InvalidInputError: Unknown name.
    """
    if name not in MODELS:
        raise hqp.errors.InvalidInputError(f"unknown model {name!r}; known: {', '.join(MODELS)}")
    return MODELS[name]


def available_models() -> list[str]:
    """Names of the models that run by default here (placo only when installed).

    The :attr:`Model.trained` ones are left out: the sweep adds them when it
    fits across participants.
    """
    return [n for n, m in MODELS.items() if m.available and not m.trained]


def grid_points(model: Model) -> list[dict[str, Any]]:
    """Every parameter point of ``model.grid`` (one dict each)."""
    if isinstance(model.grid, tuple):
        return [{k: float(v) for k, v in p.items()} for p in model.grid]
    points: list[dict[str, Any]] = [{}]
    for key, values in model.grid.items():
        points = [{**p, key: float(v)} for p in points for v in values]
    return points
