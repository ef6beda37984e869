"""Every class of parameter-file mistake stops with an error naming the file and the key."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from contour_control.params import ConfigError, load_config

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted((REPO / "config").glob("*.yaml"))
BASE = yaml.safe_load((REPO / "config" / "simulation.yaml").read_text())


def _write(tmp_path: Path, data: dict) -> Path:
    target = tmp_path / "bad.yaml"
    target.write_text(yaml.safe_dump(data))
    return target


def _with(node: str, dotted: str, value: object) -> dict:
    data = copy.deepcopy(BASE)
    section = data[node]["ros__parameters"]
    *parents, leaf = dotted.split(".")
    for p in parents:
        section = section[p]
    if value is _DELETE:
        del section[leaf]
    else:
        section[leaf] = value
    return data


_DELETE = object()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_file_loads(path: Path) -> None:
    config = load_config(path)
    assert config.arm.joint_names == ("joint1", "joint2")


def test_simulation_file_holds_the_papers_section_5_1_gains() -> None:
    c = load_config(REPO / "config" / "simulation.yaml").controller
    assert c.pid.kp == (4500.0, 4500.0) and c.pid.ki == (150.0, 150.0)
    assert c.pid.kd == (650.0, 650.0)
    s = c.antsmc.surface
    assert (s.c1, s.c2, s.eta, s.alpha, s.beta) == ((10, 10), (10, 13.5), (0.5, 0.5), 3, 5)
    assert c.antsmc.upsilon == (50.0, 165.0) and c.antsmc.xi == 10.0
    assert (c.ccc.kp, c.ccc.kd) == (500.0, 100.0)


def test_experiment_file_holds_the_papers_section_5_2_gains() -> None:
    c = load_config(REPO / "config" / "experiment.yaml").controller
    assert c.pid.kp == (3.5, 0.8) and c.pid.ki == (0.09, 0.012) and c.pid.kd == (0.15, 0.1)
    s = c.antsmc.surface
    assert (s.c1, s.c2) == ((12.05, 12.02), (0.5, 5.5))
    assert c.antsmc.upsilon == (40.5, 42.2) and c.antsmc.xi == 5.0
    assert (c.ccc.kp, c.ccc.kd) == (0.5, 0.02)


def test_gain_scale_multiplies_every_torque_producing_gain(tmp_path: Path) -> None:
    data = _with("controller_node", "controller.gain_scale_nm_per_unit", 2.0)
    scaled = load_config(_write(tmp_path, data)).controller
    base = load_config(REPO / "config" / "simulation.yaml").controller
    assert scaled.pid.kp == tuple(2 * v for v in base.pid.kp)
    assert scaled.antsmc.upsilon == tuple(2 * v for v in base.antsmc.upsilon)
    assert scaled.ccc.kp == 2 * base.ccc.kp and scaled.antsmc.xi == 2 * base.antsmc.xi
    # the surface shape is not a torque gain
    assert scaled.antsmc.surface == base.antsmc.surface


@pytest.mark.parametrize(
    ("node", "key", "value", "expected_key", "words"),
    [
        ("controller_node", "pid.kp", [1.0, 2.0, 3.0], "pid.kp", "expected 2 values"),
        ("controller_node", "pid.kd", [-1.0, 2.0], "pid.kd[0]", ">= 0"),
        ("controller_node", "surface.alpha", 4, "surface.alpha", "odd"),
        ("controller_node", "surface.beta", 2, "surface.beta", "odd"),
        ("controller_node", "surface.c1", "ten", "surface.c1", "list of 2 numbers"),
        ("controller_node", "switching.upsilon", [50.0, "x"], "switching.upsilon[1]", "number"),
        ("controller_node", "antsmc.xi", _DELETE, "antsmc.xi", "missing"),
        ("controller_node", "antsmc.adaptive_law", "magic", "antsmc.adaptive_law", "one of"),
        ("controller_node", "controller.type", "lqr", "controller.type", "one of"),
        ("controller_node", "ccc.kp", float("nan"), "ccc.kp", "finite"),
        ("controller_node", "surface.c2", [10.0, 0.0], "surface.c2[1]", "> 0"),
        ("controller_node", "antsmc.xii", 3.0, "antsmc.xii", "unknown"),
        ("bridge_node", "fault.evolution_rate_per_s", [10.0], "fault.evolution_rate_per_s",
         "expected 2"),
        ("bridge_node", "plant.coriolis", "weird", "plant.coriolis", "one of"),
        ("bridge_node", "plant.torque_saturation", "yes", "plant.torque_saturation", "true or"),
        ("contour_sim", "simulation.integration_step_s", 3e-4, "simulation.integration_step_s",
         "whole number"),
        ("contour_sim", "simulation.log_period_s", 1.234e-3, "simulation.log_period_s",
         "whole multiple"),
        ("contour_sim", "simulation.mode", "analog", "simulation.mode", "one of"),
        ("contour_sim", "simulation.command_delay_s", 1.5e-5, "simulation.command_delay_s",
         "whole multiple of integration_step_s"),
        ("contour_sim", "simulation.command_delay_s", 1e-4, "simulation.command_delay_s",
         "must be 0 in continuous mode"),
        ("contour_sim", "simulation.command_delay_s", -1e-4, "simulation.command_delay_s",
         ">= 0"),
        ("/**", "arm.masses_kg", [1.0, 0.0], "arm.masses_kg[1]", "> 0"),
        ("/**", "arm.joint_names", ["joint1"], "arm.joint_names", "2 non-empty names"),
    ],
)
def test_bad_value_names_file_and_key(
    tmp_path: Path, node: str, key: str, value: object, expected_key: str, words: str
) -> None:
    target = _write(tmp_path, _with(node, key, value))
    with pytest.raises(ConfigError) as info:
        load_config(target)
    assert info.value.key == expected_key
    assert str(target) in str(info.value)
    assert words in str(info.value)


def test_missing_node_section(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    del data["controller_node"]
    with pytest.raises(ConfigError, match="controller_node: missing node section"):
        load_config(_write(tmp_path, data))


def test_unknown_node_section(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["controler_node"] = data["controller_node"]
    with pytest.raises(ConfigError, match="controler_node: unknown node section"):
        load_config(_write(tmp_path, data))


def test_invalid_yaml(tmp_path: Path) -> None:
    target = tmp_path / "broken.yaml"
    target.write_text("controller_node:\n  ros__parameters: [unclosed\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config(target)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize("saturation", [True, False])
def test_plant_torque_limit_applies_only_with_saturation(tmp_path: Path, saturation: bool) -> None:
    data = _with("bridge_node", "plant.torque_saturation", saturation)
    config = load_config(_write(tmp_path, data))
    limit = config.plant.torque_limit_nm if saturation else (float("inf"), float("inf"))
    assert config.plant.effective_torque_limit_nm == limit
    assert config.plant.build(config.arm.params).torque_limit_nm == limit
