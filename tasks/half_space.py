"""Half-space task (an inequality): keep a frame point on one side of a plane."""

from __future__ import annotations

import numpy as np

import hqp

from ._frame import FramePoint, pick_frame


class HalfSpace(hqp.Task):
    """Keep a point fixed in a frame on the positive side of a plane.

    Constraint ``nᵀ(p(q) − p₀) ≥ margin``: e.g. the hand above the table top
    (``normal=(0, 0, 1)``, ``point`` on the table) or the elbow out of the
    trunk. Error ``e = nᵀ(p − p₀) − margin`` (1,) [m], Jacobian ``nᵀ J_p``.
    As an inequality, the step asks ``J δq − δX ≥ 0`` with ``δX = −gain·e``,
    i.e. the linearised distance after the step stays above ``(1 − gain)·e``:
    ``gain = 1`` allows reaching the plane in one step, smaller gains slow the
    approach (a velocity damper). Only the ``hqp`` scheme honours it.

    Args:
        frame: Frame name.
        normal: Plane normal in the world (3,), pointing to the allowed side.
        point: A point of the plane in the world (3,) [m].
        offset: The constrained point in frame coordinates (3,) [m].
        margin: Required clearance [m].
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "half_space"
    dim = 1
    repr_fields = ("frame", "normal", "plane_point", "margin")

    def __init__(self, frame: str, normal=(0.0, 0.0, 1.0), point=(0.0, 0.0, 0.0),
                 offset=(0.0, 0.0, 0.0), margin: float = 0.0, *, gain: float = 1.0,
                 weight: float = 1.0, label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        owner = "HalfSpace"
        self.point = FramePoint(frame, offset, owner)
        n = hqp.as_vector(normal, 3, "normal", owner)
        if np.linalg.norm(n) < 1e-12:
            raise hqp.errors.TaskDefinitionError("HalfSpace: normal must be non-zero")
        self.normal = n / np.linalg.norm(n)
        self.plane_point = hqp.as_vector(point, 3, "point", owner)
        if not np.isfinite(margin):
            raise hqp.errors.TaskDefinitionError(
                f"HalfSpace: margin must be finite, got {margin!r}")
        self.margin = float(margin)

    @property
    def frame(self) -> str:
        """The frame's name."""
        return self.point.frame

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> HalfSpace:
        """A random plane and a point of the hand (or last) frame."""
        return cls(pick_frame(robot, "right_palm"), normal=rng.normal(size=3),
                   point=rng.uniform(-0.3, 0.3, 3), offset=rng.uniform(-0.05, 0.05, 3))

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Move the plane (along its normal) through the point at ``q``, margin included."""
        p = self.point.position_at(robot, q)
        self.plane_point = p - self.margin * self.normal

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame."""
        self.point.bind(robot)

    def distance(self, robot: hqp.Robot) -> float:
        """Signed distance of the point above the plane [m] (margin not removed)."""
        return float(self.normal @ (self.point.position(robot) - self.plane_point))

    def error(self, robot: hqp.Robot) -> np.ndarray:
        """``nᵀ(p − p₀) − margin`` (1,) [m]."""
        return np.array([self.distance(robot) - self.margin])

    def jacobian(self, robot: hqp.Robot) -> np.ndarray:
        """``nᵀ J_p`` (1, nv) [m/rad]."""
        return (self.normal @ self.point.jacobian(robot))[None, :]

    def bounds(self, robot: hqp.Robot) -> tuple[np.ndarray, np.ndarray]:
        """``0 ≤ J δq − δX ≤ +inf``."""
        return np.zeros(1), np.full(1, np.inf)
