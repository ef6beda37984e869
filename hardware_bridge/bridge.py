"""A backend behind the safety layer: what the bridge node (and the tests) drive."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hardware_bridge.backends.base import Backend, JointSample, shutdown
from hardware_bridge.safety import ZERO, SafetyLayer


class Bridge:
    """One control cycle is ``read() -> (controller) -> submit() -> apply()``, or
    :meth:`cycle` (read, then apply the latest accepted command) when commands arrive
    asynchronously, as in the ROS node.

    Every state read is checked once against the safety layer's state bounds
    (:meth:`~hardware_bridge.safety.SafetyLayer.check_state`) before a torque is applied
    after it: by :meth:`apply`, or earlier by :meth:`check` (a lockstep bridge checks a
    state just after publishing it, while the controller computes its answer).

    Safe-state rule: if the backend or the safety layer has latched a fault, zero torque is
    written and the backend is disabled; :meth:`rearm` is the only way back.
    """

    def __init__(self, backend: Backend, safety: SafetyLayer) -> None:
        self.backend = backend
        self.safety = safety
        self.last_sample: JointSample | None = None
        self.last_applied: tuple[float, float] = ZERO
        self.unchecked = False
        """The last state read has not been checked yet (:meth:`check`)."""

    def start(self, t_s: float) -> None:
        """Open and enable the backend, arm the safety layer at ``t_s``."""
        self.backend.open()
        self.backend.enable()
        self.safety.arm(t_s)

    def read(self) -> JointSample:
        self.last_sample = self.backend.read_state()
        self.unchecked = True
        return self.last_sample

    def submit(self, t_s: float, tau_nm: Sequence[float]) -> bool:
        """Offer a command from the controller (validated, clamped, counted)."""
        return self.safety.command(t_s, tau_nm)

    def check(self, ref: np.ndarray | None = None) -> bool:
        """Check the last state read, once, against the safety layer's state bounds (with
        the reference row ``ref`` at its time, if given); a state beyond them latches the
        fault and goes to the safe state now. Returns whether no fault is latched."""
        if self.unchecked and self.fault is None:
            self.unchecked = False
            if not self.safety.check_state(self.last_sample, ref):
                self._safe_state()
        return self.fault is None

    def apply(self, t_s: float, ref: np.ndarray | None = None) -> tuple[float, float]:
        """Write the safe torque for time ``t_s``: the watchdog judged, the last state
        checked (against the reference row ``ref``, if given) unless :meth:`check` did;
        returns what was written."""
        tau = self.safety.output(t_s)
        self.check(ref)
        if self.backend.fault is not None or self.safety.fault is not None:
            self._safe_state()
        else:
            self.backend.write_torque(tau)
            self.last_applied = tau
        return self.last_applied

    def idle(self) -> None:
        """Write zero torque while no controller has spoken yet (the watchdog has not
        started); the last state is still checked against the position limits, and a state
        outside them latches the fault and disables the backend."""
        self.unchecked = False
        if self.fault is not None or not self.safety.check_position(self.last_sample):
            self._safe_state()
        else:
            self.backend.write_torque(ZERO)
            self.last_applied = ZERO

    def trip(self, reason: str) -> None:
        """Latch ``reason`` (a fault found outside the cycle: a second command source, the
        lockstep watchdog) and go to the safe state now, not at the next cycle."""
        self.safety.trip(reason)
        self._safe_state()

    def _safe_state(self) -> None:
        if self.backend.enabled:
            self.backend.write_torque(ZERO)
            self.backend.disable()
        self.last_applied = ZERO

    def cycle(self, t_s: float | None = None, ref: np.ndarray | None = None) -> JointSample:
        """Read a state, then apply the latest command (at ``t_s``, default the sample time)."""
        sample = self.read()
        self.apply(sample.t if t_s is None else t_s, ref)
        return sample

    @property
    def fault(self) -> str | None:
        """The latched fault, backend first, or None."""
        return self.backend.fault or self.safety.fault

    def rearm(self, t_s: float) -> None:
        """Clear both latches and enable again (zero torque until the next command)."""
        self.backend.clear_fault()
        self.backend.enable()
        self.safety.arm(t_s)

    def stop(self) -> None:
        """Zero torque, disable, close."""
        shutdown(self.backend)

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
