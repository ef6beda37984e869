"""Backend-independent safety layer: watchdog, torque and position limits, following error.

ROS-free and clock-free: every call takes the time ``t_s`` on one time base chosen by the
caller (the sample time in lockstep, the node's clock on the rig). Any trip latches a
fault; from then on the output is zero torque until :meth:`SafetyLayer.arm` is called again.
A rejected command is never applied: the previous accepted one (or zero) stays in force.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from enum import Enum

import numpy as np

from contour_control.contour import monitor
from contour_control.model.two_link import TwoLinkParams
from hardware_bridge.backends.base import JointSample, check_torque
from hardware_bridge.config import SafetyConfig

ZERO = (0.0, 0.0)


class Silence(Enum):
    """A watchdog check's verdict on the time since a command was last heard."""

    HEARD = "heard"
    OWN_STALL = "own stall"
    SILENT = "silent"


def judge_silence(now_s: float, last_check_s: float, last_heard_s: float,
                  timeout_s: float) -> Silence:
    """Judge the controller's silence, not the watchdog's own [s, one time base].

    SILENT when nothing was heard for longer than ``timeout_s``, unless the checker itself
    had not run for longer than that while the controller was still heard at its previous
    check (its process stalled: a large message to decode, the machine's load): then the
    commands that came meanwhile are still waiting to be read, the verdict is OWN_STALL, and
    the next check judges. One stall is forgiven, not a series: checks that keep coming
    slower than the timeout trip at the second.
    """
    if now_s - last_heard_s <= timeout_s:
        return Silence.HEARD
    if now_s - last_check_s > timeout_s and last_check_s - last_heard_s <= timeout_s:
        return Silence.OWN_STALL
    return Silence.SILENT


@dataclass(slots=True)
class SafetyCounters:
    commands_accepted: int = 0
    commands_rejected: int = 0
    """NaN/Inf, wrong length or non-numeric commands."""
    commands_clamped: int = 0
    """Accepted commands with at least one joint clamped to ``torque_limit_nm``."""
    watchdog_trips: int = 0
    own_stalls: int = 0
    """Outputs after the bridge itself was silent longer than the command timeout: the
    watchdog did not judge the controller on them (the commands that waited are read
    first)."""
    position_limit_trips: int = 0
    following_error_trips: int = 0
    contour_error_trips: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class SafetyLayer:
    """Filters torque commands on their way to a backend.

    Parameters
    ----------
    config : limits and timeouts (``safety.*``).
    arm : the arm whose forward kinematics give the end effector for the contour-error
        check (eq 40); the paper's arm by default.
    """

    def __init__(self, config: SafetyConfig, arm: TwoLinkParams | None = None) -> None:
        self.config = config
        self.arm_params = arm if arm is not None else TwoLinkParams()
        self._arm = np.array(self.arm_params, dtype=float)
        self.counters = SafetyCounters()
        self.fault: str | None = "not armed"
        self._command = ZERO
        self._t_command = -math.inf
        self._t_output = -math.inf

    @property
    def tripped(self) -> bool:
        return self.fault is not None

    def arm(self, t_s: float) -> None:
        """Clear the latch; the watchdog runs from ``t_s`` with zero torque held."""
        self.fault = None
        self._command = ZERO
        self._t_command = self._t_output = t_s

    def trip(self, reason: str) -> None:
        """Latch ``reason`` (the first one is kept) and hold zero torque."""
        if self.fault is None:
            self.fault = reason
        self._command = ZERO

    def command(self, t_s: float, tau_nm: Sequence[float]) -> bool:
        """Offer a new command; returns False (and counts it) if it is rejected.

        A rejected command does not refresh the watchdog. Accepted commands are clamped
        per joint to ``torque_limit_nm``.
        """
        tau = check_torque(tau_nm)
        if tau is None:
            self.counters.commands_rejected += 1
            return False
        l1, l2 = self.config.torque_limit_nm
        c1, c2 = min(l1, max(-l1, tau[0])), min(l2, max(-l2, tau[1]))
        if (c1, c2) != tau:
            self.counters.commands_clamped += 1
        self.counters.commands_accepted += 1
        if self.fault is None:
            self._command = (c1, c2)
        self._t_command = t_s
        return True

    def check_position(self, sample: JointSample | None) -> bool:
        """Whether a (valid) state is inside ``position_min_rad``/``position_max_rad``; a
        state outside trips. Invalid or missing states pass (nothing was measured)."""
        if sample is None or not sample.valid:
            return True
        cfg = self.config
        (q1, q2), low, high = sample.position_rad, cfg.position_min_rad, cfg.position_max_rad
        if low[0] <= q1 <= high[0] and low[1] <= q2 <= high[1]:
            return True
        i = 0 if not low[0] <= q1 <= high[0] else 1
        self.counters.position_limit_trips += 1
        self.trip(f"position limit: joint {i + 1} at {sample.position_rad[i]:.4f} rad outside "
                  f"[{low[i]}, {high[i]}]")
        return False

    def check_state(self, sample: JointSample | None, ref: np.ndarray | None = None) -> bool:
        """Whether a state is safe to apply a torque after; one that is not trips.

        The position limits (:meth:`check_position`) and, given ``ref``, the reference row
        at the state's time (contour_control.reference layout), the joint following-error
        and the contour-error (eq 40) bounds: the errors are those the controller reports
        (``contour.monitor``). Invalid or missing states pass (nothing was measured).
        """
        if sample is None or not sample.valid:
            return True
        if not self.check_position(sample):
            return False
        if ref is None:
            return True
        cfg = self.config
        (q1, q2), (w1, w2) = sample.position_rad, sample.velocity_rad_s
        errors = monitor(self._arm, q1, q2, w1, w2, ref)
        bound = cfg.following_error_rad
        if abs(errors[4]) > bound[0] or abs(errors[5]) > bound[1]:
            i = 0 if abs(errors[4]) > bound[0] else 1
            e = errors[4 + i]  # q - q_d
            self.counters.following_error_trips += 1
            self.trip(f"following error: joint {i + 1} q - q_d = {e:.4f} rad "
                      f"(bound {bound[i]})")
            return False
        eps = errors[0]
        if abs(eps) > cfg.contour_error_m:
            self.counters.contour_error_trips += 1
            self.trip(f"contour error {eps:.5f} m (bound {cfg.contour_error_m})")
            return False
        return True

    def output(self, t_s: float) -> tuple[float, float]:
        """The torque to apply at ``t_s`` [N m]: the last accepted command, or zero after a
        trip, a watchdog trip included (the state it follows was checked by
        :meth:`check_state`)."""
        if self.fault is not None:
            return ZERO
        timeout_s = self.config.command_timeout_s
        verdict = judge_silence(t_s, self._t_output, self._t_command, timeout_s)
        self._t_output = t_s
        if verdict is Silence.OWN_STALL:  # the device-side timeouts bound the stall
            self.counters.own_stalls += 1
        elif verdict is Silence.SILENT:
            self.counters.watchdog_trips += 1
            self.trip(f"watchdog: no command for {t_s - self._t_command:.4f} s "
                      f"(> {timeout_s} s)")
            return ZERO
        return self._command
