"""Models of human reaching from the motor-control literature, as plugins.

A model turns a :class:`ReachProblem` (the manikin, the start posture, the
end posture or the end hand pose, the duration and the sample period) into a
joint trajectory of shape (k, nq). Each model is one class in one module with
a ``name``, a ``description``, default ``params`` (free parameters, floats)
and ``__call__(problem, **params) -> np.ndarray``; it is registered under the
entry-point group :data:`ENTRY_POINT_GROUP` (``hqp.human_models``) in
``pyproject.toml``, so an outside package adds a model the same way. A model
may also list ``grid``, the parameter points (a tuple of name -> value dicts)
a fit should try, and ``needs_end_posture`` (default True: the model reads
``problem.q1``; a benchmark then gives it a predicted end posture);
``python -m hqp_benchmarks human --fit`` then fits them on one participant
and tests them on the other::

    [project.entry-points."hqp.human_models"]
    my-model = "my_package.my_model:MyModel"

Built in (see each module for the formulation and the discretisation):

* ``geodesic``: the kinetic-energy geodesic between the end postures, timed by
  minimum jerk (Biess, Liebermann & Flash 2007);
* ``torque-change``: minimum torque change (Uno, Kawato & Suzuki 1989);
* ``commanded-torque-change``: minimum commanded torque change (Wada et al.
  2001), each joint's torque rate over its strength
  (:mod:`hqp.human.strength`), the hand kept above the table;
* ``composite``: a weighted sum of angle jerk, torque change, effort and
  kinetic energy, its weights fitted by inverse optimal control (Berret et
  al. 2011);
* ``grouped``: the composite with its terms per joint group, minimum torque
  change on the shoulder and elbow, angle jerk and kinetic energy on the
  forearm and wrist (:mod:`hqp.human.models.grouped`);
* ``end-posture``: the end posture predicted from the hand's end pose (the
  smallest displacement in the inertia metric, or the closest posture to a
  prior fitted on training reaches), reached by joint minimum jerk.

Dynamics come from pinocchio on the manikin's model (masses and inertias of
de Leva 1996, :mod:`hqp.human.body`), with gravity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from hqp.errors import HqpError, InvalidInputError, NameNotFound, PluginError, ShapeError
from hqp.plugins import _entry_points
from hqp.robot import Robot

__all__ = [
    "ENTRY_POINT_GROUP",
    "HumanModel",
    "ModelFailed",
    "ModelNotFound",
    "ReachProblem",
    "get_model",
    "load_models",
    "minimum_jerk_trajectory",
]

#: The entry-point group models register under.
ENTRY_POINT_GROUP = "hqp.human_models"

_SIDES = ("right", "left")


class ModelFailed(HqpError):
    """A model's numerical method did not reach its tolerance (the message says by how much)."""


class ModelNotFound(NameNotFound):
    """No human-motion model of that name is registered."""

    kind = "human-motion model"


@dataclass
class ReachProblem:
    """One reach to simulate.

    Attributes:
        robot: The manikin (:func:`hqp.human.manikin`, possibly scaled).
        q0: Start posture (nq,) [rad].
        duration: Movement time [s] (> 0).
        dt: Sample period [s]; the trajectory has ``round(duration / dt) + 1``
            samples, the first at q0.
        hand: The reaching arm, "right" or "left".
        q1: End posture (nq,) [rad], or None when only the hand pose is known.
        position: End position of the ``<hand>_palm`` frame [m] (3,), or None.
        rotation: End rotation of the ``<hand>_hand`` frame (3, 3), or None.
        task: Free label of the task (e.g. "forward"), for posture priors.
        joints: Joints the model moves (names); default every joint named
            ``<hand>_...``: the reaching arm's seven, nine on the girdle
            manikin (with its clavicle pair). The others follow joint minimum
            jerk from q0 to q1 (held at q0 without q1).
        reference: The captured (played-back) joint trajectory (k', nq)
            [rad], for fitting a model on training reaches only; no model
            reads it to predict.
    """

    robot: Robot
    q0: np.ndarray
    duration: float
    dt: float
    hand: str = "right"
    q1: np.ndarray | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    task: str = ""
    joints: list[str] | None = None
    reference: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.hand not in _SIDES:
            raise InvalidInputError(f"hand must be 'right' or 'left', got {self.hand!r}")
        self.q0 = self.robot.check_configuration(self.q0)
        if self.q1 is not None:
            self.q1 = self.robot.check_configuration(self.q1)
        for name, value in (("duration", self.duration), ("dt", self.dt)):
            if not (isinstance(value, int | float | np.floating) and np.isfinite(value)
                    and value > 0):
                raise InvalidInputError(f"{name} must be a finite number > 0 [s], got {value!r}")
        if self.dt > self.duration:
            raise InvalidInputError(f"dt ({self.dt} s) is longer than the duration "
                                    f"({self.duration} s)")
        if self.position is not None:
            self.position = np.asarray(self.position, dtype=float)
            if self.position.shape != (3,) or not np.isfinite(self.position).all():
                raise ShapeError(f"position must be a finite (3,) array [m], got shape "
                                 f"{self.position.shape}")
        if self.rotation is not None:
            self.rotation = np.asarray(self.rotation, dtype=float)
            if self.rotation.shape != (3, 3) or not np.isfinite(self.rotation).all():
                raise ShapeError(f"rotation must be a finite (3, 3) matrix, got shape "
                                 f"{self.rotation.shape}")
        names = self.joints if self.joints is not None else [
            n for n in self.robot.joint_names if n.startswith(f"{self.hand}_")]
        unknown = [n for n in names if n not in self.robot.joint_names]
        if unknown or not names:
            raise InvalidInputError(f"joints {unknown or names} are not joints of the robot; "
                                    f"it has {', '.join(self.robot.joint_names)}")
        self.joints = list(names)

    @property
    def samples(self) -> int:
        """Number of samples k."""
        return int(round(self.duration / self.dt)) + 1

    @property
    def times(self) -> np.ndarray:
        """Sample times [s] from 0 to the duration, shape (k,)."""
        return np.linspace(0.0, self.duration, self.samples)

    @property
    def indices(self) -> np.ndarray:
        """Velocity (= configuration, revolute joints) indices of :attr:`joints`."""
        return np.array([self.robot.joint_index_v(n) for n in self.joints], dtype=int)

    def arm_model(self) -> tuple[pin.Model, np.ndarray]:
        """The model of the moved joints alone, the rest of the body locked at q0.

        Returns:
            ``(model, q0_J)``: a pinocchio model whose configuration is q_J
            (the moved joints, in :attr:`joints` order) and the start of it.
            Its dynamics are the manikin's with every other joint held at
            its q0 value (gravity direction and shoulder position included).
        """
        model = self.robot.model
        keep = set(self.joints)
        lock = [model.getJointId(n) for n in model.names[1:] if n not in keep]
        reduced = pin.buildReducedModel(model, lock, self.q0)
        order = [reduced.getJointId(n) for n in self.joints]
        if [reduced.joints[i].idx_q for i in order] != list(range(len(order))):
            raise InvalidInputError(f"joints {self.joints} must be listed in the model's order")
        return reduced, self.q0[self.indices]

    def end_posture(self) -> np.ndarray:
        """``q1``, or raise if the problem has none.

        Raises:
            InvalidInputError: No end posture.
        """
        if self.q1 is None:
            raise InvalidInputError("this model needs the end posture q1; give q1, or "
                                    "predict it first (hqp.human.models.end_posture)")
        return self.q1


@runtime_checkable
class HumanModel(Protocol):
    """What a registered model provides (see the module docstring)."""

    name: str
    description: str
    params: dict[str, float]

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad] of the reach."""
        ...


def minimum_jerk_trajectory(problem: ReachProblem, q1: np.ndarray | None = None
                            ) -> np.ndarray:
    """Joint minimum jerk from q0 to q1 (default ``problem.q1``), shape (k, nq) [rad].

    Every joint follows ``q0 + (q1 - q0) s(t / T)``, ``s = 10τ³ - 15τ⁴ + 6τ⁵``
    (the rest-to-rest minimum of ∫|q⃛|² dt with zero end velocities and
    accelerations). Without an end posture the joints are held at q0.
    """
    from hqp.human.geometry import minimum_jerk

    q1 = problem.q1 if q1 is None else q1
    if q1 is None:
        return np.repeat(problem.q0[None], problem.samples, axis=0)
    s = np.asarray(minimum_jerk(problem.times / problem.duration), dtype=float)
    d = problem.robot.difference(problem.q0, q1)
    return np.array([problem.robot.integrate(problem.q0, si * d) for si in s])


def load_models() -> dict[str, HumanModel]:
    """Every model registered under :data:`ENTRY_POINT_GROUP`, by name (instances).

    Raises:
        PluginError: An entry point that does not load or does not provide a
            model (its package is broken; the message names it).
    """
    out: dict[str, HumanModel] = {}
    for ep in _entry_points(ENTRY_POINT_GROUP).values():  # cached like the task plugins
        try:
            model = ep.load()()
        except Exception as exc:  # a broken plugin must say which one
            raise PluginError(f"human-motion model entry point {ep.name!r} "
                                    f"({ep.value}) failed to load: {exc}") from exc
        if not isinstance(model, HumanModel):
            raise PluginError(f"entry point {ep.name!r} ({ep.value}) is not a model: it "
                                    "needs name, description, params and __call__")
        out[ep.name] = model
    return out


def get_model(name: str) -> HumanModel:
    """The registered model called ``name``.

    Raises:
        ModelNotFound: No such model (the message lists the close names).
    """
    models = load_models()
    if name not in models:
        raise ModelNotFound(str(name), tuple(models))
    return models[name]


def _check_params(model: Any, params: dict[str, float]) -> dict[str, float]:
    """The model's defaults overridden by ``params``; unknown names raise."""
    unknown = sorted(set(params) - set(model.params))
    if unknown:
        raise InvalidInputError(f"model {model.name!r} has no parameters {unknown}; its "
                                f"parameters are {sorted(model.params)}")
    return {**model.params, **params}
