"""A scheme plugin: damped least squares (Wampler 1986) over every task at once."""

import numpy as np

import hqp


class DampedLeastSquares(hqp.Scheme):
    """``δq = Jᵀ (J Jᵀ + λ² I)⁻¹ δX`` over every task stacked (no priorities)."""

    name = "dls"

    def __init__(self, robot, stack=None, *, damping: float = 0.05, **options):
        super().__init__(robot, stack, executor="reference", **options)
        if not damping > 0:
            raise hqp.errors.InvalidInputError(f"damping must be > 0, got {damping!r}")
        self.damping = float(damping)

    def solve(self, problem: hqp.StepProblem, warm=None) -> hqp.StepResult:
        J, dx = problem.J, problem.dx
        dq = J.T @ np.linalg.solve(J @ J.T + self.damping**2 * np.eye(J.shape[0]), dx)
        return hqp.StepResult.from_dq(problem, dq, scheme=self.name)
