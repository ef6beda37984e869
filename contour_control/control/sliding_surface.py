"""The non-singular terminal sliding surface of eq (11) and its derivative (eq 12).

s = de + c1 sig^a(e) + c2 sig^eta(e), with a = alpha/beta and sig^p(e) = |e|^p sgn(e). For odd
alpha and beta, e^(alpha/beta) is real and equals sig^(alpha/beta)(e); the paper's
c2 e^eta sgn(e) is read as c2 |e|^eta sgn(e), the only real-valued reading for eta = 0.5.

For p < 1 the derivative p |e|^(p-1) de of eq (12) is unbounded at e = 0: the surface is not
"non-singular" as printed. We use the standard C1 piecewise continuation (Yang and Yang,
"Nonsingular fast terminal sliding-mode control for nonlinear dynamical systems", 2011):
inside |e| < epsilon the power is replaced by r1 e + r2 sig^2(e) with
r1 = (2 - p) epsilon^(p-1) and r2 = (p - 1) epsilon^(p-2), which matches value and slope at
|e| = epsilon and keeps the slope bounded by (2 - p) epsilon^(p-1). For p >= 1 the power is used
everywhere (no singularity).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class PowerTerm:
    """sig^p(e) with the singularity-avoiding continuation below ``threshold``."""

    power: float
    threshold: float

    @property
    def _coefficients(self) -> tuple[float, float]:
        p, eps = self.power, self.threshold
        return (2.0 - p) * eps ** (p - 1.0), (p - 1.0) * eps ** (p - 2.0)

    def value_and_slope(self, e: float) -> tuple[float, float]:
        """(sig^p(e), d sig^p / de) with the continuation applied near zero."""
        p = self.power
        a = abs(e)
        if p >= 1.0 or a >= self.threshold:
            if a == 0.0:
                return 0.0, (1.0 if p == 1.0 else 0.0)
            mag = a**p
            return (mag if e > 0.0 else -mag), p * mag / a
        r1, r2 = self._coefficients
        return r1 * e + r2 * e * a, r1 + 2.0 * r2 * a


@dataclass(frozen=True, slots=True)
class SlidingSurface:
    """Per-joint surface s_i = de_i + c1_i sig^(alpha/beta)(e_i) + c2_i sig^eta_i(e_i) (eq 11)."""

    c1: tuple[float, float]
    c2: tuple[float, float]
    terminal: tuple[PowerTerm, PowerTerm]
    """sig^(alpha/beta) for each joint."""
    fast: tuple[PowerTerm, PowerTerm]
    """sig^eta_i for each joint."""

    @classmethod
    def build(
        cls,
        c1: tuple[float, float],
        c2: tuple[float, float],
        eta: tuple[float, float],
        alpha: int,
        beta: int,
        threshold: float,
    ) -> SlidingSurface:
        ab = PowerTerm(alpha / beta, threshold)
        return cls(c1, c2, (ab, ab), (PowerTerm(eta[0], threshold), PowerTerm(eta[1], threshold)))

    def evaluate(self, i: int, e: float, de: float) -> tuple[float, float]:
        """(s_i, n_i) for joint i, where n_i = (c1 a |e|^(a-1) + c2 eta |e|^(eta-1)) de is the
        part of ds/dt beyond dde (eq 12): ds_i/dt = dde_i + n_i."""
        v1, d1 = self.terminal[i].value_and_slope(e)
        v2, d2 = self.fast[i].value_and_slope(e)
        c1 = self.c1[i]
        c2 = self.c2[i]
        return de + c1 * v1 + c2 * v2, (c1 * d1 + c2 * d2) * de
