"""Non-singular terminal sliding-mode control, eq (21), with a fixed a-priori bound."""

from __future__ import annotations

from dataclasses import dataclass

from contour_control.control.base import JointController, Vec2
from contour_control.control.smc_terms import (
    SurfaceGains,
    equivalent_control,
    reaching_term,
    sliding_variables,
)
from contour_control.model.two_link import TwoLinkParams
from contour_control.reference import ReferenceSample


@dataclass(frozen=True, slots=True)
class NTSMCGains:
    """Eq (21) with k_i = uncertainty_bound_nm + upsilon_i (eq 20).

    The paper's eq (21) also adds the true K = phi - f, which no real controller knows; we
    leave it out and give NTSMC only a constant bound ||K||_max (docs/model.md).
    """

    surface: SurfaceGains
    upsilon: Vec2
    uncertainty_bound_nm: float
    switching_norm: str


class NTSMC(JointController):
    """tau = u_eq - (||K||_max + upsilon) (s|s| + sgn(s)|s|), no internal state."""

    def __init__(self, gains: NTSMCGains, model: TwoLinkParams, coriolis_variant: str) -> None:
        self.gains = gains
        self.model = model
        self.coriolis_variant = coriolis_variant
        self._surface = gains.surface.surface()
        self._k = (
            gains.uncertainty_bound_nm + gains.upsilon[0],
            gains.uncertainty_bound_nm + gains.upsilon[1],
        )
        super().__init__()

    def evaluate(
        self, t: float, q: Vec2, dq: Vec2, ref: ReferenceSample, z: tuple[float, ...]
    ) -> tuple[float, float, tuple[float, ...]]:
        s1, s2, n1, n2 = sliding_variables(self._surface, q, dq, ref)
        u1, u2, _ = equivalent_control(
            self.model, self.coriolis_variant, q, dq, ref, s1, s2, n1, n2
        )
        w1, w2 = reaching_term(s1, s2, self.gains.switching_norm)
        return u1 - self._k[0] * w1, u2 - self._k[1] * w2, ()
