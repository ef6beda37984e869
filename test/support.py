"""Shared test helpers: simple trajectories, the paper's gains built in code, run settings,
a stepped clock for the device simulators, and line damage for fuzzing serial frames.

Nothing here reads a configuration file: the gains are those of Section 5.1 of the paper,
with the values the paper leaves open chosen below (and named so a test can override them).
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from contour_control.control import (
    ANTSMCGains,
    ControllerConfig,
    CrossCouplingGains,
    NTSMCGains,
    PIDGains,
    SurfaceGains,
    SwitchingGains,
)
from contour_control.model.two_link import (
    TwoLinkParams,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    jacobian_dot,
)
from contour_control.reference import ARC, LINE, ReferenceSample
from contour_control.simulation import SimulationConfig

ARM = TwoLinkParams()
"""The nominal arm of Section 5.1."""

SINGULARITY_THRESHOLD_RAD = 1e-3
"""Not in the paper: epsilon of the C1 continuation of sig^p near e = 0 (sliding_surface.py);
the value of config/simulation.yaml."""
UNCERTAINTY_BOUND_NM = 55.0
"""Not in the paper: NTSMC's a-priori ||K||_max = ||phi|| + ||f|| for |dq| <= 2 rad/s
(docs/model.md)."""
ESTIMATE_LIMIT_NM = (100.0, 100.0)
"""Not in the paper: projection bound of K-hat, twice the largest fault torque."""
INTEGRAL_LIMIT_RAD_S = (1.0, 1.0)
"""Not in the paper: PID anti-windup clamp of the integral of e."""


def paper_surface() -> SurfaceGains:
    """Eq (11) surface of Section 5.1: c1 = diag(10, 10), c2 = diag(10, 13.5), eta = 0.5,
    alpha/beta = 3/5."""
    return SurfaceGains(
        c1=(10.0, 10.0),
        c2=(10.0, 13.5),
        eta=(0.5, 0.5),
        alpha=3,
        beta=5,
        singularity_threshold_rad=SINGULARITY_THRESHOLD_RAD,
    )


def paper_config(controller_type: str = "ccc_antsmc", **antsmc_changes: object) -> ControllerConfig:
    """The Section 5.1 simulation gains in code (gain scale 1 N m per unit).

    PID: Kp = 4500, Ki = 150, Kd = 650 per joint. ANTSMC: upsilon = diag(50, 165), xi = 10,
    the Lyapunov-consistent adaptive law (antsmc.py) and k-hat = upsilon. CCC: Kp = 500,
    Kd = 100 with the negative-feedback sign (cross_coupling.py). ``antsmc_changes`` replace
    fields of :class:`ANTSMCGains` (e.g. ``adaptive_law="paper"``).
    """
    antsmc = ANTSMCGains(
        xi=10.0,
        adaptive_law="lyapunov",
        switching_gain="upsilon",
        estimate_limit_nm=ESTIMATE_LIMIT_NM,
    )
    return ControllerConfig(
        type=controller_type,
        model_coriolis="textbook",
        pid=PIDGains(
            kp=(4500.0, 4500.0),
            ki=(150.0, 150.0),
            kd=(650.0, 650.0),
            integral_limit_rad_s=INTEGRAL_LIMIT_RAD_S,
        ),
        surface=paper_surface(),
        switching=SwitchingGains(upsilon=(50.0, 165.0), norm="elementwise"),
        ntsmc=NTSMCGains(UNCERTAINTY_BOUND_NM),
        antsmc=replace(antsmc, **antsmc_changes),
        ccc=CrossCouplingGains(kp=500.0, kd=100.0, sign="negative_feedback"),
    )


def khz_config(controller_type: str = "ccc_antsmc") -> ControllerConfig:
    """The gains designed for a 1 kHz zero-order-hold loop (config/simulation_1khz.yaml,
    docs/model.md section 7); use with a torque limit of KHZ_TORQUE_LIMIT_NM. The paper's own
    gains diverge at 1 ms (Kd dt / M22 = 3.8 for PID; the reaching law's loop gain for SMC)."""
    surface = SurfaceGains(
        c1=(5.0, 5.0), c2=(5.0, 5.0), eta=(0.5, 0.5), alpha=3, beta=5,
        singularity_threshold_rad=1e-2,
    )  # fmt: skip
    return ControllerConfig(
        type=controller_type,
        model_coriolis="textbook",
        pid=PIDGains(
            kp=(1440.0, 272.0),
            ki=(5760.0, 1088.0),
            kd=(72.0, 13.6),
            integral_limit_rad_s=INTEGRAL_LIMIT_RAD_S,
        ),
        surface=surface,
        switching=SwitchingGains(upsilon=(180.0, 34.0), norm="elementwise"),
        ntsmc=NTSMCGains(UNCERTAINTY_BOUND_NM),
        antsmc=ANTSMCGains(2000.0, "lyapunov", "upsilon", (60.0, 20.0)),
        ccc=CrossCouplingGains(kp=1.25e6, kd=3.05e3, sign="negative_feedback",
                               form="torque_unintegrated", force_limit_n=88.5,
                               reference_gain=1.34, correction_limit_m=4.59e-4),
    )


KHZ_TORQUE_LIMIT_NM = (80.0, 20.0)
"""Actuator limit that goes with :func:`khz_config`."""


def sim_config(
    mode: str,
    duration_s: float,
    integration_step_s: float,
    initial_q_rad: tuple[float, float],
    initial_dq_rad_s: tuple[float, float] = (0.0, 0.0),
    control_period_s: float = 1e-3,
    log_period_s: float = 1e-3,
) -> SimulationConfig:
    """A :class:`SimulationConfig` with the defaults the tests share (1 kHz control and log)."""
    return SimulationConfig(
        mode=mode,
        duration_s=duration_s,
        integration_step_s=integration_step_s,
        control_period_s=control_period_s,
        log_period_s=log_period_s,
        initial_q_rad=initial_q_rad,
        initial_dq_rad_s=initial_dq_rad_s,
    )


@dataclass(frozen=True)
class SetPoint:
    """A constant joint set-point q_d held at rest for all t (a Trajectory).

    The contour geometry is a line through the set-point with direction ``theta_rad``.
    """

    q: tuple[float, float]
    duration_s: float = 1.0
    theta_rad: float = 0.0
    arm: TwoLinkParams = ARM

    def sample(self, t: float) -> ReferenceSample:
        x, y = forward_kinematics(self.arm, *self.q)
        th = self.theta_rad
        return ReferenceSample(
            t, x, y, 0.0, 0.0, 0.0, 0.0, self.q[0], self.q[1], 0.0, 0.0, 0.0, 0.0,
            kind=LINE, cx=-math.sin(th), cy=math.cos(th),
        )  # fmt: skip


@dataclass(frozen=True)
class Line:
    """Constant task-space speed along a straight line, then at rest at its end (a Trajectory).

    Joint reference by inverse kinematics on one elbow branch, dq = J^-1 v and
    ddq = J^-1 (a - Jdot dq) with a = 0 while moving; (cx, cy) = (-sin theta, cos theta).
    """

    start: tuple[float, float]
    theta_rad: float
    speed_m_s: float
    duration_s: float
    elbow: int = 1
    arm: TwoLinkParams = ARM

    def sample(self, t: float) -> ReferenceSample:
        ux, uy = math.cos(self.theta_rad), math.sin(self.theta_rad)
        moving = t < self.duration_s
        s = self.speed_m_s * min(max(t, 0.0), self.duration_s)
        x, y = self.start[0] + s * ux, self.start[1] + s * uy
        vx, vy = (self.speed_m_s * ux, self.speed_m_s * uy) if moving else (0.0, 0.0)
        q1, q2 = inverse_kinematics(self.arm, x, y, self.elbow)
        j11, j12, j21, j22 = jacobian(self.arm, q1, q2)
        det = j11 * j22 - j12 * j21
        dq1 = (j22 * vx - j12 * vy) / det
        dq2 = (j11 * vy - j21 * vx) / det
        d11, d12, d21, d22 = jacobian_dot(self.arm, q1, q2, dq1, dq2)
        ax = -(d11 * dq1 + d12 * dq2)
        ay = -(d21 * dq1 + d22 * dq2)
        ddq1 = (j22 * ax - j12 * ay) / det
        ddq2 = (j11 * ay - j21 * ax) / det
        return ReferenceSample(
            t, x, y, vx, vy, 0.0, 0.0, q1, q2, dq1, dq2, ddq1, ddq2,
            kind=LINE, cx=-uy, cy=ux,
        )  # fmt: skip


class ArcAroundBase:
    """The end effector on a circle about the base at constant speed (an ARC reference):
    q2 is constant, q1 moves at a constant rate, so the joint derivatives are exact."""

    def __init__(
        self,
        arm: TwoLinkParams = ARM,
        radius_m: float = 0.3,
        omega: float = 1.0,
        phi0: float = 0.3,
        duration_s: float = 1.0,
    ) -> None:
        self.arm, self.radius, self.omega, self.phi0 = arm, radius_m, omega, phi0
        self.duration_s = duration_s
        q1, self.q2 = inverse_kinematics(
            arm, radius_m * math.cos(phi0), radius_m * math.sin(phi0), 1
        )
        self.offset = phi0 - q1

    def sample(self, t: float) -> ReferenceSample:
        tt = min(max(t, 0.0), self.duration_s)
        w = self.omega if 0.0 <= t <= self.duration_s else 0.0
        phi = self.phi0 + self.omega * tt
        r, c, s = self.radius, math.cos(phi), math.sin(phi)
        return ReferenceSample(
            t=t,
            x=r * c,
            y=r * s,
            dx=-r * s * w,
            dy=r * c * w,
            ddx=-r * c * w * w,
            ddy=-r * s * w * w,
            q1=phi - self.offset,
            q2=self.q2,
            dq1=w,
            dq2=0.0,
            ddq1=0.0,
            ddq2=0.0,
            kind=ARC,
            cx=-c,
            cy=-s,
            centre_x=0.0,
            centre_y=0.0,
            radius=r,
            turn=1,
        )


class StepClock:
    """A device simulator's clock, stepped by the test (a monotonic time source): its
    watchdogs fire only when a test steps it, never because a loaded machine stalled."""

    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def wait_for(predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    """Poll ``predicate`` every millisecond until it holds (True) or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.001)
    return True


def damage_frame(rng: random.Random, frame: bytes) -> bytes:
    """``frame`` (a wire frame with its 0x00 delimiter) as a noisy line may deliver it: 1 to
    8 flipped bits, a burst of 1 to 6 overwritten bytes, cut short, 1 to 4 bytes inserted,
    or replaced by 1 to 60 random bytes; always ending in a delimiter. May by chance return
    ``frame`` unchanged."""
    out = bytearray(frame)
    kind = rng.randrange(5)
    if kind == 0:
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(out) * 8)
            out[i // 8] ^= 1 << (i % 8)
    elif kind == 1:
        i = rng.randrange(len(out))
        n = min(rng.randint(1, 6), len(out) - i)
        out[i:i + n] = rng.randbytes(n)
    elif kind == 2:
        del out[rng.randrange(len(out)):]
    elif kind == 3:
        i = rng.randrange(len(out) + 1)
        out[i:i] = rng.randbytes(rng.randint(1, 4))
    else:
        out = bytearray(rng.randbytes(rng.randint(1, 60)))
    return bytes(out) + b"\x00"
