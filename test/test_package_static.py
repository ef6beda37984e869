"""Static checks of the ROS 2 package metadata: package.xml, setup.py, setup.cfg, resource/.

These read the files as text/AST and need neither ROS nor an installed package.
"""

from __future__ import annotations

import ast
import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "contour_control"


def setup_call() -> ast.Call:
    """Return the ``setup(...)`` call node of setup.py."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            return node
    raise AssertionError("setup.py has no setup(...) call")


def setup_keyword(name: str) -> ast.expr:
    for keyword in setup_call().keywords:
        if keyword.arg == name:
            return keyword.value
    raise AssertionError(f"setup.py: setup() has no {name}=")


def console_scripts() -> dict[str, str]:
    """Console script name -> 'module:function' from setup.py."""
    entry_points = ast.literal_eval(setup_keyword("entry_points"))
    scripts = {}
    for line in entry_points["console_scripts"]:
        name, target = (part.strip() for part in line.split("="))
        scripts[name] = target
    return scripts


def package_xml() -> ET.Element:
    return ET.parse(REPO / "package.xml").getroot()


def test_package_xml_is_format_3_ament_python() -> None:
    root = package_xml()
    assert root.tag == "package"
    assert root.get("format") == "3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("export/build_type") == "ament_python"
    assert "ament_python" in [e.text for e in root.findall("buildtool_depend")]


def test_package_xml_declares_required_dependencies() -> None:
    exec_depends = {e.text for e in package_xml().findall("exec_depend")}
    required = {
        "rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs", "lifecycle_msgs",
        "rosgraph_msgs", "python3-numpy", "python3-yaml", "python3-matplotlib",
        "python3-can", "python3-serial", "canopen-pip",
    }
    assert required <= exec_depends, required - exec_depends
    assert "python3-pytest" in {e.text for e in package_xml().findall("test_depend")}


def test_version_agrees_everywhere() -> None:
    init = (REPO / "contour_control" / "__init__.py").read_text()
    init_version = next(
        ast.literal_eval(node.value)
        for node in ast.parse(init).body
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "__version__"
    )
    assert ast.literal_eval(setup_keyword("version")) == init_version
    assert package_xml().findtext("version") == init_version


def test_ament_resource_marker_and_data_files() -> None:
    assert (REPO / "resource" / PACKAGE).is_file()
    source = (REPO / "setup.py").read_text()
    assert "share/ament_index/resource_index/packages" in source
    assert 'f"resource/{PACKAGE}"' in source
    for pattern in ('"launch/*.launch.py"', '"config/*.yaml"', '["package.xml"]'):
        assert pattern in source, pattern


def test_setup_cfg_installs_scripts_where_ros2_run_looks() -> None:
    config = configparser.ConfigParser()
    config.read(REPO / "setup.cfg")
    assert config["develop"]["script_dir"] == f"$base/lib/{PACKAGE}"
    assert config["install"]["install_scripts"] == f"$base/lib/{PACKAGE}"


def test_console_scripts_of_the_team_spec() -> None:
    assert console_scripts() == {
        "contour-sim": "contour_control.cli:main",
        "contour-bridge-check": "hardware_bridge.check_cli:main",
        "planner_node": "contour_control.nodes.planner_node:main",
        "controller_node": "contour_control.nodes.controller_node:main",
        "bridge_node": "hardware_bridge.bridge_node:main",
        "composed_node": "contour_control.nodes.composed_node:main",
    }


# ---------------------------------------------------------------- imports and dependencies
IMPORT_TO_KEY = {
    "numpy": "python3-numpy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "can": "python3-can",
    "serial": "python3-serial",
    "canopen": "canopen-pip",
    "rclpy": "rclpy",
    "std_msgs": "std_msgs",
    "sensor_msgs": "sensor_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "lifecycle_msgs": "lifecycle_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "rcl_interfaces": "rcl_interfaces",
    "builtin_interfaces": "builtin_interfaces",
    "launch": "launch",
    "launch_ros": "launch_ros",
}
PIP_ONLY = {"cobs": "no rosdep key; pip install cobs (setup.py install_requires)"}
FIRST_PARTY = {"contour_control", "hardware_bridge"}


def _optional_imports(tree: ast.Module) -> set[str]:
    """Modules imported inside ``try: ... except ImportError`` somewhere in the file: optional
    extras, not dependencies (the file may import them again where they are needed)."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
            isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
            for h in node.handlers
        ):
            for stmt in node.body:
                for n in ast.walk(stmt):
                    if isinstance(n, ast.Import):
                        out.update(a.name.split(".")[0] for a in n.names)
                    elif isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
                        out.add(n.module.split(".")[0])
    return out


def _third_party_imports() -> dict[str, set[str]]:
    import sys

    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    found: dict[str, set[str]] = {}
    files = [*(REPO / "contour_control").rglob("*.py"), *(REPO / "hardware_bridge").rglob("*.py"),
             *(REPO / "launch").glob("*.py")]
    for path in files:
        tree = ast.parse(path.read_text())
        optional = _optional_imports(tree)
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top not in stdlib and top not in FIRST_PARTY and top not in optional:
                    found.setdefault(top, set()).add(str(path.relative_to(REPO)))
    return found


def test_every_third_party_import_has_an_exec_depend() -> None:
    exec_depends = {e.text for e in package_xml().findall("exec_depend")}
    for module, files in sorted(_third_party_imports().items()):
        if module in PIP_ONLY:
            assert module in (REPO / "package.xml").read_text()  # documented there
            continue
        assert module in IMPORT_TO_KEY, f"{module} (in {sorted(files)}) has no rosdep mapping"
        assert IMPORT_TO_KEY[module] in exec_depends, f"package.xml lacks {IMPORT_TO_KEY[module]}"


def test_runtime_imports_are_install_requires() -> None:
    requires = set(ast.literal_eval(setup_keyword("install_requires")))
    pip_names = {"numpy": "numpy", "yaml": "pyyaml", "matplotlib": "matplotlib",
                 "can": "python-can", "canopen": "canopen", "serial": "pyserial",
                 "cobs": "cobs"}
    for module in _third_party_imports():
        if module in pip_names:
            assert pip_names[module] in requires, module


def test_console_script_targets_exist() -> None:
    for name, target in console_scripts().items():
        module, func = target.split(":")
        path = REPO / (module.replace(".", "/") + ".py")
        assert path.is_file(), f"{name}: {path} missing"
        functions = {n.name for n in ast.parse(path.read_text()).body
                     if isinstance(n, ast.FunctionDef)}
        assert func in functions, f"{name}: {target} has no {func}()"


# ---------------------------------------------------------------- shipped parameter files
def _yaml_files() -> list[Path]:
    return sorted((REPO / "config").glob("*.yaml"))


def _type_ok(spec_type: str, value: object) -> bool:
    scalar = {
        "double": lambda v: isinstance(v, float),
        "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "bool": lambda v: isinstance(v, bool),
        "string": lambda v: isinstance(v, str),
    }
    if spec_type.endswith("_array"):
        inner = scalar[spec_type.removesuffix("_array")]
        return isinstance(value, list) and bool(value) and all(inner(v) for v in value)
    return scalar[spec_type](value)


def test_shipped_yaml_keys_are_declared_by_their_node_with_the_right_type() -> None:
    import yaml

    from contour_control.nodes.parameters import NODE_SCHEMAS, flatten

    checked = 0
    for path in _yaml_files():
        data = yaml.safe_load(path.read_text())
        shared = flatten(data.get("/**", {}).get("ros__parameters", {}))
        for node, schema in NODE_SCHEMAS.items():
            if node not in data:
                continue
            specs = {s.name: s for s in schema}
            values = {**shared, **flatten(data[node]["ros__parameters"])}
            for key, value in values.items():
                assert key in specs, f"{path.name}: {node} does not declare {key}"
                assert _type_ok(specs[key].type, value), (
                    f"{path.name}: {node}.{key} = {value!r} is not a {specs[key].type} "
                    "(rclpy rejects it; write 1.0, not 1, for doubles)")
                checked += 1
            for spec in schema:
                if spec.default is None and not spec.optional:
                    assert spec.name in values, f"{path.name}: {node} needs {spec.name}"
    assert checked > 0 or not _yaml_files()


def test_node_schemas_cover_the_loaders() -> None:
    """Vice versa: what the nodes declare is what the owners' loaders accept."""
    import yaml

    from contour_control.nodes.parameters import flatten, load_controller_values

    path = REPO / "config" / "simulation.yaml"
    data = yaml.safe_load(path.read_text())
    values = flatten(data["controller_node"]["ros__parameters"])
    load_controller_values(values, str(path))  # every declared controller key is accepted


def test_bridge_schema_is_the_bridge_loader_and_the_shipped_sections_load() -> None:
    """Vice versa for bridge_node: the declared keys are exactly the loader's keys (its
    complete example section), and every shipped bridge_node section (backend, safety)
    passes the loader with the values written in the file."""
    import yaml

    from contour_control.nodes.parameters import BRIDGE_PARAMS, flatten
    from hardware_bridge.config import EXAMPLE_SECTION, load_bridge_file

    assert {s.name for s in BRIDGE_PARAMS} == set(flatten(EXAMPLE_SECTION))
    with_backend = 0
    for path in _yaml_files():
        data = yaml.safe_load(path.read_text())
        if "bridge_node" not in data:
            continue
        written = flatten(data["bridge_node"]["ros__parameters"])
        config = load_bridge_file(path)
        if "backend.type" in written:
            with_backend += 1
            assert config.backend_type == written["backend.type"]
            assert config.mode == written["backend.mode"]
            assert config.rate_hz == written["backend.rate_hz"]
            assert list(config.safety.torque_limit_nm) == written["safety.torque_limit_nm"]
            assert config.safety.command_timeout_s == written["safety.command_timeout_s"]
            sim = data.get("contour_sim", {}).get("ros__parameters", {}).get("simulation")
            if config.backend_type == "sim" and sim and sim["mode"] == "sampled":
                # the simulated rig is contour-sim's sampled loop (lockstep equivalence)
                assert config.sim.initial_position_rad == tuple(sim["initial_q_rad"])
                assert config.sim.initial_velocity_rad_s == tuple(sim["initial_dq_rad_s"])
                assert config.period_s == pytest.approx(sim["control_period_s"], rel=1e-12)
                assert config.period_s / config.sim.substeps == pytest.approx(
                    sim["integration_step_s"], rel=1e-12)
    assert with_backend >= 3  # simulation_1khz, rounded_rectangle, experiment
