"""The simulated-plant backend (``backend.type: sim``, the default)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from hardware_bridge.backends.base import Backend, JointSample, check_torque
from hardware_bridge.config import BridgeConfig
from hardware_bridge.rig import SimulatedRig


class SimBackend(Backend):
    """Wraps :class:`SimulatedRig` (the lead's Plant plus optional drive realism).

    Modes (``backend.mode``):

    - ``lockstep``: every :meth:`read_state` after the first advances exactly one period
      (the ROS lockstep /clock mode: one command, one step, one state).
    - ``free_run``: :meth:`read_state` advances to the time given by ``clock`` (default
      ``time.monotonic``, injected, never read elsewhere) in whole periods, at most
      ``max_catch_up`` of them per call; periods beyond that are skipped and counted in
      ``counters.missed_feedback``.

    :meth:`advance` steps explicitly in either mode.
    """

    def __init__(
        self,
        config: BridgeConfig,
        clock: Callable[[], float] = time.monotonic,
        max_catch_up: int = 100,
    ) -> None:
        super().__init__()
        self.config = config
        self.rig = SimulatedRig(config.build_plant(), config.sim, config.drive, config.period_s)
        self._clock = clock
        self._lockstep = config.mode == "lockstep"
        self._max_catch_up = max_catch_up
        self._primed = False
        self._t0 = 0.0
        self._skipped = 0
        self._open = False

    def open(self) -> None:
        self._open = True
        self._t0 = self._clock()

    def enable(self) -> None:
        self.rig.set_enabled(True)
        self._enabled = True
        self.counters.frames_sent += 1

    def advance(self, dt_s: float | None = None) -> None:
        """Advance ``dt_s`` (a whole number of periods; default one period)."""
        n = 1 if dt_s is None else round(dt_s / self.config.period_s)
        if dt_s is not None and abs(n * self.config.period_s - dt_s) > 1e-9 * max(dt_s, 1e-9):
            raise ValueError(f"dt_s={dt_s} is not a whole number of periods "
                             f"({self.config.period_s} s)")
        for _ in range(n):
            self.rig.step()

    def restart(self) -> None:
        """The rig back at its initial state and time 0; the next read is its first sample."""
        self.rig.reset()
        self.rig.set_enabled(self._enabled)
        self._primed = False
        self._skipped = 0
        self._t0 = self._clock()

    def read_state(self) -> JointSample:
        if self._lockstep:
            if self._primed:
                self.rig.step()
            self._primed = True
        else:
            target = int((self._clock() - self._t0) / self.config.period_s) - self._skipped
            behind = target - self.rig.cycle
            if behind > self._max_catch_up:
                self._skipped += behind - self._max_catch_up
                self.counters.missed_feedback += behind - self._max_catch_up
                behind = self._max_catch_up
            for _ in range(behind):
                self.rig.step()
        pos, vel = self.rig.measure()
        self.counters.frames_received += 1
        return JointSample(self.rig.t + self._skipped * self.config.period_s,
                           pos, vel, self.rig.applied_nm, self.fault is None)

    def write_torque(self, tau_nm: Sequence[float]) -> None:
        tau = check_torque(tau_nm)
        if tau is None:
            self.counters.frames_dropped += 1
            tau = (0.0, 0.0)
        if self.fault is not None or not self._enabled:
            tau = (0.0, 0.0)
        self.rig.set_torque(*tau)
        self.counters.frames_sent += 1

    def disable(self) -> None:
        self.rig.set_enabled(False)
        self._enabled = False

    def close(self) -> None:
        self._open = False
