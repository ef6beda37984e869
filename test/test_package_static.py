"""Static checks of the ROS 2 package metadata: package.xml, setup.py, setup.cfg, resource/.

These read the files as text/AST and need neither ROS nor an installed package.
"""

from __future__ import annotations

import ast
import configparser
import xml.etree.ElementTree as ET
from pathlib import Path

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
