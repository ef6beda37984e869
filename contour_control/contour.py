"""Contour error of the end effector and the joint-space coupling gains (eqs 40, 44-46).

Sign convention: the contour error is positive when the end effector lies to the left of
the direction of travel, so eq (40) reads eps = c_x e_x + c_y e_y with e = P - P_d and
(c_x, c_y) = (-sin theta, cos theta). For an arc the same convention gives
eps = turn (R - |P - centre|).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from contour_control.reference import ARC, ReferenceSample


def contour_error(x: float, y: float, ref: ReferenceSample) -> tuple[float, float, float]:
    """Signed contour error [m] and its gradient (n_x, n_y) with respect to the position.

    For a line (eq 40) the gradient is the cross-coupling operator (c_x, c_y); for an arc it
    is the unit vector from the end effector towards the left of travel.
    """
    if ref.kind == ARC:
        dx = x - ref.centre_x
        dy = y - ref.centre_y
        r = math.hypot(dx, dy)
        if r == 0.0:
            return ref.turn * ref.radius, ref.cx, ref.cy
        return ref.turn * (ref.radius - r), -ref.turn * dx / r, -ref.turn * dy / r
    return ref.cx * (x - ref.x) + ref.cy * (y - ref.y), ref.cx, ref.cy


def contour_error_rate(vx: float, vy: float, nx: float, ny: float, ref: ReferenceSample) -> float:
    """Rate of the contour error [m/s] for an end-effector velocity (vx, vy).

    Line: n . (v - v_d), exact since n is constant along a segment. Arc: the error
    turn (R - |P - centre|) does not depend on P_d, so its rate is n . v.
    """
    if ref.kind == ARC:
        return nx * vx + ny * vy
    return nx * (vx - ref.dx) + ny * (vy - ref.dy)


def coupling_gains(
    jac: tuple[float, float, float, float], nx: float, ny: float
) -> tuple[float, float]:
    """Contouring-error compensation gains [C1, C2] = [c_x, c_y] J(q) (eq 46) [m/rad]."""
    j11, j12, j21, j22 = jac
    return nx * j11 + ny * j21, nx * j12 + ny * j22


def linearized_contour_error(
    jac: tuple[float, float, float, float], nx: float, ny: float, e1: float, e2: float
) -> float:
    """eps = [c_x, c_y] J(q) e_q (eq 45): the first-order contour error from joint errors."""
    c1, c2 = coupling_gains(jac, nx, ny)
    return c1 * e1 + c2 * e2


def point_segment_distance(
    px: np.ndarray, py: np.ndarray, ax: float, ay: float, bx: float, by: float
) -> np.ndarray:
    """Euclidean distance from points (px, py) to the segment A-B [m] (vectorised)."""
    ux, uy = bx - ax, by - ay
    length2 = ux * ux + uy * uy
    s = np.clip(((px - ax) * ux + (py - ay) * uy) / length2, 0.0, 1.0)
    return np.hypot(px - (ax + s * ux), py - (ay + s * uy))


def point_polyline_distance(px: np.ndarray, py: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from points to the nearest point of a polyline given as an (n, 2) array [m]."""
    d = np.full(np.shape(px), np.inf)
    for (ax, ay), (bx, by) in itertools.pairwise(vertices):
        d = np.minimum(d, point_segment_distance(px, py, ax, ay, bx, by))
    return d
