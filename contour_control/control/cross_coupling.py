"""Cross-coupled contour compensation (CCC), eqs (41)-(42) and (44)-(46), as a layer over any
joint controller (``factory.law``), in one of three forms (``ccc.form``, docs/model.md
section 5):

* ``torque`` (eq 42): the contour PD u_c = Kp eps + Kd deps/dt (eq 41) acts through the gains
  C = [c_x, c_y] J(q) (eq 46), i.e. as the task-space force u_c (c_x, c_y) mapped by J^T.
  With e = q - q_d and eps positive to the left of travel, negative feedback needs
  tau_c = -u_c C: a positive contour error must push the end effector back along
  -(c_x, c_y). Eq (42) adds +u_c C, which with the paper's own sign conventions pushes the
  arm further off the contour (docs/model.md); ``sign: paper`` keeps that sign.
* ``torque_unintegrated``: the same torque, kept out of the state the joint law integrates:
  ANTSMC's K-hat adapts on s - tau_c / k-hat, PID's integral runs on e - tau_c / Kp, so that
  the integrator does not cancel the torque (``factory.law`` passes tau_c to the joint law;
  NTSMC has no integrator, and the form is ``torque`` there).
* ``reference``: no torque; the joint reference is moved along the path normal by
  k eps (``reference_gain``), q_d' = q_d - k eps J^-1 n, so the joint loop itself drives
  the contour error to zero (:func:`corrected_reference`).

The contour force of the torque forms is bounded by ``force_limit_n``, the correction of the
reference form by ``correction_limit_m``: the compensation is for the small errors of
following the path, not for the approach to it. ``contour-sim ccc-gains`` designs all four
numbers (:mod:`contour_control.ccc_design`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contour_control.contour import contour_error_rate_row, contour_error_row, coupling_gains
from contour_control.jit import njit
from contour_control.model.two_link import TwoLinkParams, forward_kinematics, jacobian
from contour_control.packing import Layout
from contour_control.reference import DQ1, DQ2, Q1, Q2
from contour_control.schema import param

CCC_SIGNS = ("negative_feedback", "paper")
NEGATIVE_FEEDBACK = CCC_SIGNS.index("negative_feedback")
CCC_FORMS = ("torque", "torque_unintegrated", "reference")
UNINTEGRATED_FORM = CCC_FORMS.index("torque_unintegrated")
REFERENCE_FORM = CCC_FORMS.index("reference")


@dataclass(frozen=True, slots=True)
class CrossCouplingGains:
    """``ccc``: the contour PD u_c = kp eps + kd deps/dt (eq 41), the sign of eq (42), and
    where the compensation acts (``form``)."""

    kp: float = param(doc="contour proportional gain Kp (forms torque, torque_unintegrated)",
                      unit="N/m", ge=0.0, le=1e7, runtime=True, eq="41", torque=True)
    kd: float = param(doc="contour derivative gain Kd (forms torque, torque_unintegrated)",
                      unit="N s/m", ge=0.0, le=1e6, runtime=True, eq="41", torque=True)
    sign: str = param(doc="sign of the compensation: negative_feedback or paper (eq 42 "
                      "as printed)", choices=CCC_SIGNS, runtime=True, eq="42")
    form: str = param("torque", doc="where the compensation acts: torque (eq 42), "
                      "torque_unintegrated (eq 42 kept out of K-hat / the PID integral) or "
                      "reference (joint reference moved along the path normal)",
                      choices=CCC_FORMS, runtime=True, eq="42")
    force_limit_n: float = param(
        1e7, doc="forms torque, torque_unintegrated: bound of the contour force "
        "|Kp eps + Kd deps/dt| (the default: none)", unit="N", gt=0.0, le=1e7, runtime=True,
        eq="41", torque=True)
    reference_gain: float = param(
        0.0, doc="form reference: normal correction per metre of contour error, k in "
        "q_d' = q_d - k eps J^-1 n", ge=0.0, le=100.0, runtime=True, eq="45, 46")
    correction_limit_m: float = param(
        1.0, doc="form reference: bound of the normal correction |k eps| (the default: "
        "none, the arm reaches 0.4 m)", unit="m",
        gt=0.0, le=10.0, runtime=True)
    singularity_margin: float = param(
        0.05, doc="form reference: below this |sin q2| = |det J| / (l1 l2) of the measured "
        "arm, J^-1 n is damped, to zero at the singularity (the planner keeps the reference "
        "itself out of it: planner.singularity_margin)", gt=0.0, le=1.0, runtime=True)


CCC = Layout(CrossCouplingGains)
KP, KD, SIGN, FORM, FORCE_LIMIT, REFERENCE_GAIN, CORRECTION_LIMIT, SINGULARITY_MARGIN = (
    CCC.slots("kp", "kd", "sign", "form", "force_limit_n", "reference_gain",
              "correction_limit_m", "singularity_margin"))


@njit
def contour_torque(
    g: np.ndarray, o: int, model: TwoLinkParams, q1: float, q2: float, w1: float, w2: float,
    r: np.ndarray,
) -> tuple[float, float]:
    """tau_c = -/+ (Kp eps + Kd deps) [c_x, c_y] J(q) (eqs 41, 42, 46) [N m], with the
    :class:`CrossCouplingGains` in slots ``o ..`` of ``g``, the contour error measured on the
    controller's ``model`` against reference row ``r``."""
    j11, j12, j21, j22 = jacobian(model, q1, q2)
    x, y = forward_kinematics(model, q1, q2)
    eps, nx, ny = contour_error_row(x, y, r)
    vx = j11 * w1 + j12 * w2
    vy = j21 * w1 + j22 * w2
    deps = contour_error_rate_row(vx, vy, nx, ny, r)
    gain1, gain2 = coupling_gains((j11, j12, j21, j22), nx, ny)
    limit = g[o + FORCE_LIMIT]
    u = min(limit, max(-limit, g[o + KP] * eps + g[o + KD] * deps))
    if g[o + SIGN] == NEGATIVE_FEEDBACK:
        u = -u
    return u * gain1, u * gain2


@njit
def corrected_reference(
    g: np.ndarray, o: int, model: TwoLinkParams, q1: float, q2: float, w1: float, w2: float,
    r: np.ndarray,
) -> np.ndarray:
    """Reference row ``r`` with the joint reference moved along the path normal n:
    q_d' = q_d -/+ k eps v and dq_d' = dq_d -/+ k deps v, v = J(q)^-1 n the joint motion that
    moves the end effector by one metre along n (so [c_x, c_y] J v = 1, eq 45). Against it
    the joint error's contour component is (1 + k) eps: the joint loop drives eps to zero
    with (1 + k) times its own gain. The accelerations q_dd are not changed (they would need
    d^2 eps/dt^2).

    Near a singular arm (|det J| = l1 l2 |sin q2| below w0 = ``singularity_margin`` l1 l2)
    1 / det J is replaced by det J / w0^2, a damped inverse that is continuous at w0 and
    zero at the singularity, so the correction stays finite (at most |k eps| |adj(J) n| /
    w0) where J^-1 n would grow without bound."""
    j11, j12, j21, j22 = jacobian(model, q1, q2)
    x, y = forward_kinematics(model, q1, q2)
    eps, nx, ny = contour_error_row(x, y, r)
    deps = contour_error_rate_row(j11 * w1 + j12 * w2, j21 * w1 + j22 * w2, nx, ny, r)
    det = j11 * j22 - j12 * j21
    a1 = j22 * nx - j12 * ny  # adj(J) n
    a2 = j11 * ny - j21 * nx
    w0 = g[o + SINGULARITY_MARGIN] * model.l1 * model.l2
    if abs(det) >= w0:
        v1 = a1 / det
        v2 = a2 / det
    else:
        damped = det / (w0 * w0)
        v1 = a1 * damped
        v2 = a2 * damped
    k = g[o + REFERENCE_GAIN]
    limit = g[o + CORRECTION_LIMIT]
    d = k * eps
    dd = k * deps
    if abs(d) > limit:  # held at the bound: the correction does not move
        d = math.copysign(limit, d)
        dd = 0.0
    if g[o + SIGN] == NEGATIVE_FEEDBACK:
        d = -d
        dd = -dd
    out = r.copy()
    out[Q1] = r[Q1] + d * v1
    out[Q2] = r[Q2] + d * v2
    out[DQ1] = r[DQ1] + dd * v1
    out[DQ2] = r[DQ2] + dd * v2
    return out
