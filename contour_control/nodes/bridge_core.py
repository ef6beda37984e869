"""The bridge node's sequencing, ROS-free: lockstep handshake and free-run cycles.

Wraps the bridge helper's :class:`hardware_bridge.bridge.Bridge` (backend + safety layer).

Lockstep (``backend.mode: lockstep``): the state of step k is published, then the plant
waits. The answer for step k is the first command that either carries the tag of step k's
stamp (contour_control.nodes.joint_input: our controller tags every command with the stamp
of the state it answers) or carries no tag: it goes through the safety layer (time base:
the sample time), is applied, and the plant advances one period to step k + 1. A command
tagged with another stamp is a late answer to a state offered before (a resend) and is
counted and dropped. If no command comes within ``resend_s`` (half the timeout, wall time)
the same state is offered again (a lost best-effort sample must not stall the run; the
controller answers a repeated stamp with its previous command, without stepping again, and
that command's tag tells the two answers apart, so resends cannot shift the command
sequence however late the answers come). If none comes within
``safety.command_timeout_s`` the watchdog trips: zero torque, the backend is disabled, and
from then on the plant advances once per period on the wall clock so states keep flowing.

Free run (``free_run``): each tick reads a state and applies the latest accepted command;
the safety layer's time base is the caller's monotonic clock.

In both modes the watchdog starts with the first accepted command: until a controller has
spoken, zero torque is held (a bridge activated before DDS discovery has matched the
controller must not trip). After that, silence longer than the timeout trips it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hardware_bridge.backends.base import JointSample
from hardware_bridge.bridge import Bridge

RESEND_FRACTION = 0.5
"""Resend a lockstep state after this fraction of the command timeout. Correctness does not
depend on it (tagged answers are matched to their step); it only sets how soon a lost
sample is replaced."""


def time_ns(t_s: float) -> int:
    """A sample time [s] as the integer nanoseconds of its published stamp."""
    return round(t_s * 1e9)


@dataclass(slots=True)
class SequencerCounters:
    steps: int = 0
    resends: int = 0
    commands: int = 0
    commands_rejected: int = 0
    stale_commands: int = 0
    """Lockstep: commands tagged with the stamp of an earlier state (dropped)."""
    watchdog_trips: int = 0


class LockstepSequencer:
    """Advance the plant one period per command.

    Parameters
    ----------
    bridge : backend + safety layer (not yet started).
    timeout_s : wall time without a command after which the watchdog trips.
    """

    def __init__(self, bridge: Bridge, timeout_s: float) -> None:
        self.bridge = bridge
        self.timeout_s = timeout_s
        self.resend_s = RESEND_FRACTION * timeout_s
        self.counters = SequencerCounters()
        self.sample: JointSample | None = None
        self._t_offered = 0.0
        self._t_waiting_since = 0.0
        self.commanded = False

    def start(self, now_s: float) -> JointSample:
        """Enable and arm; returns the state at the start (to publish)."""
        self.bridge.backend.enable()
        sample = self.bridge.read()
        self.bridge.safety.arm(sample.t)
        self.sample = sample
        self._t_offered = self._t_waiting_since = now_s
        return sample

    @property
    def tripped(self) -> bool:
        return self.bridge.fault is not None

    def on_command(self, now_s: float, tau: Sequence[float], answers_ns: int | None = None
                   ) -> JointSample | None:
        """A command arrived: apply it and advance; returns the next state to publish.

        ``answers_ns`` is the command's tag (the stamp [ns] of the state it answers) or None
        (untagged: taken as the answer to the current state). A tag of another state drops
        the command (``counters.stale_commands``).
        """
        if self.sample is None or self.tripped:
            return None
        self.counters.commands += 1
        if answers_ns is not None and answers_ns != time_ns(self.sample.t):
            self.counters.stale_commands += 1
            return None
        if not self.bridge.submit(self.sample.t, tau):
            self.counters.commands_rejected += 1
            return None
        self.commanded = True
        return self._advance(now_s)

    def on_tick(self, now_s: float) -> tuple[JointSample | None, bool]:
        """Periodic check: (state to publish or None, whether it is a resend)."""
        if self.sample is None:
            return None, False
        if self.tripped:
            return self._advance(now_s), False
        if self.commanded and now_s - self._t_waiting_since > self.timeout_s:
            self.counters.watchdog_trips += 1
            self.bridge.safety.counters.watchdog_trips += 1
            self.bridge.safety.trip(
                f"watchdog: no command for {now_s - self._t_waiting_since:.3f} s "
                f"(> {self.timeout_s} s) in lockstep")
            return self._advance(now_s), False
        if now_s - self._t_offered > self.resend_s:
            self._t_offered = now_s
            self.counters.resends += 1
            return self.sample, True
        return None, False

    def _advance(self, now_s: float) -> JointSample:
        assert self.sample is not None
        self.bridge.apply(self.sample.t)
        self.sample = self.bridge.read()
        self.counters.steps += 1
        self._t_offered = self._t_waiting_since = now_s
        return self.sample


class FreeRunSequencer:
    """One backend cycle per tick at the configured rate."""

    def __init__(self, bridge: Bridge) -> None:
        self.bridge = bridge
        self.counters = SequencerCounters()
        self.sample: JointSample | None = None
        self.commanded = False

    def start(self, now_s: float) -> JointSample:
        self.bridge.backend.enable()
        self.bridge.safety.arm(now_s)
        self.sample = self.bridge.read()
        return self.sample

    @property
    def tripped(self) -> bool:
        return self.bridge.fault is not None

    def on_command(self, now_s: float, tau: Sequence[float], answers_ns: int | None = None
                   ) -> None:
        """Accept the latest command (``answers_ns`` is not used: every state is new)."""
        self.counters.commands += 1
        if not self.commanded and not self.tripped:
            self.bridge.safety.arm(now_s)
        if not self.bridge.submit(now_s, tau):
            self.counters.commands_rejected += 1
            return
        self.commanded = True

    def on_tick(self, now_s: float) -> JointSample:
        if self.commanded:
            self.sample = self.bridge.cycle(now_s)
        else:
            self.sample = self.bridge.read()
            self.bridge.backend.write_torque((0.0, 0.0))
            self.bridge.last_applied = (0.0, 0.0)
        self.counters.steps += 1
        return self.sample
