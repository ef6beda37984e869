"""Static checks of launch/*.launch.py (launch and launch_ros are not installable here).

Parsed with ast: every node is one of this package's console scripts, every parameter file
they name exists, every inline parameter is declared by the node it is given to, and only
the launch API modules are imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import yaml
from test_package_static import console_scripts

from contour_control.nodes.parameters import NODE_SCHEMAS

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / "launch").glob("*.launch.py"))
ALLOWED_IMPORTS = {"launch", "launch_ros", "lifecycle_msgs"}
NODE_ACTIONS = {"Node", "LifecycleNode"}


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def _constants(tree: ast.Module) -> dict[str, object]:
    out = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 \
                and isinstance(node.targets[0], ast.Name):
            try:
                out[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                continue
    return out


def _value(node: ast.expr, constants: dict[str, object]) -> object:
    if isinstance(node, ast.Name) and node.id in constants:
        return constants[node.id]
    try:
        return ast.literal_eval(node)
    except ValueError:
        return None


def _node_actions(tree: ast.Module) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", None) in NODE_ACTIONS]


def test_there_are_the_two_launch_files() -> None:
    assert {p.name for p in LAUNCH_FILES} == {"sim.launch.py", "rig.launch.py"}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_structure(path: Path) -> None:
    tree = _tree(path)
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.module.split(".")[0] in ALLOWED_IMPORTS, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] in ALLOWED_IMPORTS, alias.name


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launched_executables_are_console_scripts(path: Path) -> None:
    tree = _tree(path)
    constants = _constants(tree)
    scripts = console_scripts()
    actions = _node_actions(tree)
    assert len(actions) == 3
    for call in actions:
        kw = {k.arg: k.value for k in call.keywords}
        assert _value(kw["package"], constants) == "contour_control"
        executable = _value(kw["executable"], constants)
        assert executable in scripts, f"{executable} is not a console script of setup.py"
        assert _value(kw["name"], constants) == executable
        if getattr(call.func, "id", "") == "LifecycleNode":
            assert executable == "bridge_node"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_parameter_files_exist_and_cover_the_nodes(path: Path) -> None:
    constants = _constants(_tree(path))
    config = REPO / "config" / str(constants["CONFIG"])
    assert config.is_file(), f"{path.name} names {config}, which does not exist"
    sections = yaml.safe_load(config.read_text())
    for node in ("planner_node", "controller_node", "bridge_node"):
        assert node in sections, f"{config.name} has no {node} section"
    assert "config" in {e.value for e in ast.walk(_tree(path))
                        if isinstance(e, ast.Constant)}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_inline_parameters_are_declared_by_their_node(path: Path) -> None:
    tree = _tree(path)
    constants = _constants(tree)
    for call in _node_actions(tree):
        kw = {k.arg: k.value for k in call.keywords}
        name = _value(kw["name"], constants)
        declared = {s.name for s in NODE_SCHEMAS[name]} | {"use_sim_time"}
        params = kw["parameters"]
        assert isinstance(params, ast.List)
        for item in params.elts:
            if isinstance(item, ast.Dict):
                keys = [ast.literal_eval(k) for k in item.keys]
            elif isinstance(item, ast.Name) and isinstance(constants.get(item.id), dict):
                keys = list(constants[item.id])
            else:
                continue  # the params_file substitution
            for key in keys:
                assert key in declared, f"{path.name}: {name} does not declare {key!r}"
