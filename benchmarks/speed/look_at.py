"""A look-at task for pink with the rows of hqp's ``gaze`` (pink has no gaze task)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

try:  # optional comparator: its rows say "unavailable" when missing
    import pink
    import pink.tasks
except ImportError:  # pragma: no cover - depends on the environment
    pink = None


if pink is not None:

    class LookAtTask(pink.tasks.Task):
        """A pink task with the rows of hqp's ``gaze`` (``look_at`` mode).

        With ``n`` the unit vector from the frame origin to the target in
        frame axes, sight axis ``a = x``, up ``u = z`` and lateral
        ``l = u × a = y``: ``e = (lᵀn, uᵀn, z_worldᵀ R l − roll)``, with its
        exact Jacobian from the frame's local Jacobian. Pink has no gaze
        task; this one uses only pink's public ``Task`` and ``Configuration``
        API. The error and Jacobian are computed once per configuration.

        Args:
            frame: Frame name.
            cost: Cost of the three rows [cost / unit].
            roll: Target height of the lateral axis (0: head upright).
        """

        def __init__(self, frame: str, cost: float, roll: float = 0.0):
            super().__init__(cost=float(cost), gain=1.0, lm_damping=0.0)
            self.frame = frame
            self.roll = float(roll)
            self.target = np.array([1.0, 0.0, 0.0])
            self._key: bytes | None = None
            self._terms: tuple[np.ndarray, np.ndarray] | None = None

        def set_target(self, point: np.ndarray) -> None:
            """Set the point to look at, in the world [m]."""
            self.target = np.asarray(point, dtype=float).copy()
            self._key = None

        def _compute(self, configuration) -> tuple[np.ndarray, np.ndarray]:
            key = configuration.q.tobytes()
            if key == self._key and self._terms is not None:
                return self._terms
            pose = configuration.get_transform_frame_to_world(self.frame)
            R = pose.rotation
            v = R.T @ (self.target - pose.translation)
            dist = float(np.linalg.norm(v))
            n = v / dist
            J = configuration.get_frame_jacobian(self.frame)  # LOCAL, (6, nv)
            dv = pin.skew(v) @ J[3:] - J[:3]  # d(Rᵀ(t − o))
            dn = (dv - np.outer(n, n @ dv)) / dist
            lateral = R[:, 1]
            error = np.array([n[1], n[2], lateral[2] - self.roll])
            roll_row = -(pin.skew(lateral) @ (R @ J[3:]))[2]
            jacobian = np.vstack([dn[1], dn[2], roll_row])
            self._key, self._terms = key, (error, jacobian)
            return self._terms

        def compute_error(self, configuration) -> np.ndarray:
            """Task error (3,)."""
            return self._compute(configuration)[0]

        def compute_jacobian(self, configuration) -> np.ndarray:
            """Task Jacobian (3, nv)."""
            return self._compute(configuration)[1]

        def __repr__(self) -> str:
            return f"LookAtTask(frame={self.frame!r}, cost={self.cost})"

else:  # pragma: no cover
    LookAtTask = None  # type: ignore[assignment,misc]
