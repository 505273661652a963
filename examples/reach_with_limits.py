"""Reach with the manikin's right hand under strict priorities and joint limits.

Three levels — palm position, hand orientation, gaze on the target — solved
by the analytic stack and by the hierarchical QP, from the same start. The
QP keeps every joint inside its range; the stack only avoids the limits
through its null-space term. Prints the tracking errors, the largest limit
violation and the time per step of each.

Run: ``python examples/reach_with_limits.py`` (headless, a few seconds).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

import hqp
import hqp.human


def reach(scheme_name: str, robot: hqp.Robot, steps: int = 200) -> None:
    """Hand up and out to the right (45 cm right, 50 cm up), turned 150° about the fingers."""
    q = hqp.human.rest_configuration(robot)
    palm = robot.frame_pose(q, "right_palm").translation
    hand = robot.frame_pose(q, "right_hand").rotation
    target = palm + np.array([0.10, -0.45, 0.50])
    rotation = hand @ pin.exp3(np.array([np.deg2rad(150.0), 0.0, 0.0]))  # about the fingers

    position = hqp.make_task("translation", "right_palm", target=target, gain=0.2)
    orientation = hqp.make_task("orientation", "right_hand", target=rotation, gain=0.2)
    gaze = hqp.make_task("gaze", "head", target=target, gain=0.2)
    options = {"null_space": hqp.JointLimitAvoidance()} if scheme_name == "stack" else {}
    scheme = hqp.make_scheme(scheme_name, robot, [[position], [orientation], [gaze]],
                             filter=hqp.Filter(threshold=0.05, max_damping=0.05), **options)

    worst, worst_joint = 0.0, "none"
    start = time.perf_counter()
    for _ in range(steps):
        result = scheme.step(q)
        q = robot.integrate(q, result.dq)
        violation = robot.limit_violation(q)
        if violation.max() > worst:
            worst = float(violation.max())
            worst_joint = robot.joint_names[int(np.argmax(violation))]
    per_step = (time.perf_counter() - start) / steps * 1e6

    robot.update(q)
    pos_err = np.linalg.norm(position.compute(robot).error) * 1e3
    ori_err = np.rad2deg(np.linalg.norm(orientation.compute(robot).error))
    print(f"{scheme_name:>5}: position error {pos_err:6.2f} mm, orientation error "
          f"{ori_err:5.2f}°, largest limit violation {np.rad2deg(worst):5.2f}° "
          f"({worst_joint}), {per_step:5.0f} µs per step")
    final = result.extras.get("regularization", result.levels[-1])
    print(f"       joints held at a bound in the last step: "
          f"{', '.join(final.active_bounds) or 'none'}")


def main() -> None:
    robot = hqp.human.manikin()
    for name in ("stack", "hqp"):
        reach(name, robot)


if __name__ == "__main__":
    main()
