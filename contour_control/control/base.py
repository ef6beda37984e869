"""What every joint controller offers: a continuous-time law with internal state, and a step.

A controller is a small dynamic system: torque tau = law(t, q, dq, ref, z) and internal-state
rate dz/dt (the PID integral, the ANTSMC estimate K-hat). ``evaluate`` is that pure law; the
continuous-mode simulation integrates z with the plant in the same RK4 step, exactly as a
Simulink-style study does. ``step`` is the sampled form a real loop runs: torque from the
current state, then z advanced by forward Euler over the control period and projected back
into its bounds.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from contour_control.reference import ReferenceSample

Vec2 = tuple[float, float]


class JointController(ABC):
    """Base class of the controllers; subclasses define the law and the state size."""

    state_size: int = 0

    def __init__(self) -> None:
        self.state: tuple[float, ...] = self.initial_state()

    def initial_state(self) -> tuple[float, ...]:
        """Internal state at start-up (zeros)."""
        return (0.0,) * self.state_size

    def reset(self) -> None:
        """Forget the internal state (integral, adaptive estimate)."""
        self.state = self.initial_state()

    @abstractmethod
    def evaluate(
        self, t: float, q: Vec2, dq: Vec2, ref: ReferenceSample, z: tuple[float, ...]
    ) -> tuple[float, float, tuple[float, ...]]:
        """(tau1, tau2, dz/dt) for internal state z; does not change ``self.state``."""

    def constrain(self, z: tuple[float, ...]) -> tuple[float, ...]:
        """Project an internal state into its admissible set (identity by default)."""
        return z

    def adaptive_estimate(self, z: tuple[float, ...]) -> Vec2 | None:
        """The adaptive estimate K-hat held in z, or None for non-adaptive controllers."""
        return None

    def step(self, t: float, q: Vec2, dq: Vec2, ref: ReferenceSample, dt: float) -> Vec2:
        """One sampled control step: torque [N m] now, internal state advanced by dt [s]."""
        z = self.state
        tau1, tau2, dz = self.evaluate(t, q, dq, ref, z)
        if dz:
            self.state = self.constrain(tuple(zi + dt * dzi for zi, dzi in zip(z, dz)))
        return tau1, tau2
