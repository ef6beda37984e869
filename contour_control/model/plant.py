"""The simulated arm: eq (7) with uncertainty, faults and optional torque saturation.

:class:`Plant` holds the true plant's parameters and, in :attr:`Plant.vector`, the same as a
float64 vector (layout :data:`PLANT`), which the kernels below take: the right-hand side of
eq (7), one classical RK4 step, and the held-torque sub-steps of one control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from contour_control.jit import njit
from contour_control.model.two_link import (
    ARM_SIZE,
    CORIOLIS_VARIANTS,
    TwoLinkParams,
    arm_at,
    coriolis_matrix,
    gravity,
    inertia,
)
from contour_control.model.uncertainty import (
    FAULT,
    ActuatorFault,
    UncertaintyConfig,
    fault_torque,
    lumped_uncertainty,
)
from contour_control.packing import Struct
from contour_control.schema import param

State = tuple[float, float, float, float]
"""Plant state (q1, q2, dq1, dq2) [rad, rad, rad/s, rad/s]."""


@dataclass(frozen=True, slots=True)
class PlantSettings:
    """``plant``: the simulated arm's Coriolis form and actuator saturation."""

    coriolis: str = param("textbook", doc="Coriolis form of the simulated arm: the "
                          "Christoffel matrix or the matrix printed under eq (43)",
                          choices=CORIOLIS_VARIANTS, eq="43")
    torque_saturation: bool = param(False, doc="saturate the simulated actuators at "
                                    "torque_limit_nm (beyond the paper)")
    torque_limit_nm: tuple[float, float] = param(
        (1000.0, 1000.0), doc="simulated actuator limit per joint (with torque_saturation)",
        unit="N m", gt=0.0, le=1e6)


@dataclass(frozen=True, slots=True)
class PlantConfig:
    """The true plant of the simulated arm: ``plant``, ``uncertainty`` and ``fault`` of the
    ``bridge_node`` section together."""

    coriolis: str
    torque_saturation: bool
    torque_limit_nm: tuple[float, float]
    uncertainty_scale: float
    fault: ActuatorFault

    @classmethod
    def from_groups(cls, plant: PlantSettings, uncertainty: UncertaintyConfig,
                    fault: ActuatorFault) -> PlantConfig:
        return cls(plant.coriolis, plant.torque_saturation, plant.torque_limit_nm,
                   uncertainty.scale, fault)

    @property
    def effective_torque_limit_nm(self) -> tuple[float, float]:
        """The actuator limit the plant applies [N m]: ``torque_limit_nm`` if
        ``torque_saturation``, else unlimited (inf, inf)."""
        return self.torque_limit_nm if self.torque_saturation else (math.inf, math.inf)

    def build(self, arm: TwoLinkParams, limit_nm: tuple[float, float] | None = None) -> Plant:
        """The simulated plant on the true ``arm``; ``limit_nm`` replaces the actuator limit
        (contour-sim adds the safety layer's clamp, which every torque passes in ROS)."""
        limit = self.effective_torque_limit_nm if limit_nm is None else limit_nm
        return Plant(arm, self.coriolis, self.uncertainty_scale, self.fault, limit)


PLANT = Struct((
    ("coriolis", 1),
    ("uncertainty_scale", 1),
    ("fault_active", 1),
    ("fault", FAULT),
    ("torque_limit_nm", 2),
    ("arm", ARM_SIZE),
))
"""The plant vector: Coriolis variant (index of ``CORIOLIS_VARIANTS``), uncertainty scale,
fault on (1) or off (0), the fault (layout ``uncertainty.FAULT``), the actuator limit per
joint (inf: none) and the true arm (``TwoLinkParams`` fields)."""
P_CORIOLIS, P_UNCERTAINTY, P_FAULT_ON, P_FAULT, P_LIMIT, P_ARM = PLANT.slots(
    "coriolis", "uncertainty_scale", "fault_active", "fault", "torque_limit_nm", "arm")


@dataclass(frozen=True, slots=True)
class Plant:
    """M qdd + C qd + G + phi = sat(tau) + f (eq 7), integrated with fixed-step RK4.

    Attributes
    ----------
    arm : the true physical parameters.
    coriolis_variant : "textbook" (physical) or "paper" (eq 43 as printed).
    uncertainty_scale : multiplies phi of Section 5.1; 0 gives the nominal plant.
    fault : actuator fault; ``None`` for a healthy arm.
    torque_limit_nm : per-joint actuator saturation |tau_i| <= limit_i (inf: none).
    vector : all of the above as the kernels take it (:data:`PLANT`); do not modify it
        (numba would compile every kernel a second time for a read-only array).
    """

    arm: TwoLinkParams = field(default_factory=TwoLinkParams)
    coriolis_variant: str = "textbook"
    uncertainty_scale: float = 1.0
    fault: ActuatorFault | None = None
    torque_limit_nm: tuple[float, float] = (math.inf, math.inf)
    vector: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.coriolis_variant not in CORIOLIS_VARIANTS:
            raise ValueError(f"coriolis variant must be one of {CORIOLIS_VARIANTS}, got "
                             f"{self.coriolis_variant!r}")
        fault = self.fault
        v = np.array(PLANT.pack({
            "coriolis": [CORIOLIS_VARIANTS.index(self.coriolis_variant)],
            "uncertainty_scale": [self.uncertainty_scale],
            "fault_active": [fault is not None],
            "fault": FAULT.values(fault) if fault is not None else [0.0] * FAULT.size,
            "torque_limit_nm": self.torque_limit_nm,
            "arm": self.arm,
        }))
        object.__setattr__(self, "vector", v)

    def applied_torque(self, tau1: float, tau2: float) -> tuple[float, float]:
        """Commanded torque after actuator saturation [N m]."""
        return applied_torque(self.vector, tau1, tau2)

    def acceleration(
        self, t: float, q1: float, q2: float, dq1: float, dq2: float, tau1: float, tau2: float
    ) -> tuple[float, float]:
        """Joint accelerations for an applied (already saturated) torque [rad/s^2]."""
        return acceleration(self.vector, t, q1, q2, dq1, dq2, tau1, tau2)

    def rk4_step(self, t: float, x: State, tau1: float, tau2: float, h: float) -> State:
        """One classical Runge-Kutta step of length h with the torque held constant."""
        return rk4_step(self.vector, t, x[0], x[1], x[2], x[3], tau1, tau2, h)


@njit
def applied_torque(p: np.ndarray, tau1: float, tau2: float) -> tuple[float, float]:
    """Commanded torque after actuator saturation |tau_i| <= limit_i [N m]."""
    l1 = p[P_LIMIT]
    l2 = p[P_LIMIT + 1]
    return min(l1, max(-l1, tau1)), min(l2, max(-l2, tau2))


@njit
def acceleration(
    p: np.ndarray, t: float, q1: float, q2: float, dq1: float, dq2: float, tau1: float,
    tau2: float,
) -> tuple[float, float]:
    """qdd = M^-1 (tau + f - C dq - G - phi) of eq (7) for an applied (already saturated)
    torque [rad/s^2], plant vector ``p``."""
    arm = arm_at(p, P_ARM)
    m11, m12, m22 = inertia(arm, q2)
    c11, c12, c21, c22 = coriolis_matrix(arm, q2, dq1, dq2, int(p[P_CORIOLIS]))
    g1, g2 = gravity(arm, q1, q2)
    rhs1 = tau1 - c11 * dq1 - c12 * dq2 - g1
    rhs2 = tau2 - c21 * dq1 - c22 * dq2 - g2
    scale = p[P_UNCERTAINTY]
    if scale != 0.0:
        phi1, phi2 = lumped_uncertainty(q1, q2, dq1, dq2, scale)
        rhs1 -= phi1
        rhs2 -= phi2
    if p[P_FAULT_ON] != 0.0:
        f1, f2 = fault_torque(p, P_FAULT, t, q1, q2, dq1, dq2)
        rhs1 += f1
        rhs2 += f2
    det = m11 * m22 - m12 * m12
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det


@njit
def rk4_step(
    p: np.ndarray, t: float, q1: float, q2: float, w1: float, w2: float, tau1: float,
    tau2: float, h: float,
) -> tuple[float, float, float, float]:
    """One classical Runge-Kutta step of length h from (q, dq) at t with the torque held
    (saturated first): the new (q1, q2, dq1, dq2)."""
    tau1, tau2 = applied_torque(p, tau1, tau2)
    a1, a2 = acceleration(p, t, q1, q2, w1, w2, tau1, tau2)
    hh = 0.5 * h
    t2 = t + hh
    b1, b2 = acceleration(p, t2, q1 + hh * w1, q2 + hh * w2, w1 + hh * a1, w2 + hh * a2,
                          tau1, tau2)
    v1, v2 = w1 + hh * a1, w2 + hh * a2
    c1, c2 = acceleration(p, t2, q1 + hh * v1, q2 + hh * v2, w1 + hh * b1, w2 + hh * b2,
                          tau1, tau2)
    u1, u2 = w1 + hh * b1, w2 + hh * b2
    r1, r2 = w1 + h * c1, w2 + h * c2
    d1, d2 = acceleration(p, t + h, q1 + h * u1, q2 + h * u2, r1, r2, tau1, tau2)
    s = h / 6.0
    return (
        q1 + s * (w1 + 2.0 * v1 + 2.0 * u1 + r1),
        q2 + s * (w2 + 2.0 * v2 + 2.0 * u2 + r2),
        w1 + s * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        w2 + s * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
    )


@njit
def _sign(v: float) -> float:
    return math.copysign(1.0, v) if v != 0.0 else 0.0


@njit
def held_steps(
    p: np.ndarray, t0: float, k0: int, n: int, h: float, q1: float, q2: float, w1: float,
    w2: float, tau1: float, tau2: float, fc1: float, fc2: float, fv1: float, fv2: float,
) -> tuple[float, float, float, float, float, float]:
    """``n`` RK4 steps of length h from sub-step ``k0`` (time t0 + k0 h) with the torque
    held, as the simulated rig advances one control period: the new (q1, q2, dq1, dq2) and
    the torque the actuators hold over the period (:func:`applied_torque` of the command)
    [N m]. Drive friction (Coulomb fc, viscous fv per joint; zero for none) is subtracted
    from the torque with the velocity at the start of each sub-step, and held over it."""
    friction = fc1 != 0.0 or fc2 != 0.0 or fv1 != 0.0 or fv2 != 0.0
    for j in range(n):
        u1 = tau1
        u2 = tau2
        if friction:
            u1 -= fc1 * _sign(w1) + fv1 * w1
            u2 -= fc2 * _sign(w2) + fv2 * w2
        q1, q2, w1, w2 = rk4_step(p, t0 + (k0 + j) * h, q1, q2, w1, w2, u1, u2, h)
    a1, a2 = applied_torque(p, tau1, tau2)
    return q1, q2, w1, w2, a1, a2
