"""pink's ``solve_ik`` driven as the benchmarks compare against it.

One weighted QP per step with ``dt = 1`` (the velocity is the step), then
``integrate_inplace``; ``ConfigurationLimit`` with hqp's joint-limit gain;
``safety_break=False``: ProxQP's default tolerance lets q leave its limits by
a few 1e-6 rad, which pink's next check would raise on (its warning is muted
around the step by :meth:`PinkDriver.mute`, outside any timed region; the
limit violation is reported with the tracking errors).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

try:  # optional comparator: the rows that need it say "unavailable" when missing
    import pink
    import pink.limits
    import pink.tasks
except ImportError:  # pragma: no cover - depends on the environment
    pink = None

__all__ = ["LIMIT_GAIN", "PinkDriver", "pink"]

LIMIT_GAIN = 0.5
"""``ConfigurationLimit``'s gain (hqp's joint-limit gain)."""


class PinkDriver:
    """A ``pink.Configuration``, its limits, barriers and tasks, stepped by :meth:`step`.

    Args:
        model: The pinocchio model.
        q0: The start configuration (nq,).
        solver: The qpsolvers name (``"daqp"``, ``"proxqp"``).
        geometry: A collision model for pink's barriers (None: no collision data).
        barriers: pink barriers (e.g. ``SelfCollisionBarrier``).

    Attributes:
        tasks: The pink tasks (set after construction: some read :attr:`config`).

    Raises:
        RuntimeError: pink is not installed.
    """

    def __init__(self, model: pin.Model, q0: np.ndarray, solver: str, *,
                 geometry: pin.GeometryModel | None = None, barriers: Sequence = ()):
        if pink is None:
            raise RuntimeError("pink is not installed (pip install pin-pink)")
        extra = {} if geometry is None else {"collision_model": geometry,
                                             "collision_data": pin.GeometryData(geometry)}
        self.config = pink.Configuration(model, model.createData(), q0.copy(), **extra)
        self.limits = [pink.limits.ConfigurationLimit(model, config_limit_gain=LIMIT_GAIN)]
        self.barriers = list(barriers) or None
        self.solver = solver
        self.tasks: list = []
        self._muted = 0

    def mute(self) -> None:
        """Untimed: mute pink's warnings until :meth:`unmute`."""
        self._muted = logging.root.manager.disable
        logging.disable(logging.WARNING)

    def step(self) -> None:
        """Timed: ``solve_ik`` and ``integrate_inplace`` (which runs the kinematics)."""
        velocity = pink.solve_ik(self.config, self.tasks, 1.0, solver=self.solver,
                                 limits=self.limits, barriers=self.barriers,
                                 safety_break=False)
        self.config.integrate_inplace(velocity, 1.0)

    def unmute(self) -> None:
        """Untimed: restore the logging level :meth:`mute` found."""
        logging.disable(self._muted)

    def rotation(self, frame: str) -> np.ndarray:
        """The world rotation of ``frame`` at the current configuration (3, 3)."""
        return self.config.get_transform_frame_to_world(frame).rotation

    @property
    def q(self) -> np.ndarray:
        """The current configuration (nq,)."""
        return np.asarray(self.config.q)
