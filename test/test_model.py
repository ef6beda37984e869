"""The two-link model (eq 43), uncertainty and faults (eqs 7-9, Section 5.1) and the plant.

Physics checks: M symmetric positive definite and equal to the links' kinetic energy,
Property 2 (Mdot - 2C skew-symmetric) for the textbook Coriolis matrix and not for the matrix
printed under eq (43), energy conservation of the unforced arm, and agreement with Pinocchio.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from support import ARM

from contour_control.model import (
    ActuatorFault,
    Plant,
    TwoLinkParams,
    UnreachableError,
    coriolis,
    fault_profile,
    forward_kinematics,
    gravity,
    inertia,
    inverse_kinematics,
    jacobian,
    jacobian_dot,
    lumped_uncertainty,
)
from contour_control.model.two_link import kinetic_energy, potential_energy
from contour_control.model.uncertainty import fault_vector

RNG_SEED = 20240611


def random_states(n: int, seed: int = RNG_SEED) -> np.ndarray:
    """n states (q1, q2, dq1, dq2): angles over the whole circle, speeds up to 5 rad/s."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, (n, 2))
    dq = rng.uniform(-5.0, 5.0, (n, 2))
    return np.hstack([q, dq])


def mass_matrix(p: TwoLinkParams, q2: float) -> np.ndarray:
    m11, m12, m22 = inertia(p, q2)
    return np.array([[m11, m12], [m12, m22]])


def coriolis_matrix(
    p: TwoLinkParams, q2: float, dq1: float, dq2: float, variant: str
) -> np.ndarray:
    return np.array(coriolis(p, q2, dq1, dq2, variant)).reshape(2, 2)


def wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


# --------------------------------------------------------------------------- inertia matrix


def test_inertia_is_symmetric_positive_definite_over_the_workspace() -> None:
    # M12 = M21 by construction (one value); positive definite for every q2 on a fine grid,
    # with the smallest eigenvalue well away from zero for the Section 5.1 arm.
    for q2 in np.linspace(-math.pi, math.pi, 721):
        m = mass_matrix(ARM, float(q2))
        eig = np.linalg.eigvalsh(m)
        assert eig[0] > 0.1, (q2, eig)
    # and for randomly drawn physical parameters
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(200):
        m1, m2, l1, l2, i1, i2 = rng.uniform(0.05, 2.0, 6)
        p = TwoLinkParams(m1, m2, l1, l2, l1 * rng.uniform(0, 1), l2 * rng.uniform(0, 1), i1, i2)
        m = mass_matrix(p, float(rng.uniform(-math.pi, math.pi)))
        assert np.allclose(m, m.T)
        assert np.linalg.eigvalsh(m)[0] > 0.0


def test_kinetic_energy_equals_sum_of_link_energies() -> None:
    # 0.5 dq^T M dq against 0.5 m |v_com|^2 + 0.5 I w^2 of each link, with the centre-of-mass
    # velocities differentiated by hand: an independent derivation of eq (43)'s M.
    p = ARM
    for q1, q2, w1, w2 in random_states(100):
        w12 = w1 + w2
        v1 = p.r1 * w1 * np.array([-math.sin(q1), math.cos(q1)])
        v2 = p.l1 * w1 * np.array([-math.sin(q1), math.cos(q1)]) + p.r2 * w12 * np.array(
            [-math.sin(q1 + q2), math.cos(q1 + q2)]
        )
        links = 0.5 * (p.m1 * v1 @ v1 + p.i1 * w1**2 + p.m2 * v2 @ v2 + p.i2 * w12**2)
        assert kinetic_energy(p, q2, w1, w2) == pytest.approx(links, rel=1e-12, abs=1e-14)
        dq = np.array([w1, w2])
        assert 0.5 * dq @ mass_matrix(p, q2) @ dq == pytest.approx(links, rel=1e-12, abs=1e-14)


def test_gravity_is_gradient_of_potential_energy() -> None:
    d = 1e-6
    for q1, q2, _, _ in random_states(50):
        g1, g2 = gravity(ARM, q1, q2)
        dv1 = (potential_energy(ARM, q1 + d, q2) - potential_energy(ARM, q1 - d, q2)) / (2 * d)
        dv2 = (potential_energy(ARM, q1, q2 + d) - potential_energy(ARM, q1, q2 - d)) / (2 * d)
        assert g1 == pytest.approx(dv1, abs=1e-8)
        assert g2 == pytest.approx(dv2, abs=1e-8)


# --------------------------------------------------------------------------- Property 2


def mass_matrix_rate(p: TwoLinkParams, q2: float, dq2: float) -> np.ndarray:
    """dM/dt = (dM/dq2) dq2 by central differences of the closed form (M depends on q2 only)."""
    d = 1e-6
    return (mass_matrix(p, q2 + d) - mass_matrix(p, q2 - d)) / (2 * d) * dq2


def test_textbook_coriolis_makes_mdot_minus_2c_skew_symmetric() -> None:
    for q1, q2, w1, w2 in random_states(200):
        n = mass_matrix_rate(ARM, q2, w2) - 2.0 * coriolis_matrix(ARM, q2, w1, w2, "textbook")
        assert np.abs(n + n.T).max() < 1e-8, (q1, q2, w1, w2, n)
        # hence dq^T (Mdot - 2C) dq = 0: the Coriolis forces do no work
        dq = np.array([w1, w2])
        assert abs(dq @ n @ dq) < 1e-8


def test_paper_coriolis_matrix_is_not_skew_symmetric() -> None:
    # The B printed under eq (43) (factor 2, B21 = -2h dq1) breaks Property 2, which the
    # Lyapunov proofs (eqs 14, 31) use: this is why the plant and the controllers default to
    # the textbook matrix.
    worst = 0.0
    for _, q2, w1, w2 in random_states(200):
        n = mass_matrix_rate(ARM, q2, w2) - 2.0 * coriolis_matrix(ARM, q2, w1, w2, "paper")
        worst = max(worst, float(np.abs(n + n.T).max()))
    assert worst > 0.1
    # a concrete state: q2 = pi/2, dq = (1, 0), h = m2 l1 r2: the textbook C12 = -h, C21 = +h
    # give N = [[0, 2h], [-2h, 0]]; the printed B12 = B21 = -2h give N = [[0, 4h], [4h, 0]]
    n = mass_matrix_rate(ARM, math.pi / 2, 0.0) - 2.0 * coriolis_matrix(
        ARM, math.pi / 2, 1.0, 0.0, "paper"
    )
    h = ARM.m2 * ARM.l1 * ARM.r2
    assert (n + n.T)[1, 0] == pytest.approx(8.0 * h, rel=1e-9)


def test_unknown_coriolis_variant_is_rejected() -> None:
    with pytest.raises(ValueError, match="coriolis variant"):
        coriolis(ARM, 0.1, 0.2, 0.3, "christoffel")


# --------------------------------------------------------------------------- energy


def total_energy(x: tuple[float, float, float, float]) -> float:
    return kinetic_energy(ARM, x[1], x[2], x[3]) + potential_energy(ARM, x[0], x[1])


ENERGY_STATES = [(0.3, 0.3, 0.0, 0.0), (0.5, 1.0, 2.0, -3.0), (-1.0, 2.0, 5.0, 5.0)]
ENERGY_TOLERANCE_J = 1e-9
"""Measured max |E(t) - E(0)| over 2 s at h = 1e-3 with RK4: 5e-13 J, 6e-13 J and 1.0e-11 J
for the three states (E0 = 1.4, 3.8 and 15 J); the tolerance leaves a margin of 100."""


@pytest.mark.parametrize("x0", ENERGY_STATES)
def test_unforced_frictionless_arm_conserves_energy(x0: tuple[float, float, float, float]) -> None:
    # Gravity is part of the model, so tau = 0 is the unforced arm: E = T + V is a constant.
    plant = Plant(uncertainty_scale=0.0, fault=None)
    h = 1e-3
    x = x0
    e0 = total_energy(x)
    drift = 0.0
    for k in range(round(2.0 / h)):
        x = plant.rk4_step(k * h, x, 0.0, 0.0, h)
        drift = max(drift, abs(total_energy(x) - e0))
    assert drift < ENERGY_TOLERANCE_J
    # the run did move: the arm swings through a good part of its range
    assert abs(x[0] - x0[0]) + abs(x[1] - x0[1]) > 0.1


def test_paper_coriolis_variant_does_not_conserve_energy() -> None:
    # Same run with eq (43)'s B: the "Coriolis" forces do work, E drifts by whole percent.
    plant = Plant(coriolis_variant="paper", uncertainty_scale=0.0, fault=None)
    h = 1e-3
    x = ENERGY_STATES[1]
    e0 = total_energy(x)
    drift = 0.0
    for k in range(round(2.0 / h)):
        x = plant.rk4_step(k * h, x, 0.0, 0.0, h)
        drift = max(drift, abs(total_energy(x) - e0))
    assert drift > 1e-2 * e0


# --------------------------------------------------------------------------- plant


def test_plant_acceleration_satisfies_eq_7() -> None:
    # M qdd + C dq + G + phi = tau + f at random states, inputs and times around the fault.
    plant = Plant(fault=ActuatorFault())
    rng = np.random.default_rng(RNG_SEED)
    for q1, q2, w1, w2 in random_states(100):
        t = float(rng.uniform(0.0, 3.0))
        tau = rng.uniform(-20.0, 20.0, 2)
        a = np.array(plant.acceleration(t, q1, q2, w1, w2, *tau))
        lhs = (
            mass_matrix(ARM, q2) @ a
            + coriolis_matrix(ARM, q2, w1, w2, "textbook") @ [w1, w2]
            + gravity(ARM, q1, q2)
            + lumped_uncertainty(q1, q2, w1, w2)
        )
        rhs = tau + np.array(plant.fault.torque(t, q1, q2, w1, w2))
        assert np.allclose(lhs, rhs, rtol=0, atol=1e-10)


def test_plant_saturates_torque_per_joint() -> None:
    plant = Plant(torque_limit_nm=(10.0, 2.0))
    assert plant.applied_torque(25.0, -7.0) == (10.0, -2.0)
    assert plant.applied_torque(-3.0, 1.5) == (-3.0, 1.5)
    # rk4_step applies the saturated torque: commanding 25 N m equals commanding 10 N m
    x = (0.2, 0.4, 0.0, 0.0)
    assert plant.rk4_step(0.0, x, 25.0, -7.0, 1e-3) == plant.rk4_step(0.0, x, 10.0, -2.0, 1e-3)


def test_lumped_uncertainty_is_section_5_1_and_scales_linearly() -> None:
    q1, q2, w1, w2 = 0.3, -0.7, 1.2, -2.5
    phi1 = 0.5 * w1 + math.sin(3 * q1) + 0.5 * math.sin(w1)
    phi2 = 1.3 * w2 - 1.8 * math.sin(2 * q2) + 1.1 * math.sin(w2)
    assert lumped_uncertainty(q1, q2, w1, w2) == pytest.approx((phi1, phi2), rel=1e-15)
    assert lumped_uncertainty(q1, q2, w1, w2, 0.25) == pytest.approx(
        (0.25 * phi1, 0.25 * phi2), rel=1e-15
    )
    assert lumped_uncertainty(q1, q2, w1, w2, 0.0) == (0.0, 0.0)


# --------------------------------------------------------------------------- faults


def test_fault_profile_is_zero_before_onset_and_exponential_after() -> None:
    onset, sigma = 1.5, 10.0
    for t in np.linspace(0.0, onset, 50, endpoint=False):
        assert fault_profile(float(t), onset, sigma) == 0.0
    assert fault_profile(math.nextafter(onset, 0.0), onset, sigma) == 0.0
    assert fault_profile(onset, onset, sigma) == 0.0
    for t in np.linspace(onset, 3.0, 50):
        expected = 1.0 - math.exp(-sigma * (t - onset))
        assert fault_profile(float(t), onset, sigma) == pytest.approx(expected, rel=1e-14, abs=0)
    assert fault_profile(onset + 0.1, onset, sigma) == pytest.approx(1.0 - math.exp(-1.0))
    assert fault_profile(100.0, onset, sigma) == pytest.approx(1.0, abs=1e-15)


def test_fault_function_is_section_5_1() -> None:
    # 30 sin(q1 q2) + 4 cos(dq1 dq2) + 15 cos(dq1 dq2)
    q1, q2, w1, w2 = 0.8, -1.1, 0.7, 2.0
    expected = 30 * math.sin(q1 * q2) + 4 * math.cos(w1 * w2) + 15 * math.cos(w1 * w2)
    assert fault_vector(q1, q2, w1, w2) == pytest.approx(expected, rel=1e-14)


def test_default_fault_acts_on_joint_1_only() -> None:
    fault = ActuatorFault()
    assert fault.magnitude_scale == (1.0, 0.0)
    for q1, q2, w1, w2 in random_states(50):
        assert fault.torque(1.0, q1, q2, w1, w2) == (0.0, 0.0)  # before T_f = 1.5 s
        f1, f2 = fault.torque(2.0, q1, q2, w1, w2)
        gamma = 1.0 - math.exp(-10.0 * 0.5)
        assert f1 == pytest.approx(gamma * fault_vector(q1, q2, w1, w2), rel=1e-14, abs=1e-14)
        assert f2 == 0.0
    # a joint-2 fault with its own onset and rate
    other = ActuatorFault(
        onset_time_s=(9.0, 0.5), evolution_rate_per_s=(1.0, 2.0), magnitude_scale=(0.0, -0.5)
    )
    f1, f2 = other.torque(1.0, 0.4, 0.6, 0.0, 0.0)
    assert f1 == 0.0
    assert f2 == pytest.approx(-0.5 * (1 - math.exp(-1.0)) * fault_vector(0.4, 0.6, 0, 0))


# --------------------------------------------------------------------------- kinematics


def test_jacobian_matches_finite_differences_of_forward_kinematics() -> None:
    d = 1e-6
    for q1, q2, _, _ in random_states(100):
        jac = np.array(jacobian(ARM, q1, q2)).reshape(2, 2)
        col1 = (
            np.array(forward_kinematics(ARM, q1 + d, q2))
            - np.array(forward_kinematics(ARM, q1 - d, q2))
        ) / (2 * d)
        col2 = (
            np.array(forward_kinematics(ARM, q1, q2 + d))
            - np.array(forward_kinematics(ARM, q1, q2 - d))
        ) / (2 * d)
        assert np.allclose(jac, np.column_stack([col1, col2]), rtol=0, atol=1e-9)


def test_jacobian_dot_matches_finite_differences_along_dq() -> None:
    d = 1e-6
    for q1, q2, w1, w2 in random_states(100):
        jd = np.array(jacobian_dot(ARM, q1, q2, w1, w2))
        fd = (
            np.array(jacobian(ARM, q1 + d * w1, q2 + d * w2))
            - np.array(jacobian(ARM, q1 - d * w1, q2 - d * w2))
        ) / (2 * d)
        assert np.allclose(jd, fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("elbow", [1, -1])
def test_inverse_kinematics_inverts_forward_kinematics_on_each_branch(elbow: int) -> None:
    rng = np.random.default_rng(RNG_SEED + elbow)
    for _ in range(200):
        q1 = float(rng.uniform(-math.pi, math.pi))
        q2 = elbow * float(rng.uniform(0.01, math.pi - 0.01))  # elbow +1: q2 > 0
        x, y = forward_kinematics(ARM, q1, q2)
        r1, r2 = inverse_kinematics(ARM, x, y, elbow)
        assert abs(wrap(r1 - q1)) < 1e-9
        assert r2 == pytest.approx(q2, abs=1e-9)
        assert forward_kinematics(ARM, r1, r2) == pytest.approx((x, y), abs=1e-12)


def test_inverse_kinematics_on_the_other_branch_reaches_the_same_point() -> None:
    x, y = forward_kinematics(ARM, 0.4, 1.2)
    q1, q2 = inverse_kinematics(ARM, x, y, -1)
    assert q2 == pytest.approx(-1.2, abs=1e-12)
    assert forward_kinematics(ARM, q1, q2) == pytest.approx((x, y), abs=1e-12)


def test_inverse_kinematics_rejects_points_outside_the_annulus() -> None:
    with pytest.raises(UnreachableError, match=r"\(0\.41, 0\.05\)"):
        inverse_kinematics(ARM, 0.41, 0.05)
    # an arm with unequal links has a hole: the inner radius |l1 - l2| = 0.2 m
    arm = TwoLinkParams(l1=0.3, l2=0.1)
    assert arm.reach_m == pytest.approx((0.2, 0.4))
    with pytest.raises(UnreachableError, match=r"\(0\.05, -0\.1\)") as info:
        inverse_kinematics(arm, 0.05, -0.1)
    assert isinstance(info.value, ValueError)
    assert "annulus" in str(info.value)
    # the rim itself is reachable (fully stretched arm)
    assert inverse_kinematics(ARM, 0.4, 0.0) == pytest.approx((0.0, 0.0), abs=1e-7)
    with pytest.raises(ValueError, match="elbow"):
        inverse_kinematics(ARM, 0.2, 0.1, elbow=0)


# --------------------------------------------------------------------------- Pinocchio


def test_dynamics_match_pinocchio(pin_arm: tuple[Any, Any, Any, int]) -> None:
    pin, model, data, tip = pin_arm
    plant = Plant(uncertainty_scale=0.0, fault=None)
    rng = np.random.default_rng(RNG_SEED)
    for q1, q2, w1, w2 in random_states(200):
        q = np.array([q1, q2])
        v = np.array([w1, w2])
        a = rng.uniform(-10.0, 10.0, 2)
        m = mass_matrix(ARM, q2)
        c = coriolis_matrix(ARM, q2, w1, w2, "textbook")
        g = np.array(gravity(ARM, q1, q2))
        m_pin = pin.crba(model, data, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T  # crba fills the upper triangle
        assert np.allclose(m, m_pin, rtol=0, atol=1e-10)
        assert np.allclose(g, pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=1e-10)
        assert np.allclose(c @ v + g, pin.nonLinearEffects(model, data, q, v), rtol=0, atol=1e-10)
        assert np.allclose(m @ a + c @ v + g, pin.rnea(model, data, q, v, a), rtol=0, atol=1e-10)
        # Pinocchio's Coriolis matrix is the Christoffel one, i.e. our textbook matrix
        assert np.allclose(c, pin.computeCoriolisMatrix(model, data, q, v), rtol=0, atol=1e-10)
        # forward dynamics of the nominal plant against ABA
        tau = rng.uniform(-20.0, 20.0, 2)
        acc = plant.acceleration(0.0, q1, q2, w1, w2, *tau)
        assert np.allclose(acc, pin.aba(model, data, q, v, tau), rtol=0, atol=1e-9)
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(
            forward_kinematics(ARM, q1, q2), data.oMf[tip].translation[:2], rtol=0, atol=1e-12
        )
