"""``contour-sim ccc-study``, the map of where CCC helps (contour_control/ccc_study.py), and
the shipped scenario in which it does (config/ccc_slow_joint2.yaml):

* the shipped file's claim: CCC cuts ANTSMC's steady RMS contour error by 2x or more, and
  the file is the study's "rounded rectangle, joint 2 4x slower" scenario with the designed
  gains, figures and all;
* a cell of the map equals an independent single run (``run_many``) of its configuration;
* each factor changes what it says it changes, and nothing else it should not;
* the command line: tables, JSON, the map's PNG; exit status 2 on bad arguments and files.
"""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from contour_control import ccc_study
from contour_control.ccc_design import design_gains
from contour_control.ccc_study import (
    RECTANGLE_PATH,
    SETTINGS,
    Scenario,
    at_path_start,
    ccc_config,
    joint_bandwidth_rad_s,
    on_path,
    run_study,
    scenario_config,
    slow_joint2,
    with_payload,
    without_fault,
)
from contour_control.cli import main
from contour_control.control.factory import JOINT_CONTROLLERS
from contour_control.model.two_link import forward_kinematics
from contour_control.params import load_config
from contour_control.reference import LINE
from contour_control.runs import run_many, trajectory_for

ROOT = Path(__file__).resolve().parent.parent
KHZ = ROOT / "config" / "simulation_1khz.yaml"
RECTANGLE = ROOT / "config" / "rounded_rectangle.yaml"
SHIPPED = ROOT / "config" / "ccc_slow_joint2.yaml"
SHIPPED_SCENARIO = Scenario(path="rectangle", slow_factor=4.0)
BY_LABEL = {s.label: s for s in SETTINGS}
DESIGNED_TORQUE = BY_LABEL["torque"]


@pytest.fixture(scope="module")
def khz():
    return load_config(KHZ)


def values(group: object) -> list:
    """Every field of a parameter group, tuples flattened."""
    out: list = []
    for f in fields(group):
        v = getattr(group, f.name)
        out += list(v) if isinstance(v, tuple) else [v]
    return out


def steady(config, profile: str, controller: str) -> float:
    (run,) = run_many(config, [profile], [controller])
    return run.metrics.steady_rms_contour_error_m


def test_the_shipped_file_halves_antsmcs_steady_contour_error() -> None:
    config = load_config(SHIPPED)
    without = steady(config, "parabolic", "antsmc")
    with_ccc = steady(config, "parabolic", "ccc_antsmc")
    assert with_ccc / without < 0.5


def test_the_shipped_file_is_the_studys_scenario_with_its_designed_gains(khz) -> None:
    shipped = load_config(SHIPPED)
    study, profile = scenario_config(khz, SHIPPED_SCENARIO)
    assert profile == "parabolic"
    for group in ("pid", "surface", "switching", "ntsmc", "antsmc"):
        ours, theirs = getattr(shipped.controller, group), getattr(study.controller, group)
        a, b = values(ours), values(theirs)
        assert [v for v in a if isinstance(v, str)] == [v for v in b if isinstance(v, str)]
        assert [v for v in a if not isinstance(v, str)] == pytest.approx(
            [v for v in b if not isinstance(v, str)], rel=1e-2), group
    assert shipped.planner.path == study.planner.path
    design = design_gains(study, path="parabolic", law="antsmc")
    ccc = shipped.controller.ccc
    assert (ccc.form, ccc.sign) == ("torque", "negative_feedback")
    assert (ccc.kp, ccc.kd, ccc.force_limit_n) == pytest.approx(
        (design.kp, design.kd, design.force_limit_n), rel=1e-2)
    # and the study's cell measures what the file gives (gains rounded to 3-4 digits)
    cell = run_study(khz, [SHIPPED_SCENARIO], ["antsmc"], [DESIGNED_TORQUE]).cells[0]
    assert cell.with_m == pytest.approx(steady(shipped, "parabolic", "ccc_antsmc"), rel=0.05)
    assert cell.without_m == pytest.approx(steady(shipped, "parabolic", "antsmc"), rel=0.05)


@pytest.mark.parametrize("law", ["pid", "antsmc"])
def test_a_cell_equals_a_single_run_of_its_configuration(khz, law: str) -> None:
    scenario = Scenario(path="line", slow_factor=2.0, payload=0.5)
    setting = BY_LABEL["reference"]  # designed, reference form
    (cell,) = run_study(khz, [scenario], [law], [setting]).cells
    config, profile = scenario_config(khz, scenario)
    designed = ccc_config(config, setting, design_gains(config, path=profile, law=law))
    assert designed.controller.ccc.form == "reference"
    assert cell.without_m == pytest.approx(steady(config, profile, law), rel=1e-9)
    assert cell.with_m == pytest.approx(steady(designed, profile, f"ccc_{law}"), rel=1e-9)


@pytest.mark.parametrize("law", JOINT_CONTROLLERS)
def test_a_slower_joint_2_has_its_poles_divided_and_joint_1_unchanged(khz, law: str) -> None:
    fast = joint_bandwidth_rad_s(khz, law, "parabolic")
    slowed = replace(khz, controller=slow_joint2(khz.controller, 4.0))
    slow = joint_bandwidth_rad_s(slowed, law, "parabolic")
    assert slow[0] == pytest.approx(fast[0], rel=1e-12)
    assert slow[1] == pytest.approx(fast[1] / 4.0, rel=1e-6)


def test_a_slower_joint_2_follows_a_step_more_slowly_in_simulation(khz) -> None:
    config = at_path_start(*on_path(khz, "line"))
    slowed = replace(config, controller=slow_joint2(config.controller, 4.0))
    (fast,), (slow,) = (run_many(c, ["parabolic"], ["pid"]) for c in (config, slowed))
    e1 = [r.metrics.steady_rms_joint_error_rad[0] for r in (fast, slow)]
    e2 = [r.metrics.steady_rms_joint_error_rad[1] for r in (fast, slow)]
    assert e2[1] > 4.0 * e2[0]  # joint 2 lags more ...
    assert e1[1] == pytest.approx(e1[0], rel=0.5)  # ... joint 1 about as before


def test_the_payload_changes_the_plant_but_not_the_controllers_model(khz) -> None:
    heavy = with_payload(khz, 1.0)
    assert heavy.control_model.m2 == pytest.approx(khz.control_model.m2, rel=1e-12)
    assert heavy.control_model.i2 == pytest.approx(khz.control_model.i2, rel=1e-12)
    assert heavy.arm.params.m2 == pytest.approx(2.0 * khz.arm.params.m2)
    assert heavy.arm.params.i2 == pytest.approx(2.0 * khz.arm.params.i2)
    assert heavy.arm.params.m1 == khz.arm.params.m1
    assert not np.allclose(heavy.build_plant().vector, khz.build_plant().vector)
    # a controller's gains and its design see no difference
    assert design_gains(heavy, "parabolic", law="pid").kp == pytest.approx(
        design_gains(khz, "parabolic", law="pid").kp, rel=1e-9)


def test_the_fault_is_switched_off_and_only_the_fault(khz) -> None:
    quiet = without_fault(khz)
    state = (2.0, 0.5, 0.3, 0.7, -0.2)
    assert khz.plant.fault.torque(*state)[0] != 0.0
    assert quiet.plant.fault.torque(*state) == (0.0, 0.0)
    assert replace(quiet, bridge=khz.bridge) == khz


def test_the_study_paths_are_the_line_and_the_files_rectangle(khz) -> None:
    assert RECTANGLE_PATH == load_config(RECTANGLE).planner.path
    config, profile = on_path(khz, "line")
    trajectory = trajectory_for(config, profile)
    samples = [trajectory.sample(t) for t in np.linspace(0.0, trajectory.duration_s, 50)]
    assert {s.kind for s in samples} == {LINE}
    assert (samples[0].x, samples[0].y) == pytest.approx((0.3, 0.1))
    assert (samples[-1].x, samples[-1].y) == pytest.approx((0.1, 0.3))
    assert trajectory.duration_s <= khz.simulation.duration_s


@pytest.mark.parametrize("path", ["raw", "line", "rectangle"])
def test_the_arm_starts_at_rest_on_the_path_unless_told(khz, path: str) -> None:
    config, profile = scenario_config(khz, Scenario(path=path))
    start = trajectory_for(config, profile).sample(0.0)
    q = config.simulation.initial_q_rad
    assert forward_kinematics(config.arm.params, *q) == pytest.approx((start.x, start.y))
    assert config.simulation.initial_dq_rad_s == (0.0, 0.0)
    own, _ = scenario_config(khz, Scenario(path="raw", file_start=True))
    assert own.simulation == khz.simulation


def test_the_file_setting_keeps_the_files_ccc_and_designed_settings_replace_it(khz) -> None:
    design = design_gains(khz, "parabolic", law="antsmc")
    assert ccc_config(khz, BY_LABEL["file"], design) == khz
    paper = ccc_config(khz, BY_LABEL["paper SI"], design).controller.ccc
    assert (paper.kp, paper.kd, paper.form) == (5000.0, 1000.0, "torque")
    tenth = next(s for s in SETTINGS if s.multiple == 0.1)
    ccc = ccc_config(khz, tenth, design).controller.ccc
    assert (ccc.kp, ccc.kd) == pytest.approx((0.1 * design.kp, 0.1 * design.kd))
    assert ccc.form == tenth.form
    assert ccc.force_limit_n == pytest.approx(design.force_limit_n)


SMALL = (Scenario(path="line"), Scenario(path="line", slow_factor=4.0))


def test_the_command_prints_the_map_and_writes_its_plot(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.setattr(ccc_study, "SCENARIOS", SMALL)
    assert main(["ccc-study", "--config", str(KHZ), "--workers", "1",
                 "--plots", str(tmp_path)]) == 0
    out = capsys.readouterr()
    assert "without [m]" in out.out and "w1, w2 [rad/s]" in out.out
    for scenario in SMALL:
        assert scenario.label in out.out
    assert (tmp_path / "ccc_map.png").stat().st_size > 10_000
    assert main(["ccc-study", "--config", str(KHZ), "--workers", "1", "--json"]) == 0
    cells = json.loads(capsys.readouterr().out)["cells"]
    assert len(cells) == len(SMALL) * len(JOINT_CONTROLLERS) * len(SETTINGS)
    for c in cells:
        ratio = c["steady_rms_contour_error_with_m"] / c["steady_rms_contour_error_without_m"]
        assert math.isclose(c["ratio"], ratio, rel_tol=1e-12)


@pytest.mark.parametrize("argv", [
    ["--config", "missing.yaml"], ["--config", str(KHZ), "--workers", "0"], ["--workers", "2"],
    ["--config", str(KHZ), "--path", "raw"]])
def test_bad_arguments_and_files_exit_2(argv: list[str], capsys) -> None:
    try:
        status = main(["ccc-study", *argv])
    except SystemExit as exc:  # argparse
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err


def test_an_unwritable_plot_directory_exits_2(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.setattr(ccc_study, "SCENARIOS", SMALL[:1])
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["ccc-study", "--config", str(KHZ), "--workers", "1",
                 "--plots", str(blocker / "plots")]) == 2
    assert "cannot write" in capsys.readouterr().err
