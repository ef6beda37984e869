"""The paper's baseline (gains in Section 5.1): independent joint PID on e = q - q_d (eq 10),
with an integrator clamp the paper does not have (docs/model.md, section 11)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contour_control.jit import njit
from contour_control.packing import Layout
from contour_control.reference import DQ1, DQ2, Q1, Q2
from contour_control.schema import param


@dataclass(frozen=True, slots=True)
class PIDGains:
    """``pid``: tau = -(kp e + ki int(e) + kd de) per joint, e = q - q_d (eq 10), Section 5.1.

    ``integral_limit_rad_s`` clamps |int(e_i)| (anti-windup; not in the paper).
    """

    kp: tuple[float, float] = param(doc="PID proportional gains", unit="N m/rad", ge=0.0,
                                    le=1e7, runtime=True, eq="10", torque=True)
    ki: tuple[float, float] = param(doc="PID integral gains", unit="N m/(rad s)", ge=0.0,
                                    le=1e7, runtime=True, eq="10", torque=True)
    kd: tuple[float, float] = param(doc="PID derivative gains", unit="N m s/rad", ge=0.0,
                                    le=1e7, runtime=True, eq="10", torque=True)
    integral_limit_rad_s: tuple[float, float] = param(
        doc="clamp of the integral of e (anti-windup, beyond the paper)", unit="rad s",
        gt=0.0, le=1e3, runtime=True)


PID = Layout(PIDGains)
KP, KI, KD, INTEGRAL_LIMIT = PID.slots("kp", "ki", "kd", "integral_limit_rad_s")


@njit
def pid_law(
    g: np.ndarray, o: int, z1: float, z2: float, q1: float, q2: float, w1: float, w2: float,
    r: np.ndarray, b1: float, b2: float,
) -> tuple[float, float, float, float]:
    """Decoupled PID with the :class:`PIDGains` in slots ``o ..`` of ``g``: (tau1, tau2) [N m]
    and the state rate d int(e)/dt = e (z = int(e) [rad s]).

    (b1, b2) [N m] is a torque added outside this law that the proportional term is to hold
    rather than the integral: the integral runs on e - b / kp instead of e, so at its
    equilibrium kp e = b (docs/model.md section 5; 0 for none)."""
    e1 = q1 - r[Q1]
    e2 = q2 - r[Q2]
    de1 = w1 - r[DQ1]
    de2 = w2 - r[DQ2]
    kp1 = g[o + KP]
    kp2 = g[o + KP + 1]
    tau1 = -(kp1 * e1 + g[o + KI] * z1 + g[o + KD] * de1)
    tau2 = -(kp2 * e2 + g[o + KI + 1] * z2 + g[o + KD + 1] * de2)
    if kp1 > 0.0:
        e1 -= b1 / kp1
    if kp2 > 0.0:
        e2 -= b2 / kp2
    return tau1, tau2, e1, e2


@njit
def pid_constrain(g: np.ndarray, o: int, z1: float, z2: float) -> tuple[float, float]:
    """The integrator clamp |int(e_i)| <= integral_limit_rad_s_i."""
    l1 = g[o + INTEGRAL_LIMIT]
    l2 = g[o + INTEGRAL_LIMIT + 1]
    return min(l1, max(-l1, z1)), min(l2, max(-l2, z2))
