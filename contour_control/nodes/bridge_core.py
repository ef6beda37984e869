"""The bridge node's sequencing, ROS-free: runs, lockstep handshake and free-run cycles.

Wraps :class:`hardware_bridge.bridge.Bridge` (backend + safety layer).

**Runs.** The bridge follows the planner's reference table itself (defence in depth: it does
not trust the controller to). A run (:class:`Runs`) starts at activation and whenever a new
table arrives; it has a number, ``t0`` (the stamp of its first state, where the reference's
time is 0) and the table's plan id, and every published state names it in
``header.frame_id`` (:class:`~contour_control.nodes.joint_input.RunTag`). The controller
follows the same run, so both evaluate the same reference at the same time; the safety
layer checks every state against it (joint following error, contour error) and trips on the
first state beyond a bound: the torque applied after that state is zero. Without a table
only the watchdog and the position limits apply, and the run's plan says what our controller
does: ``none`` in lockstep (the plant waits for a command: the controller sends nothing, and
the scenario starts from its initial state when the table comes), ``hold`` in free run (the
plant runs on: the controller holds the arm where the run started, as a ros2_control
controller holds its position on activation, until the table starts a new run).

**Lockstep** (``backend.mode: lockstep``): the state of step k is published, then the plant
waits. The answer for step k is the first command that either carries the tag of step k's
stamp (contour_control.nodes.joint_input: our controller tags every command with the stamp
of the state it answers) or carries no tag: it goes through the safety layer (time base:
the sample time), is applied, and the plant advances one period to step k + 1. State k
itself is checked against the safety bounds and the run's reference once, just after it is
published (:meth:`LockstepSequencer.check_offered`, while the controller computes its
answer), or at the latest before its answer is applied. A command
tagged with another stamp is a late answer to a state offered before (a resend) and is
counted and dropped. If no command comes within ``resend_s`` (half the timeout, wall time)
the same state is offered again. If none comes within the lockstep timeout the watchdog
trips: zero torque, the backend is disabled, and from then on the plant advances once per
period on the wall clock so states keep flowing. The silence is watched by a timer ticking
every 1/20 of the timeout (:meth:`LockstepSequencer.tick_period_s`), at the loop rate only
while states are paced or after a trip. ``real_time_factor`` > 0 publishes state
k + 1 no earlier than its simulated time allows (sim time at most that many times wall
time); ``at_end`` says what happens ``hold_s`` after the reference is over: run on, pause
(nothing more is published: no CPU), or repeat (the arm back to its initial state, a new
run from t = 0).

**Free run** (``free_run``): each tick reads a state, stamps it with the node's clock,
checks it against the run's reference and applies the latest accepted command.

In both modes the watchdog starts with the first accepted command: until a controller has
spoken, zero torque is applied (a bridge activated before DDS discovery has matched the
controller must not trip), and in free run each state is still checked against the
position limits (:meth:`hardware_bridge.bridge.Bridge.idle`). After that, silence longer
than the timeout trips it: the controller's silence, not the bridge's own. A tick that
comes after the bridge itself did not run for longer than the timeout (its process stalled:
a large message to decode, the machine's load) does not trip on that tick, since the
commands that came meanwhile wait to be read; the next tick does if none came (counted as
``own_stalls``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from contour_control.nodes.joint_input import HOLD_PLAN, NO_PLAN, RunTag
from contour_control.nodes.reference_table import ReferenceTable
from hardware_bridge.backends.base import JointSample
from hardware_bridge.bridge import Bridge
from hardware_bridge.config import PAUSE, RUN_ON
from hardware_bridge.safety import Silence, judge_silence

RESEND_FRACTION = 0.5
"""Resend a lockstep state after this fraction of the command timeout. Correctness does not
depend on it (tagged answers are matched to their step); it only sets how soon a lost
sample is replaced."""

WATCH_FRACTION = 0.05
"""Unpaced and untripped, a lockstep bridge's cycle timer only watches for silence (resend
after half the timeout, trip after it): it ticks every this fraction of the timeout, not
every period. A tick costs the bridge's process the executor's overhead (about 120 us of CPU
with the EventsExecutor, 340 us with the SingleThreadedExecutor on the 2-vCPU VM of
docs/performance.md): at the loop rate that was 12-34 % of a vCPU taken from the loop."""


def time_ns(t_s: float) -> int:
    """A sample time [s] as the integer nanoseconds of its published stamp."""
    return round(t_s * 1e9)


class Runs:
    """The bridge's runs: number, ``t0`` and the table each one follows."""

    def __init__(self) -> None:
        self.number = 0
        self.tag: RunTag | None = None
        self.table: ReferenceTable | None = None
        self.latest: ReferenceTable | None = None
        """The newest table received (the next run follows it)."""

    def start(self, t0_ns: int, without_table: str = NO_PLAN) -> RunTag:
        """A new run from stamp ``t0_ns`` on the newest table, or, before the first table,
        with plan ``without_table`` (``none`` in lockstep, ``hold`` in free run)."""
        self.number += 1
        self.table = self.latest
        plan = self.table.plan_id if self.table is not None else without_table
        self.tag = RunTag(self.number, t0_ns, plan)
        return self.tag

    def receive(self, table: ReferenceTable) -> bool:
        """Keep a table from the planner; True if it differs from the current run's (a new
        run should start)."""
        self.latest = table
        return self.table is None or table.plan_id != self.table.plan_id

    def reference(self, stamp_ns: int) -> np.ndarray | None:
        """The run's reference row at a state's stamp (the table's lookup buffer), or None
        without a table."""
        if self.table is None or self.tag is None:
            return None
        return self.table.row((stamp_ns - self.tag.t0_ns) * 1e-9)

    def end_ns(self, hold_s: float) -> int | None:
        """The stamp at which the run's reference is over and ``hold_s`` has passed."""
        if self.table is None or self.tag is None:
            return None
        return self.tag.t0_ns + time_ns(self.table.duration_s + hold_s)


@dataclass(slots=True)
class SequencerCounters:
    steps: int = 0
    resends: int = 0
    commands: int = 0
    commands_rejected: int = 0
    stale_commands: int = 0
    """Lockstep: commands tagged with the stamp of an earlier state (dropped)."""
    watchdog_trips: int = 0
    own_stalls: int = 0
    """Lockstep ticks after the bridge itself was silent longer than the timeout: the
    watchdog waited one more tick for a command that may have waited to be read."""
    runs: int = 0


class LockstepSequencer:
    """Advance the plant one period per command.

    Parameters
    ----------
    bridge : backend + safety layer (opened).
    timeout_s : wall time without a command after which the watchdog trips.
    runs : the runs (the reference each state is checked against).
    real_time_factor : sim seconds per wall second at most (0: unpaced).
    at_end, hold_s : what to do ``hold_s`` after the run's reference is over.
    """

    def __init__(self, bridge: Bridge, timeout_s: float, runs: Runs,
                 real_time_factor: float = 0.0, at_end: str = RUN_ON,
                 hold_s: float = 0.0) -> None:
        self.bridge = bridge
        self.timeout_s = timeout_s
        self.resend_s = RESEND_FRACTION * timeout_s
        self.runs = runs
        self.real_time_factor = real_time_factor
        self.at_end = at_end
        self.hold_s = hold_s
        self.counters = SequencerCounters()
        self.sample: JointSample | None = None
        self.stamp_ns = 0
        """The stamp of :attr:`sample` [ns]: its simulated time."""
        self.paused = False
        self.commanded = False
        self._end_ns: int | None = None
        self._t_offered = 0.0
        self._t_waiting_since = 0.0
        self._pace_origin: tuple[float, float] = (0.0, 0.0)
        self._held: JointSample | None = None
        self._t_tick = -float("inf")

    @property
    def tripped(self) -> bool:
        return self.bridge.fault is not None

    def start(self, now_s: float) -> JointSample:
        """The simulated arm back at its initial state and time 0 (every activation is the
        configured scenario, reproducible), enable, arm and start a run; returns the state
        at the start (to publish)."""
        self.bridge.backend.restart()
        self.bridge.backend.enable()
        sample = self._read()
        self.bridge.safety.arm(sample.t)
        self._begin_run(now_s)
        return sample

    def _begin_run(self, now_s: float) -> None:
        self.runs.start(self.stamp_ns)
        self._end_ns = self.runs.end_ns(self.hold_s)
        self.counters.runs += 1
        self.paused = False
        self._held = None
        self._pace_origin = (now_s, self.sample.t if self.sample is not None else 0.0)
        self._t_offered = self._t_waiting_since = self._t_tick = now_s

    def new_reference(self, now_s: float) -> JointSample | None:
        """The planner sent a table the run does not follow: a new run from the current
        state, which is offered again with the new run's tag."""
        if self.sample is None or self.tripped:
            return None
        self._begin_run(now_s)
        return self.sample

    def on_command(self, now_s: float, tau: Sequence[float], answers_ns: int | None = None
                   ) -> JointSample | None:
        """A command arrived: apply it and advance; returns the next state to publish now
        (None: not yet, by the pace, or the command is not an answer).

        ``answers_ns`` is the command's tag (the stamp [ns] of the state it answers) or None
        (untagged: taken as the answer to the current state). A tag of another state drops
        the command (``counters.stale_commands``).
        """
        if self.sample is None or self.tripped or self.paused or self._held is not None:
            return None
        self.counters.commands += 1
        if answers_ns is not None and answers_ns != self.stamp_ns:
            self.counters.stale_commands += 1
            return None
        if not self.bridge.submit(self.sample.t, tau):
            self.counters.commands_rejected += 1
            return None
        self.commanded = True
        sample = self._advance(now_s)
        return self._offer(now_s, sample)

    def on_tick(self, now_s: float) -> tuple[JointSample | None, bool]:
        """Periodic check: (state to publish or None, whether it is a resend)."""
        if self.sample is None or self.paused:
            return None, False
        verdict = (judge_silence(now_s, self._t_tick, self._t_waiting_since, self.timeout_s)
                   if self.commanded else Silence.HEARD)
        self._t_tick = now_s
        if self._held is not None:
            return self._offer(now_s, self._held), False
        if self.tripped:
            return self._advance(now_s), False
        if verdict is Silence.OWN_STALL:  # the bridge's own silence: read what waited first
            self.counters.own_stalls += 1
            self.bridge.safety.counters.own_stalls += 1
        elif verdict is Silence.SILENT:
            self.counters.watchdog_trips += 1
            self.bridge.safety.counters.watchdog_trips += 1
            self.bridge.trip(
                f"watchdog: no command for {now_s - self._t_waiting_since:.4f} s "
                f"(> {self.timeout_s} s) in lockstep")
            return self._advance(now_s), False
        if now_s - self._t_offered > self.resend_s:
            self._t_offered = now_s
            self.counters.resends += 1
            return self.sample, True
        return None, False

    def tick_period_s(self, period_s: float) -> float:
        """The period [s] the cycle timer needs now, for a loop of period ``period_s``: the
        loop period while states are paced (``real_time_factor`` > 0: a held state is
        released by a tick) or, tripped, the plant advances on the wall clock; otherwise
        :data:`WATCH_FRACTION` of the timeout (at least ``period_s``), so the watchdog trips
        within 1.05 timeouts of silence."""
        if self.real_time_factor > 0.0 or self.tripped:
            return period_s
        return max(period_s, WATCH_FRACTION * self.timeout_s)

    def _due_s(self, sample: JointSample) -> float:
        wall0, sim0 = self._pace_origin
        return wall0 + (sample.t - sim0) / self.real_time_factor

    def _offer(self, now_s: float, sample: JointSample) -> JointSample | None:
        """Publish ``sample`` now, or hold it until the pace allows."""
        if self.real_time_factor > 0.0 and now_s < self._due_s(sample):
            self._held = sample
            return None
        self._held = None
        self._t_offered = self._t_waiting_since = now_s
        end = self._end_ns
        if self.at_end != RUN_ON and end is not None and self.stamp_ns >= end:
            return self._end_run(now_s)
        return sample

    def _end_run(self, now_s: float) -> JointSample | None:
        if self.at_end == PAUSE:
            self.paused = True
            return None
        self.bridge.backend.restart()
        self.bridge.safety.arm(self._read().t)
        self.commanded = False
        self._begin_run(now_s)
        return self.sample

    def check_offered(self) -> None:
        """Check the current state against the safety bounds and the run's reference now,
        not when its answer comes (:meth:`hardware_bridge.bridge.Bridge.check`): the node
        calls it just after publishing the state, so the check runs while the controller
        computes its answer instead of delaying the next state. A state beyond a bound trips
        at once; its answer then finds the bridge tripped, and the plant advances on the
        wall clock with zero torque."""
        if self.bridge.unchecked and self.sample is not None:
            self.bridge.check(self.runs.reference(self.stamp_ns))

    def _advance(self, now_s: float) -> JointSample:
        assert self.sample is not None
        self.check_offered()  # if the node has not
        self.bridge.apply(self.sample.t)
        self.counters.steps += 1
        return self._read()

    def _read(self) -> JointSample:
        """The next state from the backend, kept with its stamp."""
        self.sample = sample = self.bridge.read()
        self.stamp_ns = time_ns(sample.t)
        return sample


class FreeRunSequencer:
    """One backend cycle per tick at the loop rate, stamped by the caller's clock."""

    def __init__(self, bridge: Bridge, runs: Runs,
                 clock_ns: Callable[[], int]) -> None:
        self.bridge = bridge
        self.runs = runs
        self.clock_ns = clock_ns
        self.counters = SequencerCounters()
        self.sample: JointSample | None = None
        self.stamp_ns = 0
        self.commanded = False
        self.paused = False

    @property
    def tripped(self) -> bool:
        return self.bridge.fault is not None

    def tick_period_s(self, period_s: float) -> float:
        """The cycle timer's period [s]: every tick is a backend cycle."""
        return period_s

    def start(self, now_s: float) -> JointSample:
        self.bridge.backend.enable()
        self.bridge.safety.arm(now_s)
        self.sample = self.bridge.read()
        self.stamp_ns = self.clock_ns()
        self.runs.start(self.stamp_ns, HOLD_PLAN)
        self.counters.runs += 1
        return self.sample

    def new_reference(self, now_s: float) -> None:
        """The planner sent a table the run does not follow: a new run from the next state."""
        self.runs.start(self.clock_ns(), HOLD_PLAN)
        self.counters.runs += 1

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
        """Read, stamp, check against the run's reference, apply; the state to publish
        (stamped :attr:`stamp_ns`)."""
        self.sample = self.bridge.read()
        self.stamp_ns = self.clock_ns()
        if self.commanded:
            self.bridge.apply(now_s, self.runs.reference(self.stamp_ns))
        else:
            self.bridge.idle()
        self.counters.steps += 1
        return self.sample
