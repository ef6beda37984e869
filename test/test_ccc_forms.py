"""The forms of the cross-coupled contour compensation (``ccc.form``, docs/model.md section
5.1): each does what its derivation says.

* ``reference`` moves the joint reference so that the end effector's reference moves along
  the path normal by -k eps (forward kinematics as the oracle), and the joint loop then sees
  (1 + k) times the contour error: under a ramp disturbance the contour error falls by 1 + k
  and K-hat is what it is without the compensation;
* ``torque`` (eq 42) is absorbed by ANTSMC's adaptation: under a ramp disturbance the
  contour error is the joint controller's own and K-hat differs from it by exactly -tau_c;
* ``torque_unintegrated`` keeps the torque out of K-hat (and out of PID's integral): K-hat
  and the integral are what they are without the compensation, the contour error is lower;
* every form gives negative feedback with ``sign: negative_feedback`` and positive feedback
  with the paper's sign; the contour force and the correction stay within their bounds.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from support import ARM, KHZ_TORQUE_LIMIT_NM, Line, SetPoint, khz_config, paper_config, sim_config

from contour_control.contour import contour_error
from contour_control.control import PIDGains, make_controller
from contour_control.control.cross_coupling import CCC_FORMS, corrected_reference
from contour_control.control.factory import G_CCC, G_MODEL
from contour_control.metrics import compute_metrics
from contour_control.model import ActuatorFault, Plant, forward_kinematics, inverse_kinematics
from contour_control.model.two_link import arm_at, jacobian
from contour_control.reference import DQ1, DQ2, Q1, Q2, as_row
from contour_control.simulation import simulate

SET_POINT = (0.3, 1.2)
THETA = 0.7
"""The line through the set point: 0.7 rad from the x axis."""


def with_ccc(config, **changes):
    return replace(config, ccc=replace(config.ccc, **changes))


def off_the_line(distance_m: float) -> tuple[np.ndarray, tuple[float, float]]:
    """The reference row of the set point on its line, and a joint state whose end effector
    lies ``distance_m`` to the left of the line (eps = +distance_m)."""
    ref = SetPoint(SET_POINT, theta_rad=THETA).sample(0.0)
    q = inverse_kinematics(ARM, ref.x + distance_m * ref.cx, ref.y + distance_m * ref.cy, 1)
    return as_row(ref), q


@pytest.mark.parametrize("sign, direction", [("negative_feedback", -1.0), ("paper", 1.0)])
def test_reference_correction_moves_the_end_effector_reference_along_the_normal(
        sign: str, direction: float) -> None:
    k, d = 1.5, 1e-5
    row, q = off_the_line(d)
    dq = (0.2, -0.3)
    config = with_ccc(khz_config(), form="reference", reference_gain=k, sign=sign)
    g = make_controller(config, ARM).gains
    out = corrected_reference(g, G_CCC, arm_at(g, G_MODEL), q[0], q[1], dq[0], dq[1], row)
    # forward kinematics of the corrected joint reference: moved by -k eps along n (negative
    # feedback), to first order in the (1.5e-5 m) shift
    x0, y0 = forward_kinematics(ARM, row[Q1], row[Q2])
    x1, y1 = forward_kinematics(ARM, out[Q1], out[Q2])
    n = np.array([-math.sin(THETA), math.cos(THETA)])
    assert np.array([x1 - x0, y1 - y0]) == pytest.approx(direction * k * d * n, rel=1e-4)
    # the joint velocity reference moves by -k deps along n: J (dq_d' - dq_d) = -k deps n
    jac = np.array(jacobian(ARM, *q)).reshape(2, 2)
    deps = float(n @ jac @ np.array(dq))
    shift = jac @ np.array([out[DQ1] - row[DQ1], out[DQ2] - row[DQ2]])
    assert shift == pytest.approx(direction * k * deps * n, rel=1e-9)
    # against the corrected reference the contour component of the joint error is (1 + k) eps
    e = np.array([q[0] - out[Q1], q[1] - out[Q2]])
    assert float(n @ jac @ e) == pytest.approx((1.0 - direction * k) * d, rel=1e-4)


def test_the_contour_force_and_the_correction_are_bounded() -> None:
    row, q = off_the_line(2e-3)
    dq = (0.0, 0.0)
    jac = np.array(jacobian(ARM, *q)).reshape(2, 2)
    n = np.array([-math.sin(THETA), math.cos(THETA)])
    for limit, expected in ((1e7, 1e5 * 2e-3), (50.0, 50.0)):  # Kp eps = 200 N, bound 50 N
        config = with_ccc(khz_config(), kp=1e5, kd=0.0, force_limit_n=limit)
        tau = np.array(make_controller(config, ARM).contour_torque(q, dq, row))
        force = np.linalg.solve(jac.T, tau)  # tau = J^T F
        assert force == pytest.approx(-expected * n, rel=1e-6)
    config = with_ccc(khz_config(), form="reference", reference_gain=2.0, correction_limit_m=1e-3)
    g = make_controller(config, ARM).gains
    out = corrected_reference(g, G_CCC, arm_at(g, G_MODEL), q[0], q[1], 0.3, 0.1, row)
    v = np.linalg.solve(jac, n)  # held at 1 mm along -n, not 2 x 2 mm, and not moving
    assert np.array([out[Q1] - row[Q1], out[Q2] - row[Q2]]) == pytest.approx(-1e-3 * v)
    assert (out[DQ1], out[DQ2]) == (row[DQ1], row[DQ2])


@pytest.mark.parametrize("route", ["compiled", "plain"])
@pytest.mark.parametrize("k", [0.0, 2.0])
def test_the_reference_correction_stays_bounded_at_a_singular_arm(route: str, k: float) -> None:
    """Measured states at and near the stretched arm (sin q2 = 0): v = J^-1 n is damped below
    the margin, so the correction is finite and at most |k eps| |adj(J) n| / w0, and zero
    where det J is."""
    row, _ = off_the_line(0.0)
    limit = 1e-2  # |k eps| is held at 1 cm: the stretched arm is far off the line
    config = with_ccc(khz_config(), form="reference", reference_gain=k, correction_limit_m=limit)
    g = make_controller(config, ARM).gains
    corrected = corrected_reference if route == "compiled" else corrected_reference.py_func
    n = np.array([-math.sin(THETA), math.cos(THETA)])
    w0 = config.ccc.singularity_margin * ARM.l1 * ARM.l2
    for q in ((0.0, 0.0), (0.4, 0.0), (0.4, 1e-9), (0.4, 1e-4), (0.4, 0.02), (0.4, -0.03)):
        out = corrected(g, G_CCC, arm_at(g, G_MODEL), q[0], q[1], 0.3, -0.2, row)
        assert np.all(np.isfinite(out)), q
        j11, j12, j21, j22 = jacobian(ARM, *q)
        adj_n = np.abs([j22 * n[0] - j12 * n[1], j11 * n[1] - j21 * n[0]])
        for shift in ((out[Q1] - row[Q1], out[Q2] - row[Q2]),
                      (out[DQ1] - row[DQ1], out[DQ2] - row[DQ2])):
            assert np.all(np.abs(shift) <= limit * adj_n / w0 * (1.0 + 1e-12)), q
        if j11 * j22 - j12 * j21 == 0.0:
            assert np.array_equal(out, row), q
    # continuous where the damping starts: just inside and just outside the margin agree
    q2 = math.asin(config.ccc.singularity_margin)
    inside, outside = (corrected(g, G_CCC, arm_at(g, G_MODEL), 0.4, q2 * f, 0.3, -0.2, row)
                       for f in (1.0 - 1e-9, 1.0 + 1e-9))
    assert inside[Q1] - row[Q1] == pytest.approx(outside[Q1] - row[Q1], rel=1e-6, abs=1e-15)
    assert inside[Q2] - row[Q2] == pytest.approx(outside[Q2] - row[Q2], rel=1e-6, abs=1e-15)


def test_the_reference_form_gives_a_finite_torque_at_the_stretched_arm() -> None:
    """The law on a measured state where det J = 0 exactly: a torque, not NaN (which the
    nodes would count and replace by zero torque, dropping the arm for a period)."""
    row, _ = off_the_line(0.0)
    config = with_ccc(khz_config(), form="reference", reference_gain=2.0)
    tau1, tau2, _ = make_controller(config, ARM).evaluate(0.0, (0.0, 0.0), (0.3, -0.2), row)
    assert math.isfinite(tau1) and math.isfinite(tau2)


# --------------------------------------------------------------------------- ramp disturbance
RAMP_PLANT = Plant(
    uncertainty_scale=0.0,
    fault=ActuatorFault(onset_time_s=(0.0, 0.0), evolution_rate_per_s=(0.05, 0.05),
                        magnitude_scale=(1.0, 0.0)),
    torque_limit_nm=KHZ_TORQUE_LIMIT_NM,
)
"""A fault that grows as a ramp on joint 1 (gamma = 1 - exp(-0.05 t), about 1.5 N m/s at the
set point): ANTSMC's adaptation follows it with a constant lag s = -(dK/dt) / xi, so its
joint error, its contour error and its estimate have quasi-steady values to compare."""
RAMP_END_S = 4.0
REFERENCE_GAIN = 1.0


def ramp_run(controller_type: str, law: str, **ccc: object) -> tuple[float, tuple, tuple]:
    """(contour error [m], internal state, CCC torque [N m]) at the end of a run at the set
    point under the ramp, with the 1 kHz gains and CCC gains Kp = 2e5 N/m, Kd = 1000 N s/m."""
    config = with_ccc(khz_config(f"ccc_{law}"), kp=2e5, kd=1000.0, force_limit_n=100.0,
                      reference_gain=REFERENCE_GAIN, **ccc)
    controller = make_controller(config, ARM, controller_type)
    ref = SetPoint(SET_POINT, duration_s=10.0, theta_rad=THETA)
    result = simulate(RAMP_PLANT, controller, ref, sim_config("sampled", RAMP_END_S, 1e-4,
                                                               SET_POINT))
    assert result.stable, result.message
    q, dq = tuple(result.q[-1]), tuple(result.dq[-1])
    tau_c = make_controller(config, ARM).contour_torque(q, dq, as_row(ref.sample(RAMP_END_S)))
    return float(result.contour_error[-1]), controller.state, tau_c


def test_antsmc_under_a_ramp_k_hat_absorbs_the_torque_form_only() -> None:
    eps_alone, k_alone, _ = ramp_run("antsmc", "antsmc")
    assert abs(eps_alone) > 1e-6  # the lag makes a contour error worth correcting (1.7 um)
    # eq (42): the same contour error, and K-hat holds K minus the CCC torque
    eps, k_hat, tau_c = ramp_run("ccc_antsmc", "antsmc", form="torque")
    assert eps == pytest.approx(eps_alone, rel=0.02)
    assert np.abs(tau_c).max() > 0.04  # a torque K-hat has to absorb
    assert np.array(k_hat) - np.array(k_alone) == pytest.approx(-np.array(tau_c), rel=0.02)
    # kept out of the adaptation: K-hat as without CCC, and the contour error lower
    eps, k_hat, _ = ramp_run("ccc_antsmc", "antsmc", form="torque_unintegrated")
    assert k_hat == pytest.approx(k_alone, rel=1e-4, abs=1e-4)
    assert abs(eps) < 0.5 * abs(eps_alone)
    # reference correction: the joint loop sees (1 + k) eps, so eps falls by 1 + k, and K-hat
    # (which adapts on the joint loop's own s) is as without CCC
    eps, k_hat, _ = ramp_run("ccc_antsmc", "antsmc", form="reference")
    assert eps == pytest.approx(eps_alone / (1.0 + REFERENCE_GAIN), rel=0.02)
    assert k_hat == pytest.approx(k_alone, rel=1e-4, abs=1e-4)


def test_pid_integral_is_left_to_the_disturbance_by_the_unintegrated_form() -> None:
    eps_alone, z_alone, _ = ramp_run("pid", "pid")
    eps, z, _ = ramp_run("ccc_pid", "pid", form="torque_unintegrated")
    scale = np.abs(z_alone).max()
    assert z == pytest.approx(z_alone, abs=2e-3 * scale)  # the integral holds the fault alone
    assert abs(eps) < 0.1 * abs(eps_alone)
    _, z_torque, _ = ramp_run("ccc_pid", "pid", form="torque")
    assert np.abs(np.array(z_torque) - z_alone).max() > 100 * np.abs(
        np.array(z) - z_alone).max()  # the integral of eq (42)'s run took up the torque


def test_ntsmc_has_no_integrator_so_both_torque_forms_are_one_law() -> None:
    row, q = off_the_line(3e-4)
    dq = (0.1, -0.2)
    taus = [make_controller(with_ccc(khz_config("ccc_ntsmc"), form=form), ARM).evaluate(
        0.0, q, dq, row) for form in ("torque", "torque_unintegrated")]
    assert taus[0] == taus[1]


# --------------------------------------------------------------------------- sign
LINE = Line(start=(0.30, -0.10), theta_rad=math.radians(100), speed_m_s=0.2, duration_s=1.0)
SOFT_PID = PIDGains(kp=(200.0, 50.0), ki=(0.0, 0.0), kd=(20.0, 5.0),
                    integral_limit_rad_s=(1.0, 1.0))
"""Joint 1 about 4x stiffer than joint 2: the joints lag differently (as test_control.py)."""


def line_contour_rms(controller_type: str, **ccc: object) -> float:
    config = with_ccc(replace(paper_config(controller_type), pid=SOFT_PID), reference_gain=1.0,
                      **ccc)
    r0 = LINE.sample(0.0)
    sim = sim_config("sampled", 1.2, 2.5e-4, (r0.q1, r0.q2), (r0.dq1, r0.dq2))
    result = simulate(Plant(uncertainty_scale=0.0, fault=None), make_controller(config, ARM),
                      LINE, sim)
    assert result.stable, result.message
    return compute_metrics(result, transient_cut_s=0.0).rms_contour_error_m


@pytest.mark.parametrize("form", CCC_FORMS)
def test_every_form_is_negative_feedback_with_its_sign_and_positive_with_the_papers(
        form: str) -> None:
    without = line_contour_rms("pid")
    assert without > 5e-4  # the soft PID makes a contour error worth correcting (1.1 mm)
    assert line_contour_rms("ccc_pid", form=form, sign="negative_feedback") < 0.9 * without
    assert line_contour_rms("ccc_pid", form=form, sign="paper") > 1.1 * without


def test_contour_error_of_the_set_point_state_is_the_offset() -> None:
    # the helper's geometry, checked once: eps of the offset state is the offset
    row, q = off_the_line(1e-4)
    x, y = forward_kinematics(ARM, *q)
    ref = SetPoint(SET_POINT, theta_rad=THETA).sample(0.0)
    assert contour_error(x, y, ref)[0] == pytest.approx(1e-4, rel=1e-9)
    assert row[Q1] == SET_POINT[0] and row[Q2] == SET_POINT[1]
