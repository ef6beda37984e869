"""Contour error (eq 40), its rate, the coupling gains (eq 46) and the linearisation (eq 45).

Sign convention (contour.py): eps > 0 when the end effector is to the left of the direction of
travel; (cx, cy) = (-sin theta, cos theta) is the left normal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import ARM, SetPoint

from contour_control.contour import (
    contour_error,
    contour_error_rate,
    coupling_gains,
    linearized_contour_error,
    point_polyline_distance,
    point_segment_distance,
)
from contour_control.model import forward_kinematics, jacobian
from contour_control.reference import ARC, LINE, ReferenceSample

RNG_SEED = 11


def line_ref(x: float, y: float, theta: float, speed: float = 0.2) -> ReferenceSample:
    """Reference at (x, y) moving along direction theta."""
    ux, uy = math.cos(theta), math.sin(theta)
    return ReferenceSample(
        0.0, x, y, speed * ux, speed * uy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        kind=LINE, cx=-uy, cy=ux,
    )  # fmt: skip


def arc_ref(
    centre: tuple[float, float], radius: float, angle: float, turn: int, speed: float = 0.2
) -> ReferenceSample:
    """Reference on a circle at polar angle ``angle``, travelling ccw (turn=+1) or cw (-1)."""
    cx0, cy0 = centre
    dx, dy = turn * -math.sin(angle), turn * math.cos(angle)  # direction of travel
    return ReferenceSample(
        0.0, cx0 + radius * math.cos(angle), cy0 + radius * math.sin(angle),
        speed * dx, speed * dy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        kind=ARC, cx=-dy, cy=dx, centre_x=cx0, centre_y=cy0, radius=radius, turn=turn,
    )  # fmt: skip


# --------------------------------------------------------------------------- lines


def test_line_error_is_signed_distance_positive_to_the_left() -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(200):
        theta = float(rng.uniform(-math.pi, math.pi))
        ref = line_ref(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), theta)
        along, left = rng.uniform(-0.1, 0.1, 2)
        ux, uy = math.cos(theta), math.sin(theta)
        px = ref.x + along * ux - left * uy
        py = ref.y + along * uy + left * ux
        eps, nx, ny = contour_error(px, py, ref)
        # exact distance to the line through P_d, independent of where along it P is
        distance = abs(ux * (py - ref.y) - uy * (px - ref.x))
        assert abs(eps) == pytest.approx(distance, rel=1e-9, abs=1e-15)
        assert eps == pytest.approx(left, rel=1e-9, abs=1e-15)
        assert (nx, ny) == (ref.cx, ref.cy)
    # the axes of eq (40): travelling along +x, +y is to the left
    ref = line_ref(0.1, 0.2, 0.0)
    assert contour_error(0.3, 0.25, ref)[0] == pytest.approx(0.05)
    assert contour_error(0.3, 0.15, ref)[0] == pytest.approx(-0.05)
    assert contour_error(0.5, 0.2, ref)[0] == 0.0
    assert contour_error(0.1, 0.2, ref)[0] == 0.0


def line_error_along(
    p0: np.ndarray, v: np.ndarray, vd: np.ndarray, theta: float, t: float
) -> float:
    """eps(t) for P(t) = p0 + v t against a reference at (0.2, 0.1) + vd t on direction theta."""
    return contour_error(*(p0 + v * t), line_ref(0.2 + vd[0] * t, 0.1 + vd[1] * t, theta))[0]


def test_line_error_rate_is_the_time_derivative_of_the_error() -> None:
    # P and P_d move with constant velocities (P_d even off the line, as in a blend):
    # eps(t) = n . (P(t) - P_d(t)), so deps/dt = n . (v - v_d) exactly.
    rng = np.random.default_rng(RNG_SEED)
    p0 = np.array([0.21, 0.12])
    d = 1e-6
    for _ in range(50):
        theta = float(rng.uniform(-math.pi, math.pi))
        v = rng.uniform(-0.3, 0.3, 2)
        vd = rng.uniform(-0.3, 0.3, 2)
        ref0 = line_ref(0.2, 0.1, theta)
        ref0.dx, ref0.dy = vd
        _, nx, ny = contour_error(*p0, ref0)
        rate = contour_error_rate(v[0], v[1], nx, ny, ref0)
        fd = (line_error_along(p0, v, vd, theta, d) - line_error_along(p0, v, vd, theta, -d)) / (
            2 * d
        )
        assert rate == pytest.approx(fd, abs=1e-9)


# --------------------------------------------------------------------------- arcs


@pytest.mark.parametrize("turn", [1, -1])
def test_arc_error_is_turn_times_radius_minus_distance(turn: int) -> None:
    rng = np.random.default_rng(RNG_SEED + turn)
    centre, radius = (0.15, 0.05), 0.1
    for _ in range(200):
        ref = arc_ref(centre, radius, float(rng.uniform(-math.pi, math.pi)), turn)
        px, py = rng.uniform(-0.1, 0.4, 2)
        r = math.hypot(px - centre[0], py - centre[1])
        eps, nx, ny = contour_error(float(px), float(py), ref)
        assert eps == pytest.approx(turn * (radius - r), rel=1e-12, abs=1e-15)
        assert math.hypot(nx, ny) == pytest.approx(1.0)
    # at the centre the gradient is undefined: the reference's left normal is used
    ref = arc_ref(centre, radius, 0.3, turn)
    assert contour_error(*centre, ref) == (turn * radius, ref.cx, ref.cy)


@pytest.mark.parametrize("turn", [1, -1])
def test_arc_error_is_positive_to_the_left_of_travel(turn: int) -> None:
    # counter-clockwise, the left of travel is the inside of the circle; clockwise, outside
    centre, radius = (0.1, 0.1), 0.15
    for angle in np.linspace(-math.pi, math.pi, 13):
        ref = arc_ref(centre, radius, float(angle), turn)
        for b in (0.004, -0.004):
            eps = contour_error(ref.x + b * ref.cx, ref.y + b * ref.cy, ref)[0]
            assert math.copysign(1.0, eps) == math.copysign(1.0, b)
            assert eps == pytest.approx(b, rel=1e-12)


@pytest.mark.parametrize("kind", ["line", "arc_ccw", "arc_cw"])
def test_gradient_is_consistent_with_the_error(kind: str) -> None:
    # (nx, ny) is the gradient of eps (finite differences), and the step P - eps n lands on
    # the contour: the gradient points the way eps increases, at unit rate.
    rng = np.random.default_rng(RNG_SEED)
    d = 1e-7
    for _ in range(100):
        angle = float(rng.uniform(-math.pi, math.pi))
        if kind == "line":
            ref = line_ref(0.2, 0.1, angle)
        else:
            ref = arc_ref((0.1, 0.05), 0.12, angle, 1 if kind == "arc_ccw" else -1)
        px, py = ref.x + float(rng.uniform(-0.02, 0.02)), ref.y + float(rng.uniform(-0.02, 0.02))
        eps, nx, ny = contour_error(px, py, ref)
        gx = (contour_error(px + d, py, ref)[0] - contour_error(px - d, py, ref)[0]) / (2 * d)
        gy = (contour_error(px, py + d, ref)[0] - contour_error(px, py - d, ref)[0]) / (2 * d)
        assert (nx, ny) == pytest.approx((gx, gy), abs=1e-7)
        assert contour_error(px - eps * nx, py - eps * ny, ref)[0] == pytest.approx(0.0, abs=1e-15)
        # and a small step along -sgn(eps) n reduces |eps|
        h = 1e-4 * math.copysign(1.0, eps)
        assert abs(contour_error(px - h * nx, py - h * ny, ref)[0]) < abs(eps) or abs(eps) < 1e-4


def test_arc_error_rate_is_the_time_derivative_of_the_error() -> None:
    # End effector lagging the reference by 0.05 rad of arc, 2 mm outside the circle, moving
    # with v; the arc (centre, radius) is fixed, so deps/dt is that of |P(t) - c| alone.
    centre, radius, turn = (0.1, 0.05), 0.12, 1
    ref = arc_ref(centre, radius, 0.6, turn, speed=0.2)
    lag = 0.6 - 0.05
    p0 = np.array(centre) + (radius + 0.002) * np.array([math.cos(lag), math.sin(lag)])
    v = np.array([-0.08, 0.15])
    _, nx, ny = contour_error(*p0, ref)
    d = 1e-6
    fd = (contour_error(*(p0 + v * d), ref)[0] - contour_error(*(p0 - v * d), ref)[0]) / (2 * d)
    assert fd == pytest.approx(nx * v[0] + ny * v[1], abs=1e-9)  # n . v is the exact rate
    assert contour_error_rate(v[0], v[1], nx, ny, ref) == pytest.approx(fd, abs=1e-6)


# --------------------------------------------------------------------------- eqs (45)-(46)


def test_coupling_gains_are_normal_times_jacobian() -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(100):
        q = rng.uniform(-math.pi, math.pi, 2)
        theta = float(rng.uniform(-math.pi, math.pi))
        n = np.array([-math.sin(theta), math.cos(theta)])
        jac = jacobian(ARM, *q)
        expected = n @ np.array(jac).reshape(2, 2)
        assert coupling_gains(jac, *n) == pytest.approx(tuple(expected), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("kind", ["line", "arc"])
def test_linearized_error_matches_the_exact_error_to_first_order(kind: str) -> None:
    # eq (45): eps ~ [cx cy] J(q_d) e_q; the remainder is second order in |e_q|, so halving
    # the joint error quarters it.
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        qd = np.array([rng.uniform(-1.5, 1.5), rng.uniform(0.3, 2.5)])  # away from q2 = 0
        theta = float(rng.uniform(-math.pi, math.pi))
        x, y = forward_kinematics(ARM, *qd)
        if kind == "line":
            ref = SetPoint((float(qd[0]), float(qd[1])), theta_rad=theta).sample(0.0)
        else:  # the reference point on a circle of radius 0.08 m whose centre is to its left
            ref = arc_ref((x + 0.08 * math.cos(theta), y + 0.08 * math.sin(theta)), 0.08,
                          theta + math.pi, 1)  # fmt: skip
            assert (ref.x, ref.y) == pytest.approx((x, y))
        eps_d, nx, ny = contour_error(x, y, ref)
        assert eps_d == pytest.approx(0.0, abs=1e-15)
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        remainders = []
        for size in (1e-3, 5e-4):
            e = size * direction
            exact = contour_error(*forward_kinematics(ARM, *(qd + e)), ref)[0]
            linear = linearized_contour_error(jacobian(ARM, *qd), nx, ny, *e)
            assert linear == pytest.approx(exact, abs=2 * size**2)
            remainders.append(abs(exact - linear))
        if remainders[0] > 1e-12:  # not a direction with a vanishing second-order term
            assert remainders[1] / remainders[0] == pytest.approx(0.25, abs=0.02)


# --------------------------------------------------------------------------- distances


def test_point_segment_and_polyline_distances() -> None:
    px = np.array([0.5, -0.3, 1.3, 0.2, 1.0])
    py = np.array([0.3, 0.4, -0.4, 0.0, 0.0])
    d = point_segment_distance(px, py, 0.0, 0.0, 1.0, 0.0)
    assert d == pytest.approx([0.3, 0.5, 0.5, 0.0, 0.0])
    # an L: (0,0) -> (1,0) -> (1,1); points nearest to each leg and to the corner
    vertices = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    qx = np.array([0.5, 1.2, 1.3, 0.9])
    qy = np.array([-0.1, 0.5, -0.4, 0.5])
    assert point_polyline_distance(qx, qy, vertices) == pytest.approx([0.1, 0.2, 0.5, 0.1])
    assert point_polyline_distance(qx, qy, vertices).shape == (4,)
