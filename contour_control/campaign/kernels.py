"""Vectorised laws: the scalar closed forms and controllers, one numpy function per law.

Every function here mirrors one scalar function of the core operation for operation (same
order of additions and multiplications), with each per-scenario quantity an array of shape
``(S,)`` over the scenario axis and every shared quantity (gains, the reference sample, the
plant's arm) a plain float. So a batch of one reproduces the scalar single run to
floating-point round-off (numpy's ``sin``/``cos``/``exp`` may differ from ``math``'s in the
last bit; docs/campaign.md states the tolerance).

The reference sample is a :class:`RefRow`: one row of the shared reference grid, as floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from contour_control.control.sliding_surface import PowerTerm, SlidingSurface
from contour_control.model.two_link import TwoLinkParams

Arr = np.ndarray
Pair = tuple[Arr, Arr]


class RefRow(NamedTuple):
    """One reference sample (:class:`contour_control.reference.ReferenceSample`) as floats."""

    x: float
    y: float
    dx: float
    dy: float
    q1: float
    q2: float
    dq1: float
    dq2: float
    ddq1: float
    ddq2: float
    kind: int
    cx: float
    cy: float
    centre_x: float
    centre_y: float
    radius: float
    turn: float


@dataclass(frozen=True)
class ArmArrays:
    """Closed-form constants of one arm per scenario (arrays (S,)) or shared (floats).

    Mirrors ``TwoLinkParams.inertia_constants`` (a, b, d), ``gravity_constants`` (g1, g2),
    the Coriolis factor m2 l1 r2 and the link lengths (eq 43, Section 5.1).
    """

    a: Arr | float
    b: Arr | float
    d: Arr | float
    g1: Arr | float
    g2: Arr | float
    h: Arr | float
    l1: Arr | float
    l2: Arr | float

    @classmethod
    def from_params(cls, arms: list[TwoLinkParams]) -> ArmArrays:
        """Stack a list of :class:`TwoLinkParams` (one per scenario) into arrays."""
        consts = [
            (*p.inertia_constants, *p.gravity_constants, p.m2 * p.l1 * p.r2, p.l1, p.l2)
            for p in arms
        ]
        cols = np.array(consts, dtype=float).reshape(len(arms), 8).T
        return cls(*(np.ascontiguousarray(c) for c in cols))

    @classmethod
    def shared(cls, p: TwoLinkParams) -> ArmArrays:
        """The constants of one arm as floats (the plant's true arm, common to all scenarios)."""
        a, b, d = p.inertia_constants
        g1, g2 = p.gravity_constants
        return cls(a, b, d, g1, g2, p.m2 * p.l1 * p.r2, p.l1, p.l2)

    def take(self, idx: Arr) -> ArmArrays:
        """The scenarios ``idx`` (shared floats stay as they are)."""
        values = self.__dict__.values()
        return ArmArrays(*(v[idx] if isinstance(v, np.ndarray) else v for v in values))


# ------------------------------------------------------------------ model (model/two_link.py)
def inertia(p: ArmArrays, q2: Arr) -> tuple[Arr, Arr, Arr | float]:
    """M(q) of eq (43) as (M11, M12, M22); mirrors ``two_link.inertia``."""
    bc = p.b * np.cos(q2)
    return p.a + 2.0 * bc, p.d + bc, p.d


def coriolis(p: ArmArrays, q2: Arr, dq1: Arr, dq2: Arr, variant: str) -> tuple[Arr, ...]:
    """C(q, dq) as (C11, C12, C21, C22); mirrors ``two_link.coriolis`` (textbook | paper)."""
    h = p.h * np.sin(q2)
    if variant == "textbook":
        return -h * dq2, -h * (dq1 + dq2), h * dq1, 0.0
    return -2.0 * h * dq2, -2.0 * h * (dq1 + dq2), -2.0 * h * dq1, 0.0


def gravity(p: ArmArrays, q1: Arr, q2: Arr) -> Pair:
    """G(q) of eq (43); mirrors ``two_link.gravity``."""
    g12 = p.g2 * np.cos(q1 + q2)
    return p.g1 * np.cos(q1) + g12, g12


def forward_kinematics(p: ArmArrays, q1: Arr, q2: Arr) -> Pair:
    """End-effector position (x, y) [m]; mirrors ``two_link.forward_kinematics``."""
    q12 = q1 + q2
    return p.l1 * np.cos(q1) + p.l2 * np.cos(q12), p.l1 * np.sin(q1) + p.l2 * np.sin(q12)


def jacobian(p: ArmArrays, q1: Arr, q2: Arr) -> tuple[Arr, Arr, Arr, Arr]:
    """J(q) of Section 5.1 (below eq 44); mirrors ``two_link.jacobian``."""
    q12 = q1 + q2
    s12 = p.l2 * np.sin(q12)
    c12 = p.l2 * np.cos(q12)
    return -p.l1 * np.sin(q1) - s12, -s12, p.l1 * np.cos(q1) + c12, c12


# ------------------------------------------------------ uncertainty and faults (uncertainty.py)
def lumped_uncertainty(q1: Arr, q2: Arr, dq1: Arr, dq2: Arr, scale: Arr) -> Pair:
    """phi(q, dq) of Section 5.1 times ``scale``; mirrors ``uncertainty.lumped_uncertainty``."""
    phi1 = 0.5 * dq1 + np.sin(3.0 * q1) + 0.5 * np.sin(dq1)
    phi2 = 1.3 * dq2 - 1.8 * np.sin(2.0 * q2) + 1.1 * np.sin(dq2)
    return scale * phi1, scale * phi2


def fault_profile(t: float, onset_time_s: Arr, evolution_rate_per_s: Arr) -> Arr:
    """gamma(t - T_f) of eq (9); mirrors ``uncertainty.fault_profile``.

    max(t - T_f, 0) is exactly t - T_f after onset and gives 1 - exp(-0) = 0 before it, so the
    branch of the scalar form needs no ``where``.
    """
    return 1.0 - np.exp(-evolution_rate_per_s * np.maximum(t - onset_time_s, 0.0))


@dataclass(frozen=True)
class FaultArrays:
    """Per-scenario :class:`ActuatorFault` parameters, each (S, 2): T_f, sigma, scale (eq 9).

    ``first_onset_s`` (the earliest T_f of a joint with a non-zero scale) and ``joints`` (the
    joints with a non-zero scale in some scenario) let :func:`fault_torque` skip work whose
    result is exactly zero.
    """

    onset_time_s: Arr
    evolution_rate_per_s: Arr
    magnitude_scale: Arr
    first_onset_s: float = field(init=False)
    joints: tuple[bool, bool] = field(init=False)

    def __post_init__(self) -> None:
        live = self.magnitude_scale != 0.0
        onsets = self.onset_time_s[live]
        object.__setattr__(self, "first_onset_s", float(onsets.min()) if onsets.size else math.inf)
        object.__setattr__(self, "joints", (bool(live[:, 0].any()), bool(live[:, 1].any())))

    def take(self, idx: Arr) -> FaultArrays:
        return FaultArrays(
            self.onset_time_s[idx], self.evolution_rate_per_s[idx], self.magnitude_scale[idx]
        )


def fault_torque(
    fault: FaultArrays, t: float, q1: Arr, q2: Arr, dq1: Arr, dq2: Arr
) -> tuple[Arr | float, Arr | float]:
    """f = scale gamma(t - T_f) phi_f(q, dq) (eqs 7-9); mirrors ``ActuatorFault.torque``.

    Where the scalar form returns exact zeros (gamma = 0 before T_f, or a zero scale) this
    returns 0.0 or 0 * phi_f, both of which add to the right-hand side as exact zeros.
    """
    if t < fault.first_onset_s:
        return 0.0, 0.0
    on, sig, mag = fault.onset_time_s, fault.evolution_rate_per_s, fault.magnitude_scale
    phi_f = 30.0 * np.sin(q1 * q2) + 19.0 * np.cos(dq1 * dq2)
    f1 = fault_profile(t, on[:, 0], sig[:, 0]) * mag[:, 0] * phi_f if fault.joints[0] else 0.0
    f2 = fault_profile(t, on[:, 1], sig[:, 1]) * mag[:, 1] * phi_f if fault.joints[1] else 0.0
    return f1, f2


# ------------------------------------------------------------------------- plant (plant.py)
@dataclass(frozen=True)
class PlantArrays:
    """The true plant of eq (7) per scenario: shared arm, per-scenario uncertainty and fault."""

    arm: ArmArrays
    coriolis_variant: str
    uncertainty_scale: Arr
    fault: FaultArrays
    torque_limit_nm: tuple[float, float]

    def take(self, idx: Arr) -> PlantArrays:
        return PlantArrays(
            self.arm,
            self.coriolis_variant,
            self.uncertainty_scale[idx],
            self.fault.take(idx),
            self.torque_limit_nm,
        )


def applied_torque(plant: PlantArrays, tau1: Arr, tau2: Arr) -> Pair:
    """Actuator saturation |tau_i| <= limit_i; mirrors ``Plant.applied_torque``."""
    l1, l2 = plant.torque_limit_nm
    return np.minimum(l1, np.maximum(-l1, tau1)), np.minimum(l2, np.maximum(-l2, tau2))


def plant_acceleration(
    plant: PlantArrays, t: float, q1: Arr, q2: Arr, dq1: Arr, dq2: Arr, tau1: Arr, tau2: Arr
) -> Pair:
    """qdd = M^-1 (tau + f - C dq - G - phi) of eq (7); mirrors ``Plant.acceleration``.

    The uncertainty is always subtracted (scale 0 subtracts exact zeros, as the scalar form's
    skipped branch does).
    """
    p = plant.arm
    m11, m12, m22 = inertia(p, q2)
    c11, c12, c21, c22 = coriolis(p, q2, dq1, dq2, plant.coriolis_variant)
    g1, g2 = gravity(p, q1, q2)
    rhs1 = tau1 - c11 * dq1 - c12 * dq2 - g1
    rhs2 = tau2 - c21 * dq1 - c22 * dq2 - g2
    phi1, phi2 = lumped_uncertainty(q1, q2, dq1, dq2, plant.uncertainty_scale)
    rhs1 = rhs1 - phi1
    rhs2 = rhs2 - phi2
    f1, f2 = fault_torque(plant.fault, t, q1, q2, dq1, dq2)
    rhs1 = rhs1 + f1
    rhs2 = rhs2 + f2
    det = m11 * m22 - m12 * m12
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det


def plant_rk4_step(
    plant: PlantArrays, t: float, x: tuple[Arr, Arr, Arr, Arr], tau1: Arr, tau2: Arr, h: float
) -> tuple[Arr, Arr, Arr, Arr]:
    """One RK4 step with the torque held (zero-order hold); mirrors ``Plant.rk4_step``."""
    tau1, tau2 = applied_torque(plant, tau1, tau2)
    q1, q2, w1, w2 = x
    a1, a2 = plant_acceleration(plant, t, q1, q2, w1, w2, tau1, tau2)
    hh = 0.5 * h
    t2 = t + hh
    b1, b2 = plant_acceleration(
        plant, t2, q1 + hh * w1, q2 + hh * w2, w1 + hh * a1, w2 + hh * a2, tau1, tau2
    )
    v1, v2 = w1 + hh * a1, w2 + hh * a2
    c1, c2 = plant_acceleration(
        plant, t2, q1 + hh * v1, q2 + hh * v2, w1 + hh * b1, w2 + hh * b2, tau1, tau2
    )
    u1, u2 = w1 + hh * b1, w2 + hh * b2
    r1, r2 = w1 + h * c1, w2 + h * c2
    d1, d2 = plant_acceleration(plant, t + h, q1 + h * u1, q2 + h * u2, r1, r2, tau1, tau2)
    s = h / 6.0
    return (
        q1 + s * (w1 + 2.0 * v1 + 2.0 * u1 + r1),
        q2 + s * (w2 + 2.0 * v2 + 2.0 * u2 + r2),
        w1 + s * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        w2 + s * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
    )


# ------------------------------------------------ sliding surface (control/sliding_surface.py)
def power_term(term: PowerTerm, e: Arr) -> Pair:
    """(sig^p(e), d sig^p/de) with the continuation below the threshold (eqs 11-12); mirrors
    ``PowerTerm.value_and_slope``."""
    p = term.power
    a = np.abs(e)
    with np.errstate(divide="ignore", invalid="ignore"):
        mag = a**p
        value = np.where(e > 0.0, mag, -mag)
        slope = p * mag / a
    if p >= 1.0:
        zero = a == 0.0
        if zero.any():
            value = np.where(zero, 0.0, value)
            slope = np.where(zero, 1.0 if p == 1.0 else 0.0, slope)
        return value, slope
    r1, r2 = term._coefficients
    inner = a < term.threshold
    value = np.where(inner, r1 * e + r2 * e * a, value)
    slope = np.where(inner, r1 + 2.0 * r2 * a, slope)
    return value, slope


def surface_joint(surface: SlidingSurface, i: int, e: Arr, de: Arr) -> Pair:
    """(s_i, n_i) of eqs (11)-(12) for joint i; mirrors ``SlidingSurface.evaluate``."""
    v1, d1 = power_term(surface.terminal[i], e)
    v2, d2 = power_term(surface.fast[i], e)
    c1 = surface.c1[i]
    c2 = surface.c2[i]
    return de + c1 * v1 + c2 * v2, (c1 * d1 + c2 * d2) * de


# ----------------------------------------------------------- SMC terms (control/smc_terms.py)
def sliding_variables(
    surface: SlidingSurface, q1: Arr, q2: Arr, w1: Arr, w2: Arr, ref: RefRow
) -> tuple[Arr, Arr, Arr, Arr]:
    """(s1, s2, n1, n2) (eqs 10-12); mirrors ``smc_terms.sliding_variables``."""
    s1, n1 = surface_joint(surface, 0, q1 - ref.q1, w1 - ref.dq1)
    s2, n2 = surface_joint(surface, 1, q2 - ref.q2, w2 - ref.dq2)
    return s1, s2, n1, n2


def equivalent_control(
    model: ArmArrays,
    variant: str,
    q1: Arr,
    q2: Arr,
    w1: Arr,
    w2: Arr,
    ref: RefRow,
    s1: Arr,
    s2: Arr,
    n1: Arr,
    n2: Arr,
) -> Pair:
    """u_eq = M (qdd_d - n) + C (dq - s) + G (eq 17); mirrors ``smc_terms.equivalent_control``."""
    m11, m12, m22 = inertia(model, q2)
    c11, c12, c21, c22 = coriolis(model, q2, w1, w2, variant)
    g1, g2 = gravity(model, q1, q2)
    a1 = ref.ddq1 - n1
    a2 = ref.ddq2 - n2
    v1 = w1 - s1
    v2 = w2 - s2
    u1 = m11 * a1 + m12 * a2 + c11 * v1 + c12 * v2 + g1
    u2 = m12 * a1 + m22 * a2 + c21 * v1 + c22 * v2 + g2
    return u1, u2


def reaching_term(s1: Arr, s2: Arr, norm: str) -> Pair:
    """w = s|s| + sgn(s)|s| of eqs (20)/(26); mirrors ``smc_terms.reaching_term``."""
    if norm == "elementwise":
        return s1 * np.abs(s1) + s1, s2 * np.abs(s2) + s2
    r = np.hypot(s1, s2)
    return r * (s1 + np.sign(s1)), r * (s2 + np.sign(s2))
