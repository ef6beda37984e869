"""Reference position pre-compensation (the paper's "unified framework", made precise).

The paper combines cross-coupled contour compensation with a "reference position
pre-compensation" it never defines. Here it means (docs/planning.md): each joint's reference is
advanced along the plan by a configured lead time tau_i, compensating a known, per-joint
tracking lag, while the task-space reference and the contour geometry stay where the path is:

    q_i,cmd(t) = q_i,d(t + tau_i),  and likewise its first two derivatives (i = 1, 2);
    x, y, their derivatives and the contour geometry are those of the plan at t.

A lag that differs between the joints (the paper's "dynamic performance of two joints is
different") moves the end effector off the path; leading each joint by its own lag restores
the coordination. tau_1 = tau_2 is a plain time advance of the joint reference.
"""

from __future__ import annotations

from contour_control.reference import ReferenceSample, Trajectory

PRECOMPENSATION_MODES = ("none", "joint_lead")


class JointLeadReference:
    """A Trajectory whose joint references lead the wrapped plan by ``lead_time_s`` [s].

    Past the end the advanced reference holds the final point at rest (the wrapped plan
    does), so the wrapper ends at rest too; ``duration_s`` is the wrapped plan's.
    """

    def __init__(self, inner: Trajectory, lead_time_s: tuple[float, float]) -> None:
        tau1, tau2 = (float(v) for v in lead_time_s)
        if tau1 < 0.0 or tau2 < 0.0:
            raise ValueError(f"lead times must be >= 0 s, got {lead_time_s!r}")
        self.inner = inner
        self.lead_time_s = (tau1, tau2)
        self.duration_s = inner.duration_s
        self._tau1 = tau1
        self._tau2 = tau2

    def sample(self, t: float) -> ReferenceSample:
        """The plan at t with joint i taken from the plan at t + tau_i."""
        ref = self.inner.sample(t)
        if self._tau1 != 0.0:
            a = self.inner.sample(t + self._tau1)
            ref.q1, ref.dq1, ref.ddq1 = a.q1, a.dq1, a.ddq1
        if self._tau2 != 0.0:
            b = self.inner.sample(t + self._tau2)
            ref.q2, ref.dq2, ref.ddq2 = b.q2, b.dq2, b.ddq2
        return ref
