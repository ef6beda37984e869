"""The CCC gain design rule (``contour_control.ccc_design``, docs/model.md section 5.2),
checked against oracles it does not share code with:

* the effective inertia along the path normal against Pinocchio's forward dynamics and
  frame Jacobian (a force along n, applied as the torque J^T F, accelerates the tip along n
  by F / m_n);
* the sampled loop's spectral radius against the Jury conditions (delay-free, one degree of
  freedom) and against a step-by-step integration of the sampled loop with a delay;
* the linear stability bound against the nonlinear closed loop: the arm at a set point, a
  small contour error to start from, gains at 0.8 and 1.25 times the bound;
* the shipped 1 kHz file carries the gains the command designs for it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support import ARM, SetPoint, khz_config, sim_config

from contour_control.ccc_design import (
    GAIN_MARGIN,
    LoopTiming,
    design_gains,
    largest_stable,
    main,
    path_loops,
    reference_form_stable,
    sampled_radius,
    torque_form_stable,
)
from contour_control.control import make_controller
from contour_control.model import Plant, inverse_kinematics
from contour_control.params import load_config
from contour_control.reference import as_row
from contour_control.simulation import simulate

SIM_1KHZ = Path(__file__).resolve().parents[1] / "config" / "simulation_1khz.yaml"
SET_POINT = (0.3, 1.2)
THETA = 0.7
PERIOD_S = 1e-3
DAMPING = 0.7


def test_effective_inertia_is_the_mobility_along_the_normal(pin_arm: tuple) -> None:
    pin, model, data, tip = pin_arm
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform([-1.0, 0.3], [1.0, 2.5])
        theta = rng.uniform(-math.pi, math.pi)
        ref = SetPoint((float(q[0]), float(q[1])), theta_rad=theta)
        loops = path_loops(np.array([as_row(ref.sample(0.0))]), ARM, khz_config(), "pid")
        n = np.array([-math.sin(theta), math.cos(theta)])
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        jac = pin.getFrameJacobian(model, data, tip, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:2]
        force = 3.0  # [N] along n
        v = np.zeros(2)
        qdd = (pin.aba(model, data, q, v, jac.T @ (force * n))
               - pin.aba(model, data, q, v, np.zeros(2)))  # the force's share (at rest)
        assert float(n @ jac @ qdd) == pytest.approx(force / loops.inertia_kg[0], rel=1e-9)


@pytest.mark.parametrize("q", np.linspace(0.05, 2.5, 9))
def test_sampled_radius_without_delay_follows_the_jury_conditions(q: float) -> None:
    # e'' = -a_d e' - a_k e sampled with zero-order hold: stable iff 0 < p < 2 q and q < 2
    # with q = a_d T and p = a_k T^2 (docs/model.md section 5.2)
    for p in np.linspace(0.02, 6.0, 40):
        if abs(p - 2 * q) < 1e-3 or abs(q - 2.0) < 1e-3:
            continue
        radius = sampled_radius(np.array([q / PERIOD_S]), np.array([p / PERIOD_S**2]),
                                PERIOD_S, 0.0)[0]
        assert (radius < 1.0) == (p < 2 * q and q < 2.0), (q, p, radius)


@pytest.mark.parametrize("delay_steps", [0.0, 0.4, 1.0, 1.7])
def test_sampled_radius_with_delay_is_the_growth_of_the_sampled_loop(delay_steps: float) -> None:
    a_d, a_k = 300.0, 4e4  # [1/s], [1/s^2]
    delay = delay_steps * PERIOD_S
    radius = sampled_radius(np.array([a_d]), np.array([a_k]), PERIOD_S, delay)[0]
    # the loop integrated exactly between the instants the applied command changes
    e, de, t = 1.0, 0.0, 0.0
    pending: list[tuple[float, float]] = []  # (time it applies, command)
    u = 0.0
    norms = []
    for k in range(600):
        pending.append((k * PERIOD_S + delay, -(a_d * de + a_k * e)))
        end = (k + 1) * PERIOD_S
        while True:
            due = [c for c in pending if c[0] <= t + 1e-15]
            for c in due:
                u = c[1]
                pending.remove(c)
            nxt = min([c[0] for c in pending if c[0] < end - 1e-15], default=end)
            h = nxt - t
            e, de, t = e + de * h + 0.5 * u * h * h, de + u * h, nxt
            if nxt >= end - 1e-15:
                break
        norms.append(math.hypot(e, de * PERIOD_S))
    growth = (max(norms[500:]) / max(norms[300:400])) ** (1.0 / 200.0)  # windows 200 apart
    assert growth == pytest.approx(radius, abs=5e-3)


def set_point_start(distance_m: float) -> tuple[SetPoint, tuple[float, float]]:
    """A set point on its line and a start ``distance_m`` off the line along the normal."""
    ref = SetPoint(SET_POINT, duration_s=10.0, theta_rad=THETA)
    r0 = ref.sample(0.0)
    q0 = inverse_kinematics(ARM, r0.x + distance_m * r0.cx, r0.y + distance_m * r0.cy, 1)
    return ref, (float(q0[0]), float(q0[1]))


def final_contour_error(law: str, **ccc: Any) -> float:
    """Largest |eps| [m] over the last 0.2 s of 1 s at the set point from 0.1 mm off the line,
    1 kHz gains, no uncertainty or fault, no force bound (inf if the run diverged)."""
    config = khz_config(f"ccc_{law}")
    config = replace(config, ccc=replace(config.ccc, force_limit_n=1e7, correction_limit_m=1.0,
                                         **ccc))
    ref, q0 = set_point_start(1e-4)
    result = simulate(Plant(uncertainty_scale=0.0, fault=None), make_controller(config, ARM),
                      ref, sim_config("sampled", 1.0, 1e-4, q0))
    return float(np.abs(result.contour_error[-200:]).max()) if result.stable else math.inf


@pytest.mark.parametrize("law", ["pid", "ntsmc", "antsmc"])
def test_the_linear_bound_is_the_closed_loop_bound(law: str) -> None:
    loops = path_loops(np.array([as_row(SetPoint(SET_POINT, theta_rad=THETA).sample(0.0))]),
                       ARM, khz_config(), law)
    m = float(loops.inertia_kg[0])
    timing = LoopTiming(False, PERIOD_S, 0.0)

    def gains(omega: float) -> dict[str, float]:
        return {"kp": m * omega**2, "kd": 2 * DAMPING * omega * m}

    omega = largest_stable(lambda w: torque_form_stable(loops, timing, *gains(w).values()),
                           1.0, 1e4)
    k = largest_stable(lambda x: reference_form_stable(loops, timing, x), 1e-6, 100.0)
    assert 100.0 < omega < 1e4 and 0.1 < k < 100.0  # bounds inside the searched spans
    for form, below, above in (("torque", gains(0.8 * omega), gains(1.25 * omega)),
                               ("reference", {"reference_gain": 0.8 * k},
                                {"reference_gain": 1.25 * k})):
        assert final_contour_error(law, form=form, **below) < 1e-5, form  # from 1e-4 m
        assert final_contour_error(law, form=form, **above) > 1e-4, form  # grew


def test_the_recommended_gains_keep_the_margin_and_the_file_carries_them() -> None:
    config = load_config(SIM_1KHZ)
    design = design_gains(config, path="parabolic")
    assert design.law == "antsmc" and design.joint_stable
    # Kp ~ omega^2, Kd ~ omega: twice the gains is between sqrt(2) and 2 times the bandwidth
    assert design.omega_bound / GAIN_MARGIN <= design.omega * (1 + 1e-6)
    assert design.omega < design.omega_bound / math.sqrt(GAIN_MARGIN)
    ccc = config.controller.ccc
    for name in ("kp", "kd", "force_limit_n", "reference_gain", "correction_limit_m"):
        assert getattr(ccc, name) == pytest.approx(getattr(design, name), rel=5e-3), name


def test_a_command_delay_lowers_the_bound() -> None:
    config = load_config(SIM_1KHZ)
    prompt = design_gains(config, path="parabolic")
    late = design_gains(config, path="parabolic", delay_s=1e-3)
    assert late.omega_bound < 0.8 * prompt.omega_bound
    assert late.reference_gain_bound < prompt.reference_gain_bound


def test_the_command_prints_the_gains_and_what_limits_them(capsys: pytest.CaptureFixture) -> None:
    assert main(["--config", str(SIM_1KHZ), "--path", "parabolic"]) == 0
    out = capsys.readouterr().out
    design = design_gains(load_config(SIM_1KHZ), path="parabolic")
    assert f"{design.kp:.4g}" in out and "limited by the sampling bound" in out
    assert "ccc: {kp: 1.25e+06" in out
    assert main(["--config", str(SIM_1KHZ), "--bandwidth", "100"]) == 0
    assert "limited by the requested bandwidth" in capsys.readouterr().out
    assert main(["--config", str(SIM_1KHZ), "--delay", "0.01"]) == 1  # joint loop unstable
    assert "no compensation gains can be recommended" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["--config", str(SIM_1KHZ), "--damping", "-1"])
    assert exit_info.value.code == 2
    assert "damping must be in (0, 10]" in capsys.readouterr().err
