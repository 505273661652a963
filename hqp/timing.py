"""Per-phase timing of a scheme's step, for profilers (the benchmark's speed profile).

Set ``scheme.timer = hqp.StepTimer()`` and every :meth:`hqp.Scheme.step` adds
the wall time of its phases to it; with ``timer = None`` (the default) the
step pays nothing. Phases, in the order a step runs them:

* ``"kinematics"``: the robot's kinematic update at ``q`` (pinocchio);
* ``"assemble"``: task evaluation, weighting and stacking into the step problem;
* ``"limits"``: the step bounds (hqp) or the null-space term (global, stack);
* ``"solve"``: the scheme's solve of the assembled problem, QP calls excluded;
* ``"qp"``: QP back-end calls made during the solve;

and, on the steps that run them (:data:`STEP_POLICY_PHASES`):

* ``"linearity"``: the predicted-vs-achieved check and its re-solves;
* ``"hold"``: the holding of met tasks (:mod:`hqp.holding`).
"""

from __future__ import annotations

from collections import defaultdict

PHASES = ("kinematics", "assemble", "limits", "solve", "qp")
"""The phases every step reports, in order."""

STEP_POLICY_PHASES = ("linearity", "hold")
"""The phases only some steps report: the linearity check (steps above
``linearity_min_step``) and the holding (steps that hold a task)."""


class StepTimer:
    """Wall time and calls per phase, summed over the steps timed.

    Attributes:
        total_ns: Phase -> summed wall time [ns].
        calls: Phase -> number of times it was recorded.
        steps: Number of steps timed.
    """

    def __init__(self) -> None:
        self.total_ns: dict[str, int] = defaultdict(int)
        self.calls: dict[str, int] = defaultdict(int)
        self.steps = 0

    def add(self, phase: str, nanoseconds: int) -> None:
        """Add ``nanoseconds`` of wall time to ``phase``."""
        self.total_ns[phase] += nanoseconds
        self.calls[phase] += 1

    def reset(self) -> None:
        """Forget everything recorded."""
        self.total_ns.clear()
        self.calls.clear()
        self.steps = 0

    def mean_us(self) -> dict[str, float]:
        """Phase -> mean wall time per timed step [µs] (exclusive phases)."""
        n = max(self.steps, 1)
        return {p: self.total_ns[p] / n / 1e3 for p in PHASES + STEP_POLICY_PHASES
                if p in self.total_ns}

    def __repr__(self) -> str:
        parts = ", ".join(f"{p} {t:.1f} µs" for p, t in self.mean_us().items())
        return f"StepTimer({self.steps} steps: {parts})"
