"""Planar paths made of straight segments and circular arcs, validated against the arm's reach.

Waypoints are given in *path units* and scaled by ``unit_m`` metres per unit: the paper's
triangle of eq (47), (3,1) -> (1,3) -> (1,1) -> (3,1), is written in units of 0.1 m because
the arm (l1 = l2 = 0.2 m, Section 5.1) reaches 0.4 m only. Segment i runs from waypoint i to
waypoint i + 1; an arc segment also has a centre (path units) and a turning sense.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from contour_control.model.two_link import TwoLinkParams
from contour_control.planning.errors import PathError

LINE_SEGMENT = "line"
ARC_CCW = "arc_ccw"
ARC_CW = "arc_cw"
SEGMENT_TYPES = (LINE_SEGMENT, ARC_CCW, ARC_CW)

MIN_SEGMENT_M = 1e-6
"""Segments shorter than this [m] are rejected as zero-length."""
ARC_RADIUS_TOL_M = 1e-6
"""Start and end of an arc must be equidistant from its centre to this tolerance [m]."""
TANGENT_TOL_RAD = 1e-6
"""Two segments whose tangents differ by less than this [rad] meet smoothly (no corner)."""

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class LineSegment:
    """A straight segment from (x0, y0) to (x1, y1) [m]; theta is its direction (eq 40)."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def length_m(self) -> float:
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)

    @property
    def unit(self) -> tuple[float, float]:
        """Unit direction (cos theta, sin theta)."""
        n = self.length_m
        return (self.x1 - self.x0) / n, (self.y1 - self.y0) / n

    def point(self, s: float) -> tuple[float, float]:
        """The point at arc length s [m] from the start."""
        ux, uy = self.unit
        return self.x0 + s * ux, self.y0 + s * uy

    def tangent(self, s: float) -> tuple[float, float]:
        """Unit tangent at arc length s (constant for a line)."""
        return self.unit


@dataclass(frozen=True, slots=True)
class ArcSegment:
    """A circular arc from (x0, y0) to (x1, y1) [m] about (cx, cy), turning ``turn`` (+1 ccw).

    ``phi0`` is the polar angle of the start about the centre and ``sweep`` the signed swept
    angle [rad] (positive counter-clockwise, 0 < |sweep| < 2 pi).
    """

    x0: float
    y0: float
    x1: float
    y1: float
    cx: float
    cy: float
    radius: float
    turn: int
    phi0: float
    sweep: float

    @property
    def length_m(self) -> float:
        return self.radius * abs(self.sweep)

    def angle(self, s: float) -> float:
        """Polar angle about the centre at arc length s [m]."""
        return self.phi0 + self.turn * s / self.radius

    def point(self, s: float) -> tuple[float, float]:
        phi = self.angle(s)
        return self.cx + self.radius * math.cos(phi), self.cy + self.radius * math.sin(phi)

    def tangent(self, s: float) -> tuple[float, float]:
        phi = self.angle(s)
        return -self.turn * math.sin(phi), self.turn * math.cos(phi)

    def contains_angle(self, phi: float) -> bool:
        """Whether the polar angle phi lies on the swept part of the circle."""
        return ((phi - self.phi0) * self.turn) % _TWO_PI <= abs(self.sweep)


Segment = LineSegment | ArcSegment


@dataclass(frozen=True, slots=True)
class Path:
    """A validated path: its segments [m] and the waypoints they join.

    Attributes
    ----------
    segments : segment i runs from waypoint i to waypoint i + 1.
    waypoints_m : the waypoints (x, y) [m].
    unit_m : metres per path unit (for messages in the units of the configuration).
    """

    segments: tuple[Segment, ...]
    waypoints_m: tuple[tuple[float, float], ...]
    unit_m: float = 1.0

    @property
    def length_m(self) -> float:
        return sum(seg.length_m for seg in self.segments)

    def is_smooth_joint(self, k: int) -> bool:
        """Whether segments k - 1 and k meet with a continuous tangent (k = 1 .. n_seg - 1)."""
        a = self.segments[k - 1]
        b = self.segments[k]
        tax, tay = a.tangent(a.length_m)
        tbx, tby = b.tangent(0.0)
        return abs(math.atan2(tax * tby - tay * tbx, tax * tbx + tay * tby)) < TANGENT_TOL_RAD

    def polyline(self, points_per_arc: int = 64) -> list[tuple[float, float]]:
        """Points along the path [m] (arcs sampled), for plots and distance checks."""
        out = [self.waypoints_m[0]]
        for seg in self.segments:
            if isinstance(seg, ArcSegment):
                n = max(2, points_per_arc)
                out.extend(seg.point(seg.length_m * i / n) for i in range(1, n))
            out.append((seg.x1, seg.y1))
        return out


def build_path(
    x: Sequence[float],
    y: Sequence[float],
    unit_m: float,
    arm: TwoLinkParams,
    segment_types: Sequence[str] | None = None,
    arc_centre_x: Sequence[float] | None = None,
    arc_centre_y: Sequence[float] | None = None,
) -> Path:
    """Build and validate a path from flat waypoint arrays.

    Parameters
    ----------
    x, y : waypoint coordinates in path units (equal lengths, at least two points).
    unit_m : metres per path unit (> 0).
    arm : gives the reachable annulus ``reach_m``.
    segment_types : one of ``line``, ``arc_ccw``, ``arc_cw`` per segment (default: all lines).
    arc_centre_x, arc_centre_y : arc centres in path units, one per segment (ignored for
        lines; needed only if there is an arc).

    Raises
    ------
    PathError
        Naming the offending waypoint index and its coordinates: fewer than two points,
        repeated consecutive points, a zero-length segment, an arc whose start and end are not
        equidistant from its centre, or a point of the path outside the arm's reach (for arcs
        the whole arc is checked).
    ValueError
        For malformed arguments (mismatched lengths, unknown segment type, unit_m <= 0).
    """
    if not unit_m > 0.0 or not math.isfinite(unit_m):
        raise ValueError(f"unit_m must be a positive finite number, got {unit_m!r}")
    if len(x) != len(y):
        raise ValueError(f"path.x has {len(x)} values but path.y has {len(y)}")
    pts = [(float(a), float(b)) for a, b in zip(x, y, strict=True)]
    if len(pts) < 2:
        index = len(pts) - 1 if pts else 0
        raise PathError(index, pts[0] if pts else (math.nan, math.nan), unit_m,
                        f"a path needs at least two waypoints, got {len(pts)}")
    n_seg = len(pts) - 1
    types = list(segment_types) if segment_types is not None else [LINE_SEGMENT] * n_seg
    if len(types) != n_seg:
        raise ValueError(f"path.segment_types needs {n_seg} entries (one per segment), "
                         f"got {len(types)}")
    for i, kind in enumerate(types):
        if kind not in SEGMENT_TYPES:
            raise ValueError(f"path.segment_types[{i}] must be one of {list(SEGMENT_TYPES)}, "
                             f"got {kind!r}")
    has_arc = any(kind != LINE_SEGMENT for kind in types)
    if has_arc:
        for name, arr in (("arc_centre_x", arc_centre_x), ("arc_centre_y", arc_centre_y)):
            if arr is None or len(arr) != n_seg:
                got = "none" if arr is None else str(len(arr))
                raise ValueError(f"path.{name} needs {n_seg} entries (one per segment, ignored "
                                 f"for lines), got {got}")

    inner, outer = arm.reach_m
    for i, (px, py) in enumerate(pts):
        r = math.hypot(px, py) * unit_m
        if r > outer or r < inner:
            raise PathError(i, (px, py), unit_m, f"at radius {r:.6g} m, outside the arm's reach "
                            f"[{inner:.6g}, {outer:.6g}] m")
    segments: list[Segment] = []
    for i in range(n_seg):
        (ax, ay), (bx, by) = pts[i], pts[i + 1]
        if (ax, ay) == (bx, by):
            raise PathError(i + 1, (bx, by), unit_m,
                            f"repeats waypoint {i}: consecutive waypoints must differ")
        x0, y0, x1, y1 = ax * unit_m, ay * unit_m, bx * unit_m, by * unit_m
        if types[i] == LINE_SEGMENT:
            seg: Segment = LineSegment(x0, y0, x1, y1)
            _check_line_reach(seg, i, pts, unit_m, inner)
        else:
            assert arc_centre_x is not None and arc_centre_y is not None
            seg = _make_arc(i, pts, unit_m, float(arc_centre_x[i]), float(arc_centre_y[i]),
                            1 if types[i] == ARC_CCW else -1)
            _check_arc_reach(seg, i, pts, unit_m, inner, outer)
        if seg.length_m < MIN_SEGMENT_M:
            raise PathError(i + 1, (bx, by), unit_m,
                            f"segment {i} from waypoint {i} has length {seg.length_m:.3g} m "
                            f"< {MIN_SEGMENT_M:g} m (zero-length segment)")
        segments.append(seg)
    return Path(tuple(segments), tuple((px * unit_m, py * unit_m) for px, py in pts), unit_m)


def _make_arc(
    i: int, pts: list[tuple[float, float]], unit_m: float, cxu: float, cyu: float, turn: int
) -> ArcSegment:
    (ax, ay), (bx, by) = pts[i], pts[i + 1]
    cx, cy = cxu * unit_m, cyu * unit_m
    x0, y0, x1, y1 = ax * unit_m, ay * unit_m, bx * unit_m, by * unit_m
    r0 = math.hypot(x0 - cx, y0 - cy)
    r1 = math.hypot(x1 - cx, y1 - cy)
    if r0 < MIN_SEGMENT_M:
        raise PathError(i, (ax, ay), unit_m,
                        f"arc segment {i} starts at its centre ({cxu:.6g}, {cyu:.6g})")
    if abs(r0 - r1) > ARC_RADIUS_TOL_M:
        raise PathError(i + 1, (bx, by), unit_m,
                        f"arc segment {i} about centre ({cxu:.6g}, {cyu:.6g}) has radius "
                        f"{r0:.6g} m at waypoint {i} but {r1:.6g} m here (the radius does not "
                        f"fit; tolerance {ARC_RADIUS_TOL_M:g} m)")
    phi0 = math.atan2(y0 - cy, x0 - cx)
    phi1 = math.atan2(y1 - cy, x1 - cx)
    sweep = turn * (((phi1 - phi0) * turn) % _TWO_PI)
    return ArcSegment(x0, y0, x1, y1, cx, cy, 0.5 * (r0 + r1), turn, phi0, sweep)


def _check_line_reach(
    seg: LineSegment, i: int, pts: list[tuple[float, float]], unit_m: float, inner: float
) -> None:
    """The farthest point of a line is an end (checked); the nearest may be interior."""
    if inner <= 0.0:
        return
    ux, uy = seg.unit
    s = min(seg.length_m, max(0.0, -(seg.x0 * ux + seg.y0 * uy)))
    px, py = seg.point(s)
    if math.hypot(px, py) < inner:
        raise PathError(i, pts[i], unit_m,
                        f"line segment {i} to waypoint {i + 1} passes ({px:.6g}, {py:.6g}) m, "
                        f"inside the arm's inner reach {inner:.6g} m")


def _check_arc_reach(
    seg: ArcSegment, i: int, pts: list[tuple[float, float]], unit_m: float,
    inner: float, outer: float,
) -> None:
    """Check the arc's farthest and nearest points from the shoulder (on the line through the
    origin and the centre, where they lie on the swept part)."""
    d = math.hypot(seg.cx, seg.cy)
    if d == 0.0:
        return  # every point at radius R, equal to the (checked) end points
    far = math.atan2(seg.cy, seg.cx)
    for phi, bad in ((far, lambda r: r > outer), (far + math.pi, lambda r: r < inner)):
        if seg.contains_angle(phi):
            px = seg.cx + seg.radius * math.cos(phi)
            py = seg.cy + seg.radius * math.sin(phi)
            r = math.hypot(px, py)
            if bad(r):
                raise PathError(i, pts[i], unit_m,
                                f"arc segment {i} to waypoint {i + 1} passes ({px:.6g}, "
                                f"{py:.6g}) m at radius {r:.6g} m, outside the arm's reach "
                                f"[{inner:.6g}, {outer:.6g}] m")
