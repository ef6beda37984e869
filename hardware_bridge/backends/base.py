"""The one interface between the controller side and the arm: every backend implements it.

A backend turns joint torques [N m] into actuator commands and actuator feedback into
:class:`JointSample` values in SI units. It keeps :class:`HealthCounters` and, on any
fault it detects (lost feedback, a drive fault, a bus error), latches ``fault`` and puts the
actuators into the safe state: zero torque, power stage disabled. Only :meth:`clear_fault`
followed by :meth:`enable` leaves that state.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import NamedTuple


class BackendError(RuntimeError):
    """A backend cannot do what was asked (open, enable); the message says why."""


class JointSample(NamedTuple):
    """One measurement of both joints (immutable; a named tuple: built once per cycle, it
    costs less than a frozen dataclass, which sets each field through ``object.__setattr__``).

    Attributes
    ----------
    t : sample time [s] on the backend's time base (simulated time, or the drives' cycle
        count times the period).
    position_rad, velocity_rad_s : measured joint position [rad] and velocity [rad/s].
    effort_nm : torque the actuators apply at the joints [N m] (after their saturation).
    valid : False when this sample is not fresh (missed or rejected feedback, fault); the
        values are then the last good ones and must not be trusted for control.
    """

    t: float
    position_rad: tuple[float, float]
    velocity_rad_s: tuple[float, float]
    effort_nm: tuple[float, float]
    valid: bool = True

    def stale(self) -> JointSample:
        """The same values marked not fresh (``valid`` False): a missed or rejected cycle."""
        return JointSample(self.t, self.position_rad, self.velocity_rad_s, self.effort_nm, False)


NO_SAMPLE = JointSample(0.0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), False)
"""What a link backend reports before its first good feedback: zeros, not valid."""


@dataclass(slots=True)
class HealthCounters:
    """Monotonic counters of one backend's traffic and faults."""

    frames_sent: int = 0
    frames_received: int = 0
    frames_dropped: int = 0
    """Frames received but discarded: corrupt (CRC), truncated, malformed, out of order."""
    corrupt_frames: int = 0
    truncated_frames: int = 0
    out_of_order_frames: int = 0
    missed_feedback: int = 0
    """Cycles in which a joint's feedback did not arrive in time."""
    emergencies: int = 0
    bus_errors: int = 0
    """Failed sends, bus-off, error frames."""
    drive_dropouts: int = 0
    """A drive left its enabled state on its own."""
    faults: int = 0
    """Times the backend latched a fault and went to the safe state."""

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class Backend(ABC):
    """Lifecycle: ``open() -> enable() -> (read_state(), write_torque())* -> disable() ->
    close()``. Use :func:`session` (or the backend as a context manager) so that the
    actuators always end disabled with zero torque.

    Timing: each :meth:`read_state` is one control cycle. In lockstep mode it advances the
    arm (simulated, or the drives via SYNC) by exactly one period and returns the state at
    the new cycle; the first call after :meth:`enable` returns the state at the start.
    :meth:`write_torque` sets the torque held (zero-order hold) until the next command.
    """

    def __init__(self) -> None:
        self.counters = HealthCounters()
        self.fault: str | None = None
        self._enabled = False

    @property
    def enabled(self) -> bool:
        """True while the actuators are powered and follow torque commands."""
        return self._enabled

    @abstractmethod
    def open(self) -> None:
        """Connect to the actuators (bus, port, simulation) without powering them."""

    @abstractmethod
    def enable(self) -> None:
        """Power the actuators with zero torque; raises :class:`BackendError` on failure."""

    @abstractmethod
    def read_state(self) -> JointSample:
        """One cycle: the current joint state (``valid`` False if it is not fresh)."""

    @abstractmethod
    def write_torque(self, tau_nm: Sequence[float]) -> None:
        """Command joint torques [N m]; ignored (zero is sent) while faulted or disabled."""

    @abstractmethod
    def disable(self) -> None:
        """Zero torque, then remove power. Must not raise, also on a broken link."""

    @abstractmethod
    def close(self) -> None:
        """Release the link. Must not raise."""

    def restart(self) -> None:
        """Put the arm back in its initial state at time 0 (the simulated plant only: a real
        arm does not go back); raises :class:`BackendError` elsewhere."""
        raise BackendError(f"{type(self).__name__} cannot restart: only the simulated plant "
                           "goes back to its initial state")

    def latch_fault(self, reason: str) -> None:
        """Latch ``reason`` (the first one wins), count it, and go to the safe state."""
        if self.fault is None:
            self.fault = reason
            self.counters.faults += 1
        self._safe_state()

    def clear_fault(self) -> None:
        """Forget the latched fault; the actuators stay disabled until :meth:`enable`."""
        self.fault = None

    def _safe_state(self) -> None:
        """Zero torque and disable; subclasses send what their link needs."""
        self.disable()

    def __enter__(self) -> Backend:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        shutdown(self)


def shutdown(backend: Backend) -> None:
    """Zero torque, disable and close, each step attempted even if an earlier one fails."""
    try:
        if backend.enabled:
            backend.write_torque((0.0, 0.0))
    except Exception:  # the next steps must run whatever went wrong
        pass
    try:
        backend.disable()
    finally:
        backend.close()


@contextmanager
def session(backend: Backend, enable: bool = True) -> Iterator[Backend]:
    """Open (and enable) ``backend``; on leaving, also by an exception or KeyboardInterrupt,
    command zero torque, disable and close."""
    backend.open()
    try:
        if enable:
            backend.enable()
        yield backend
    finally:
        shutdown(backend)


def check_torque(tau_nm: Sequence[float]) -> tuple[float, float] | None:
    """The command as two finite floats, or None if it is malformed (length, type, NaN/Inf)."""
    try:
        if len(tau_nm) != 2:
            return None
        t1, t2 = float(tau_nm[0]), float(tau_nm[1])
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(t1) and math.isfinite(t2)):
        return None
    return t1, t2
