"""The arithmetic of the translation, orientation and gaze tasks, in C++.

Each kernel writes a task's error and Jacobian into the step loop's rows
(:meth:`hqp.Task.compute_into`) in one call; the tasks' ``compute`` calls
the same kernel into new arrays, so the two agree bit for bit. The numpy
form costs 15–25 small-array calls per task and step (2–3× the whole
evaluation, measured on the manikin). The kernels are compiled at install
with the native executor (``hqp/executors/native/src/hqp_native/kernels.hpp``,
the formulas of the task docstrings) and read strided views, so no copy is
made; the contract tests check the Jacobians against finite differences. A
frame task's error and Jacobian in numpy are
:class:`tasks._frame.FramePoint` (half-space) and :class:`tasks.frame.Frame`.

``point_terms_into(pose (4, 4), offset (3,), target (3,), J6 (6, nv), e (3,), J (3, nv))``:
the world position of a point fixed in a frame less a target, and its
Jacobian ``ṗ = v_o + ω × (R offset)`` (J6 world-aligned at the frame origin).

``orientation_terms_into(Rd (3, 3), e_local (3,), Jlog (3, 3), J_local (6, nv), e, J)``:
``e = Rd log3(Rdᵀ R)`` and ``J = Rd Jlog3 J_ω,local``.

``gaze_terms_into(pose, target (3,), J_local (6, nv), basis (2, 3), lateral (3,), roll,
look_at, e (m,), J (m, nv)) -> distance``: the gaze rows of :class:`tasks.gaze.Gaze`
(m = 3 for look-at, else 2); below a distance of 1e-9 the outputs are not
filled (the caller raises).
"""

from __future__ import annotations

from hqp.executors.native._core import gaze_terms_into, orientation_terms_into, point_terms_into

__all__ = ["gaze_terms_into", "orientation_terms_into", "point_terms_into"]
