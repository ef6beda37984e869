"""The planned reference as a table: the planner -> controller message, ROS-free.

The planner samples its trajectory every ``period_s`` and sends the rows as one
``std_msgs/Float64MultiArray``: ``layout.dim[0]`` is ``samples`` (size n, stride n * m),
``layout.dim[1]`` is the comma-separated field names (size m, stride m), data row-major.
The fields are those of :class:`~contour_control.reference.ReferenceSample` in
:data:`FIELDS` order (units there): a row of the table is a reference row of the kernels. The
controller looks rows up by time (the kernel ``reference.lookup``): a time on the grid
returns that row exactly (so a ROS run on the grid reproduces the ROS-free sampled
simulation bit for bit); between rows the continuous fields are interpolated linearly and
the segment fields (kind, centre, radius, turn, cx, cy) come from the earlier row; past the
last row the last row's point holds at rest (velocities and accelerations zero), as the
``reference.Trajectory`` protocol holds the final point after the end: a path that ends
abruptly has a moving last row (its end speed), and holding that would make the controller
chase a motion that is over.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from contour_control.model.two_link import TwoLinkParams, forward_kinematics
from contour_control.planning import PlannerSection, PlanningError
from contour_control.reference import (
    ARC,
    FIELDS,
    GRID_TOL,
    KIND,
    LINE,
    RADIUS,
    TURN,
    WIDTH,
    ReferenceSample,
    Trajectory,
    as_row,
    lookup,
    sample_of,
)
from contour_control.schema import ConfigError

SAMPLES_LABEL = "samples"
FIELDS_LABEL = ",".join(FIELDS)
MAX_ROWS = 100_000
"""Most rows of one reference table (20 doubles each: 16 MB in one message)."""
MIN_PERIOD_S, MAX_PERIOD_S = 1e-6, 10.0
"""Sample period a table may have [s] (the planner's planner.table_period_s is within)."""
MAX_VALUE = 1e6
"""Largest |value| of any field (times in s, positions in m and rad)."""


class ReferenceTableError(ValueError):
    """A reference table message is malformed; the message says what is wrong."""


@dataclass(frozen=True, slots=True)
class EncodedTable:
    """The parts of a Float64MultiArray: dim labels, sizes, strides and the flat data."""

    labels: tuple[str, str]
    sizes: tuple[int, int]
    strides: tuple[int, int]
    data: list[float]


def sample_trajectory(trajectory: Trajectory, period_s: float) -> list[ReferenceSample]:
    """Rows at t = k * period_s for k = 0 .. ceil(duration / period) (the last at or past
    the end, at rest)."""
    if not (period_s > 0.0 and math.isfinite(period_s)):
        raise ValueError(f"period_s must be a positive number, got {period_s!r}")
    n = math.ceil(trajectory.duration_s / period_s - GRID_TOL) + 1
    return [trajectory.sample(k * period_s) for k in range(n)]


def plan_samples(section: PlannerSection, arm: TwoLinkParams, source: str
                 ) -> list[ReferenceSample]:
    """The table rows of a validated planner section: planned and sampled every
    ``planner.table_period_s``.

    Raises
    ------
    ConfigError
        A path or timing the planner cannot realise (key ``planner``), or a table longer
        than :data:`MAX_ROWS` (key ``planner.table_period_s``).
    """
    try:
        trajectory = section.trajectory(arm)
    except (PlanningError, ValueError) as exc:
        raise ConfigError(source, "planner", str(exc)) from exc
    period = section.planner.table_period_s
    rows = trajectory.duration_s / period + 1
    if rows > MAX_ROWS:
        raise ConfigError(source, "planner.table_period_s", f"a {trajectory.duration_s:g} s "
                          f"path every {period:g} s is {rows:.3g} rows, more than {MAX_ROWS} "
                          "(one message): raise the period or shorten the path")
    return sample_trajectory(trajectory, period)


def encode(samples: Sequence[ReferenceSample]) -> EncodedTable:
    """The table message parts for ``samples`` (uniformly spaced in time)."""
    if not samples:
        raise ReferenceTableError("a reference table needs at least one sample")
    m = len(FIELDS)
    data = [float(getattr(s, name)) for s in samples for name in FIELDS]
    return EncodedTable((SAMPLES_LABEL, FIELDS_LABEL), (len(samples), m), (len(samples) * m, m),
                        data)  # fmt: skip


class ReferenceTable:
    """Decoded table with time lookup (:meth:`row`, :meth:`sample`).

    ``table`` is the (n, WIDTH) array of rows. ``plan_id`` identifies the table by its
    content (the first 12 hex digits of the SHA-1 of its data): the bridge names it in its
    run tag and the controller follows that table.
    """

    def __init__(self, table: np.ndarray) -> None:
        self.table = np.ascontiguousarray(table, dtype=float).reshape(-1, WIDTH)
        self.plan_id = plan_id(self.table)
        self.t0 = float(self.table[0, 0])
        n = len(self.table)
        self.period_s = float(self.table[1, 0] - self.t0) if n > 1 else math.inf
        self.duration_s = float(self.table[-1, 0] - self.t0)
        self.buffer = np.empty(WIDTH)
        """The one row every lookup writes into (:meth:`row`, ``factory.table_step``)."""

    def __len__(self) -> int:
        return len(self.table)

    def row(self, t: float) -> np.ndarray:
        """The reference row at time ``t`` [s] on the table's time base (see the module
        docstring): one buffer per table, overwritten by the next lookup (read it, or copy
        it, before then; treat it as read-only). Allocates nothing: the control step's
        lookup."""
        lookup(self.table, t, self.buffer)
        return self.buffer

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` [s] as a new :class:`ReferenceSample` (for use
        outside the control step)."""
        return sample_of(self.row(t))


def hold_table(arm: TwoLinkParams, q: tuple[float, float]) -> ReferenceTable:
    """The arm held at rest at joint position ``q`` [rad]: one row, (x, y) its forward
    kinematics, no contour to follow (c_x = c_y = 0: the contour error is zero and the
    contour compensation idle)."""
    x, y = forward_kinematics(arm, q[0], q[1])
    row = ReferenceSample(0.0, x, y, 0.0, 0.0, 0.0, 0.0, q[0], q[1], 0.0, 0.0, 0.0, 0.0,
                          kind=LINE, cx=0.0, cy=0.0)
    return ReferenceTable(as_row(row))


def plan_id(table: np.ndarray) -> str:
    """The content identity of a table: 12 hex digits of the SHA-1 of its float64 data
    (little-endian, row-major)."""
    data = np.ascontiguousarray(table, dtype="<f8")
    return hashlib.sha1(data.tobytes()).hexdigest()[:12]


def decode(
    labels: Sequence[str], sizes: Sequence[int], data: Sequence[float]
) -> ReferenceTable:
    """Check and decode a table message (the parts of a Float64MultiArray).

    Raises
    ------
    ReferenceTableError
        If the layout is not ``samples x FIELDS``, the data length, a value or the time grid
        is wrong.
    """
    if len(labels) != 2 or len(sizes) != 2:
        raise ReferenceTableError(f"expected 2 layout dims, got {len(labels)}")
    if labels[0] != SAMPLES_LABEL:
        raise ReferenceTableError(f"dim[0].label must be {SAMPLES_LABEL!r}, got {labels[0]!r}")
    names = tuple(labels[1].split(","))
    if names != FIELDS:
        raise ReferenceTableError(f"dim[1].label must list the fields {FIELDS_LABEL!r}")
    n, m = int(sizes[0]), int(sizes[1])
    if m != len(FIELDS) or not 1 <= n <= MAX_ROWS:
        raise ReferenceTableError(f"bad sizes {n} x {m} (1 to {MAX_ROWS} rows of "
                                  f"{len(FIELDS)} fields)")
    if len(data) != n * m:
        raise ReferenceTableError(f"data has {len(data)} values, layout says {n * m}")
    try:
        table = np.asarray(data, dtype=float).reshape(n, m)
    except (TypeError, ValueError):
        raise ReferenceTableError("data must be numbers") from None
    if not (np.isfinite(table).all() and (np.abs(table) <= MAX_VALUE).all()):
        raise ReferenceTableError(f"table contains NaN, infinite or values beyond "
                                  f"{MAX_VALUE:g}")
    bad = ~(np.isin(table[:, KIND], (LINE, ARC)) & np.isin(table[:, TURN], (-1.0, 1.0))
            & (table[:, RADIUS] >= 0.0))
    if bad.any():
        raise ReferenceTableError(f"row {int(np.argmax(bad))}: kind must be 0 or 1, turn +1 "
                                  "or -1 and radius >= 0")
    if n > 1:
        t = table[:, 0]
        period = float(t[1] - t[0])
        if not MIN_PERIOD_S <= period <= MAX_PERIOD_S:
            raise ReferenceTableError(f"sample period {period:g} s outside "
                                      f"[{MIN_PERIOD_S:g}, {MAX_PERIOD_S:g}] s")
        i = np.arange(n)
        off = np.abs(t - t[0] - i * period) > GRID_TOL * period * np.maximum(1, i)
        if off.any():
            raise ReferenceTableError(f"sample {int(np.argmax(off))} is off the uniform "
                                      "time grid")
    return ReferenceTable(table)
