"""Adaptive non-singular terminal sliding-mode control, eqs (25)-(26).

Adaptive law. With V2 = 1/2 s^T M s + 1/(2 xi) K~^T K~ (eq 23), K~ = K - K-hat, and the
textbook (skew-symmetric) Coriolis matrix, substituting eq (26) gives
    dV2/dt = -s^T K~ - s^T khat w - (1/xi) K~^T dK-hat/dt,
so the K~ terms cancel for dK-hat/dt = -xi s (``lyapunov``, the default). The paper's eq (25),
dK-hat/dt = +xi M^-T s (``paper``), has the opposite sign and an M^-1 that V2 does not produce:
it is positive feedback on s and is kept only to show that (docs/model.md, test_control.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contour_control.control.base import Vec2
from contour_control.control.smc_terms import (
    NORM,
    UPSILON,
    equivalent_control,
    reaching_term,
    sliding_variables,
)
from contour_control.jit import njit
from contour_control.model.two_link import TwoLinkParams
from contour_control.packing import Layout
from contour_control.schema import param

ADAPTIVE_LAWS = ("lyapunov", "paper")
SWITCHING_GAINS = ("upsilon", "estimate_norm")
PAPER_LAW = ADAPTIVE_LAWS.index("paper")
ESTIMATE_NORM = SWITCHING_GAINS.index("estimate_norm")


@dataclass(frozen=True, slots=True)
class ANTSMCGains:
    """``antsmc``: the adaptation of eqs (25)-(26).

    adaptive_law : "lyapunov" (dK/dt = -xi s) or "paper" (dK/dt = +xi M^-T s).
    switching_gain : what the undefined k-hat of eq (26) is: "upsilon" (k-hat_i = upsilon_i,
        K-hat already compensates K) or "estimate_norm" (k-hat_i = ||K-hat|| + upsilon_i, the
        adaptive counterpart of k = ||K||_max + upsilon in eq 20).
    estimate_limit_nm : projection bound |K-hat_i| <= limit_i against estimator drift.
    """

    xi: float = param(doc="adaptation rate xi of K-hat", unit="N m/rad", gt=0.0, le=1e7,
                      runtime=True, eq="25", torque=True)
    adaptive_law: str = param(doc="adaptive law: lyapunov (dK-hat/dt = -xi s) or paper "
                              "(eq 25 as printed)", choices=ADAPTIVE_LAWS, eq="25")
    switching_gain: str = param(doc="the undefined k-hat of eq (26): upsilon or "
                                "||K-hat|| + upsilon", choices=SWITCHING_GAINS, eq="26")
    estimate_limit_nm: Vec2 = param(doc="projection bound of |K-hat| per joint",
                                    unit="N m", gt=0.0, le=1e5, runtime=True)


ANTSMC = Layout(ANTSMCGains)
XI, ADAPTIVE_LAW, SWITCHING_GAIN, ESTIMATE_LIMIT = ANTSMC.slots(
    "xi", "adaptive_law", "switching_gain", "estimate_limit_nm")


@njit
def antsmc_law(
    g: np.ndarray, o: int, o_surface: int, o_switching: int, model: TwoLinkParams,
    variant: int, k1: float, k2: float, q1: float, q2: float, w1: float, w2: float,
    r: np.ndarray, b1: float, b2: float,
) -> tuple[float, float, float, float]:
    """tau = u_eq + K-hat - k-hat (s|s| + sgn(s)|s|) (eq 26) [N m] and dK-hat/dt (eq 25 or
    its Lyapunov form), for the estimate K-hat = (k1, k2) [N m] and the
    :class:`ANTSMCGains`, ``SurfaceGains`` and ``SwitchingGains`` at slots ``o``,
    ``o_surface``, ``o_switching`` of ``g``.

    (b1, b2) [N m] is a torque added outside this law that the reaching term is to hold
    rather than K-hat: the adaptation integrates s - b / k-hat instead of s, so at its
    equilibrium k-hat s = b and K-hat = K (docs/model.md section 5; 0 for none)."""
    s1, s2, n1, n2 = sliding_variables(g, o_surface, q1, q2, w1, w2, r)
    u1, u2, m11, m12, m22 = equivalent_control(model, variant, q1, q2, w1, w2, r, s1, s2,
                                               n1, n2)
    x1, x2 = reaching_term(s1, s2, int(g[o_switching + NORM]))
    extra = math.hypot(k1, k2) if g[o + SWITCHING_GAIN] == ESTIMATE_NORM else 0.0
    kh1 = extra + g[o_switching + UPSILON]  # k-hat of eq (26), per joint
    kh2 = extra + g[o_switching + UPSILON + 1]
    tau1 = u1 + k1 - kh1 * x1
    tau2 = u2 + k2 - kh2 * x2
    if kh1 > 0.0:
        s1 -= b1 / kh1
    if kh2 > 0.0:
        s2 -= b2 / kh2
    xi = g[o + XI]
    if g[o + ADAPTIVE_LAW] == PAPER_LAW:
        det = m11 * m22 - m12 * m12
        return tau1, tau2, xi * (m22 * s1 - m12 * s2) / det, xi * (m11 * s2 - m12 * s1) / det
    return tau1, tau2, -xi * s1, -xi * s2


@njit
def antsmc_constrain(g: np.ndarray, o: int, k1: float, k2: float) -> tuple[float, float]:
    """The projection |K-hat_i| <= estimate_limit_nm_i."""
    l1 = g[o + ESTIMATE_LIMIT]
    l2 = g[o + ESTIMATE_LIMIT + 1]
    return min(l1, max(-l1, k1)), min(l2, max(-l2, k2))
