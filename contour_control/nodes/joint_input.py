"""Checks of incoming joint states and the step tag of torque commands, ROS-free.

A ``sensor_msgs/JointState`` may carry the joints in any order and more joints than ours;
anything that does not give a finite position and velocity for each of our joints is
rejected with a reason and counted, and the caller sends no command for it.

Our controller tags each torque command with the stamp of the state it answers: a second
``layout.dim`` of size 1 labelled ``stamp_ns=<header.stamp in ns>`` (the data stays the two
torques, so ros2_control's forward command controller, which reads only ``data``, takes it
as it is). A lockstep bridge uses the tag to tell the answer to its current state from a
late answer to a state it offered before; an untagged command answers the current state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

STAMP_TAG = "stamp_ns="
"""Label prefix of the command dimension that names the answered state's stamp."""


def stamp_ns(sec: int, nanosec: int) -> int:
    """A builtin_interfaces/Time as integer nanoseconds (exact, no float rounding)."""
    return sec * 1_000_000_000 + nanosec


def stamp_tag(answered_ns: int) -> str:
    """The label of the tag dimension for a command answering the state stamped ``answered_ns``."""
    return f"{STAMP_TAG}{answered_ns}"


def answered_stamp_ns(labels: Sequence[str]) -> int | None:
    """The answered state's stamp [ns] from a command's dim labels; None when untagged or
    the tag is malformed."""
    for label in labels:
        if label.startswith(STAMP_TAG):
            try:
                return int(label[len(STAMP_TAG):])
            except ValueError:
                return None
    return None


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

    The index map is cached per name list, so a stream with a fixed order costs one tuple
    comparison per message.
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = tuple(joint_names)
        self.counters = InputCounters()
        self._names: tuple[str, ...] | None = None
        self._index: tuple[int, ...] | None = None
        self.last_reason = ""

    def _indices(self, names: Sequence[str]) -> tuple[int, ...] | None:
        key = tuple(names)
        if key != self._names:
            self._names = key
            try:
                if len(set(key)) != len(key):
                    raise ValueError
                self._index = tuple(key.index(j) for j in self.joint_names)
            except ValueError:
                self._index = None
        return self._index

    def convert(
        self, names: Sequence[str], position: Sequence[float], velocity: Sequence[float]
    ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """(q [rad], dq [rad/s]) in joint_names order, or None (reason in ``last_reason``)."""
        index = self._indices(names)
        reason = ""
        if index is None:
            reason = "missing or duplicate joint names"
        elif len(position) != len(names) or len(velocity) != len(names):
            reason = "position/velocity length differs from name length"
        if reason:
            return self._reject(reason)
        assert index is not None
        i, j = index
        q = (float(position[i]), float(position[j]))
        dq = (float(velocity[i]), float(velocity[j]))
        if not all(math.isfinite(v) for v in (*q, *dq)):
            return self._reject("non-finite position or velocity")
        self.counters.accepted += 1
        return q, dq

    def _reject(self, reason: str) -> None:
        self.last_reason = reason
        self.counters.reject(reason)
        return None
