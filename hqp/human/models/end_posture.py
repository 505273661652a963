"""The end posture of a reach predicted from the hand's end pose.

Given the start posture q0 and the end pose of the hand (``<hand>_palm``
position, ``<hand>_hand`` rotation), the end posture is

    argmin_q  (q_J - r)ᵀ W (q_J - r)   s.t.  hand pose(q) = target,  q within limits

over the moved joints J (the rest of the body held at q0), with

* criterion ``inertia``: r = q0_J, W = M_JJ(q0): the smallest displacement in
  the kinetic-energy metric, the local form of the geodesic model's own
  criterion (the end posture a kinetic-energy-geodesic planner reaches with
  the least path energy, to first order);
* criterion ``prior``: r = μ, W = diag(1/σ²), the mean and spread of the end
  postures of training reaches of the same task (a posture prior fitted with
  :meth:`EndPosture.fit`; every task pooled for a task it has not seen).

Solved by scipy's SLSQP (7 variables, 6 equality constraints: position and
the rotation error log(R*ᵀ R(q))), from q0 and from the prior mean; the
feasible result with the lower cost is kept. The reach is then joint
minimum jerk from q0 to the predicted posture.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize

from hqp.errors import InvalidInputError
from hqp.executors.constants import END_POSTURE_TOLERANCE
from hqp.human.models import ModelFailed, ReachProblem, _check_params, minimum_jerk_trajectory

__all__ = ["EndPosture", "PosturePrior", "predict_end_posture"]

#: Smallest spread of the prior [rad]: a joint that never varied in training
#: still costs a finite amount to move.
_MIN_SPREAD = np.radians(5.0)


class PosturePrior:
    """Mean and spread of the moved joints' end postures, per task.

    Attributes:
        mean: Task -> mean (|J|,) [rad]; key "" pools every task.
        spread: Task -> standard deviation (|J|,) [rad], at least 5°.
        joints: The joint names, in order.
    """

    def __init__(self, mean: dict[str, np.ndarray], spread: dict[str, np.ndarray],
                 joints: list[str]) -> None:
        self.mean, self.spread, self.joints = mean, spread, joints

    @classmethod
    def fit(cls, problems: list[ReachProblem]) -> PosturePrior:
        """Fit on training reaches (their ``q1``), joints by unsided name.

        Left and right arms share the prior: the manikin's left joints are
        mirrored so that equal angles are the same anatomical posture.

        Raises:
            InvalidInputError: No problem, or one without q1.
        """
        if not problems:
            raise InvalidInputError("fit needs at least one training reach")
        names = [n.split("_", 1)[1] for n in problems[0].joints]
        rows = []
        for p in problems:
            unsided = [n.split("_", 1)[1] for n in p.joints]
            if unsided != names:
                raise InvalidInputError(f"training reaches move different joints: {names} "
                                        f"and {unsided}")
            rows.append(p.end_posture()[p.indices])
        return cls.from_postures(rows, [p.task for p in problems], names)

    @classmethod
    def from_postures(cls, postures: list[np.ndarray], tasks: list[str],
                      joints: list[str]) -> PosturePrior:
        """Fit on end postures given directly.

        Args:
            postures: One (|J|,) [rad] end posture per training reach, in
                ``joints`` order.
            tasks: The task of each reach.
            joints: Unsided joint names (e.g. "elbow_flexion").

        Raises:
            InvalidInputError: No posture, mismatched lengths or shapes.
        """
        if not postures or len(postures) != len(tasks):
            raise InvalidInputError(f"fit needs one task per posture and at least one posture, "
                                    f"got {len(postures)} postures and {len(tasks)} tasks")
        rows: dict[str, list[np.ndarray]] = {"": []}
        for q, task in zip(postures, tasks, strict=True):
            q = np.asarray(q, dtype=float)
            if q.shape != (len(joints),) or not np.isfinite(q).all():
                raise InvalidInputError(f"each posture must be a finite ({len(joints)},) "
                                        f"array [rad] over {joints}, got shape {q.shape}")
            rows.setdefault(task, []).append(q)
            rows[""].append(q)
        mean = {t: np.mean(r, axis=0) for t, r in rows.items()}
        spread = {t: np.maximum(np.std(r, axis=0), _MIN_SPREAD) for t, r in rows.items()}
        return cls(mean, spread, list(joints))

    def of(self, problem: ReachProblem) -> tuple[np.ndarray, np.ndarray]:
        """(mean, spread) for the problem's task (pooled when unseen)."""
        unsided = [n.split("_", 1)[1] for n in problem.joints]
        if unsided != self.joints:
            raise InvalidInputError(f"the prior is over {self.joints}, the reach moves "
                                    f"{unsided}")
        key = problem.task if problem.task in self.mean else ""
        return self.mean[key], self.spread[key]


def _pose_error(robot, data, palm: int, hand: int, q: np.ndarray, position: np.ndarray,
                rotation: np.ndarray | None) -> np.ndarray:
    pin.framesForwardKinematics(robot.model, data, q)
    e = [data.oMf[palm].translation - position]
    if rotation is not None:
        e.append(pin.log3(rotation.T @ data.oMf[hand].rotation))
    return np.concatenate(e)


def predict_end_posture(problem: ReachProblem, criterion: str = "inertia",
                        prior: PosturePrior | None = None) -> np.ndarray:
    """The end posture (nq,) [rad] that the criterion picks (module docstring).

    Args:
        problem: The reach; needs ``position`` (and uses ``rotation`` when set).
        criterion: "inertia" or "prior".
        prior: The fitted prior (criterion "prior").

    Raises:
        InvalidInputError: No end position, unknown criterion, no prior.
        ModelFailed: No start reached the hand pose within
            :data:`~hqp.executors.constants.END_POSTURE_TOLERANCE`.
    """
    if problem.position is None:
        raise InvalidInputError("predicting the end posture needs the hand's end position "
                                "(ReachProblem.position)")
    robot, J = problem.robot, problem.indices
    data = robot.model.createData()
    palm, hand = robot.frame_id(f"{problem.hand}_palm"), robot.frame_id(f"{problem.hand}_hand")
    q_base = problem.q0.copy()
    if criterion == "inertia":
        M = pin.crba(robot.model, data, problem.q0)
        M = np.triu(M) + np.triu(M, 1).T
        ref, W = problem.q0[J], M[np.ix_(J, J)]
        starts = [problem.q0[J]]
    elif criterion == "prior":
        if prior is None:
            raise InvalidInputError("criterion 'prior' needs a fitted PosturePrior "
                                    "(EndPosture().fit(training reaches))")
        mean, spread = prior.of(problem)
        ref, W = mean, np.diag(1.0 / spread**2)
        starts = [problem.q0[J], np.clip(mean, robot.lower[J], robot.upper[J])]
    else:
        raise InvalidInputError(f"criterion must be 'inertia' or 'prior', got {criterion!r}")

    def full(x: np.ndarray) -> np.ndarray:
        q = q_base.copy()
        q[J] = x
        return q

    scale = float(np.trace(W)) / len(J)

    def cost(x: np.ndarray) -> float:
        d = x - ref
        return float(d @ W @ d) / scale

    def grad(x: np.ndarray) -> np.ndarray:
        return 2.0 * (W @ (x - ref)) / scale

    def constraint(x: np.ndarray) -> np.ndarray:
        return _pose_error(robot, data, palm, hand, full(x), problem.position, problem.rotation)

    bounds = list(zip(robot.lower[J], robot.upper[J], strict=True))
    best, best_cost, worst_error = None, np.inf, np.inf
    for x0 in starts:
        sol = minimize(cost, x0, jac=grad, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "eq", "fun": constraint}],
                       options={"maxiter": 300, "ftol": 1e-12})
        err = float(np.max(np.abs(constraint(sol.x))))
        worst_error = min(worst_error, err)
        if err <= END_POSTURE_TOLERANCE and sol.fun < best_cost:
            best, best_cost = sol.x, float(sol.fun)
    if best is None:
        raise ModelFailed(f"no end posture reaches the hand pose: the closest is "
                          f"{worst_error:.3g} (m, rad) away (tolerance {END_POSTURE_TOLERANCE:g})")
    return full(best)


class EndPosture:
    """Predicted end posture, reached by joint minimum jerk (module docstring).

    Parameter ``prior`` (0 or 1): 0 uses the inertia criterion, 1 the
    posture prior fitted by :meth:`fit`.
    """

    name = "end-posture"
    #: Whether the model reads ``problem.q1`` (the end posture).
    needs_end_posture = False
    description = ("end posture predicted from the hand's end pose (least kinetic-energy "
                   "displacement, or a posture prior fitted on training reaches), joint "
                   "minimum jerk to it")

    def __init__(self) -> None:
        self.params: dict[str, float] = {"prior": 0.0}
        self.prior: PosturePrior | None = None

    def fit(self, problems: list[ReachProblem]) -> EndPosture:
        """Fit the posture prior on training reaches (their q1); returns self."""
        self.prior = PosturePrior.fit(problems)
        return self

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad] to the predicted end posture.

        ``problem.q1`` is not read (only the hand's end pose).
        """
        p = _check_params(self, params)
        criterion = "prior" if p["prior"] >= 0.5 else "inertia"
        q1 = predict_end_posture(problem, criterion, self.prior)
        q = minimum_jerk_trajectory(problem, q1)
        return q
