"""One sample of the planned reference: task space, joint space, and the contour geometry.

A trajectory is any object with a ``duration_s`` attribute and a ``sample(t)`` method that
returns a :class:`ReferenceSample`; past its end it holds the final point at rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

LINE = 0
"""Contour geometry kind: the reference moves along a straight line (eq 40)."""
ARC = 1
"""Contour geometry kind: the reference moves along a circular arc."""


@dataclass(slots=True)
class ReferenceSample:
    """The reference at time ``t``.

    Task space: position (x, y) [m], velocity (dx, dy) [m/s], acceleration (ddx, ddy) [m/s^2].
    Joint space: q_d (q1, q2) [rad], its first and second derivatives.
    Contour geometry (for the contour error, eq 40):
      * ``kind == LINE``: (cx, cy) = (-sin theta, cos theta), the cross-coupling operators of
        the line the reference is on, theta its direction against the x axis;
      * ``kind == ARC``: (centre_x, centre_y) [m], ``radius`` [m] and ``turn`` (+1 counter-
        clockwise, -1 clockwise); (cx, cy) still hold the left normal of the direction of travel.
    """

    t: float
    x: float
    y: float
    dx: float
    dy: float
    ddx: float
    ddy: float
    q1: float
    q2: float
    dq1: float
    dq2: float
    ddq1: float
    ddq2: float
    kind: int = LINE
    cx: float = 0.0
    cy: float = 1.0
    centre_x: float = 0.0
    centre_y: float = 0.0
    radius: float = 0.0
    turn: int = 1


class Trajectory(Protocol):
    """What the controllers and the simulation need from a planned reference."""

    duration_s: float

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time t [s]."""
        ...
