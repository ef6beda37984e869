"""Checks of incoming joint states, the bridge's run tag, and the step tag of commands,
ROS-free.

A ``sensor_msgs/JointState`` may carry the joints in any order and more joints than ours;
anything that does not give a finite, plausible position and velocity for each of our joints
and a well-formed stamp is rejected with a reason and counted, and the caller sends no command
for it.

Our bridge names the run each state belongs to in ``header.frame_id`` (:class:`RunTag`,
``run=<n> t0=<stamp ns> plan=<id>``): a run starts when the bridge is activated or takes a
new reference; ``t0`` is the stamp at which the reference's time is 0 for both the bridge's
safety checks and the controller, and ``plan`` identifies the reference table
(:attr:`~contour_control.nodes.reference_table.ReferenceTable.plan_id`, ``none`` before the
bridge has one). A controller restarts on a new run, and only on one: a state stamped
earlier than the last one of its run is stale and dropped, never a reason to re-anchor.

Our controller tags each torque command with the stamp of the state it answers: a second
``layout.dim`` of size 1 labelled ``stamp_ns=<header.stamp in ns>`` (the data stays the two
torques, so ros2_control's forward command controller, which reads only ``data``, takes it
as it is). A lockstep bridge uses the tag to tell the answer to its current state from a
late answer to a state it offered before; an untagged command answers the current state.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

STAMP_TAG = "stamp_ns="
"""Label prefix of the command dimension that names the answered state's stamp."""


MAX_POSITION_RAD = 1e3
"""Largest |joint angle| a state may report [rad]; beyond it the sample is garbage."""
MAX_SPEED_RAD_S = 1e4
"""Largest |joint speed| a state may report [rad/s]."""
NO_PLAN = "none"
"""``plan`` of a lockstep run tag while the bridge has no reference: the plant waits for a
command, so our controller sends none and the scenario starts when the reference comes."""
HOLD_PLAN = "hold"
"""``plan`` of a free-run tag while the bridge has no reference: the plant runs on its own
time, so our controller holds the arm at the position of the run's first state."""
MALFORMED = "malformed message"
"""The reason a sample that does not parse as its type is refused
(:class:`~contour_control.nodes.wire.WireError`)."""
_RUN_TAG = re.compile(r"run=(\d{1,18}) t0=(\d{1,19}) plan=([0-9a-f]{12}|none|hold)")


def stamp_ns(sec: int, nanosec: int) -> int:
    """A builtin_interfaces/Time as integer nanoseconds (exact, no float rounding)."""
    return sec * 1_000_000_000 + nanosec


def valid_stamp(sec: int, nanosec: int) -> bool:
    """A stamp with a non-negative second and 0 <= nanosec < 1e9 (rclpy builds only such;
    a message from elsewhere may carry anything)."""
    return sec >= 0 and 0 <= nanosec < 1_000_000_000


@dataclass(frozen=True, slots=True)
class RunTag:
    """The bridge's run of a state: number, the stamp [ns] of reference time 0, the plan."""

    run: int
    t0_ns: int
    plan: str

    def label(self) -> str:
        """The ``header.frame_id`` of the run's states."""
        return f"run={self.run} t0={self.t0_ns} plan={self.plan}"

    @classmethod
    def parse(cls, label: str) -> RunTag | None:
        """The tag of a ``header.frame_id``, or None if it is not one (another bridge)."""
        m = _RUN_TAG.fullmatch(label)
        if m is None:
            return None
        return cls(int(m.group(1)), int(m.group(2)), m.group(3))


def stamp_tag(answered_ns: int) -> str:
    """The label of the tag dimension for a command answering the state stamped ``answered_ns``."""
    return f"{STAMP_TAG}{answered_ns}"


def answered_stamp_ns(labels: Sequence[str]) -> int | None:
    """The answered state's stamp [ns] from the labels of a command's ``layout.dim``; None
    when untagged or the tag is malformed."""
    for label in labels:
        if label.startswith(STAMP_TAG):
            try:
                return int(label[len(STAMP_TAG):])
            except ValueError:
                return None
    return None


class AnswerTags:
    """The answered stamp of commands (:func:`answered_stamp_ns`), with the tag of an answer
    to the state offered last formatted ahead (:meth:`expect`, after that state is
    published): our controller's answer is then matched by one string comparison, any
    other command is parsed."""

    def __init__(self) -> None:
        self._ns: int | None = None
        self._label: str | None = None

    def expect(self, stamp_ns: int) -> None:
        """The state stamped ``stamp_ns`` [ns] was offered: its answer comes next."""
        self._ns, self._label = stamp_ns, stamp_tag(stamp_ns)

    def answered_ns(self, labels: Sequence[str]) -> int | None:
        """What :func:`answered_stamp_ns` gives for ``labels``."""
        if labels and labels[-1] == self._label:
            return self._ns
        return answered_stamp_ns(labels)


@dataclass(slots=True)
class InputCounters:
    """How many messages were accepted and why the others were rejected."""

    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


class JointStateMapper:
    """Map JointState arrays onto our ``joint_names`` order, validating them.

    The index map is cached per name tuple (what
    :class:`~contour_control.nodes.wire.JointStateFields` holds), so a stream with a fixed
    order costs one comparison per message; a state that passes every check costs one
    chained comparison (:meth:`convert`), and the reason is worked out only for one that
    does not.
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = tuple(joint_names)
        self.counters = InputCounters()
        self._names: tuple[str, ...] | None = None
        self._index: tuple[int, ...] | None = None
        self.last_reason = ""

    def _indices(self, names: Sequence[str]) -> tuple[int, ...] | None:
        if names != self._names:
            key = tuple(names)
            self._names = key
            try:
                if len(set(key)) != len(key):
                    raise ValueError
                self._index = tuple(key.index(j) for j in self.joint_names)
            except ValueError:
                self._index = None
        return self._index

    def convert(
        self, names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
        sec: int = 0, nanosec: int = 0,
    ) -> tuple[int, tuple[float, float], tuple[float, float]] | None:
        """(stamp [ns], q [rad], dq [rad/s]) in joint_names order, or None (reason in
        ``last_reason``)."""
        index = self._index if names == self._names else self._indices(names)
        n = len(names)
        if index is not None and len(position) == n and len(velocity) == n:
            i, j = index
            q1, q2 = float(position[i]), float(position[j])
            w1, w2 = float(velocity[i]), float(velocity[j])
            # each bound test is False for NaN and +-inf too: one test on the fast path
            if (abs(q1) <= MAX_POSITION_RAD and abs(q2) <= MAX_POSITION_RAD
                    and abs(w1) <= MAX_SPEED_RAD_S and abs(w2) <= MAX_SPEED_RAD_S
                    and valid_stamp(sec, nanosec)):
                self.counters.accepted += 1
                return stamp_ns(sec, nanosec), (q1, q2), (w1, w2)
        return self._reject(_refusal(index, n, position, velocity, sec, nanosec))

    def reject(self, reason: str) -> None:
        """Count a state refused for ``reason`` after conversion (stale, out of order)."""
        self._reject(reason)

    def _reject(self, reason: str) -> None:
        self.last_reason = reason
        self.counters.reject(reason)
        return None


def _refusal(index: tuple[int, ...] | None, n: int, position: Sequence[float],
             velocity: Sequence[float], sec: int, nanosec: int) -> str:
    """Why :meth:`JointStateMapper.convert` refused a state: the first check it fails."""
    if not valid_stamp(sec, nanosec):
        return "malformed stamp"
    if index is None:
        return "missing or duplicate joint names"
    if len(position) != n or len(velocity) != n:
        return "position/velocity length differs from name length"
    if not all(math.isfinite(float(a[k])) for a in (position, velocity) for k in index):
        return "non-finite position or velocity"
    return "implausible position or velocity"
