"""Shared pytest setup: ROS 2 isolation, the kernels compiled up front, rclpy fixtures.

Before anything imports rclpy, this sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (DDS
discovery stays on loopback) and, unless already set (scripts/test.sh sets it), a per-run
``ROS_DOMAIN_ID`` whose Fast DDS ports are free, so parallel runs do not see each other.
rclpy itself is imported lazily inside the fixtures: the ROS-free tests never load it.
"""

from __future__ import annotations

import importlib.util
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
REPO = REPO_ROOT


def _pick_domain_id() -> int:
    spec = importlib.util.spec_from_file_location(
        "pick_ros_domain", REPO_ROOT / "scripts" / "pick_ros_domain.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.pick_domain_id())


os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
if not os.environ.get("ROS_DOMAIN_ID"):
    os.environ["ROS_DOMAIN_ID"] = str(_pick_domain_id())


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile (or load) the control-loop kernels once, before any test: the node processes
    the tests start then load them from the cache instead of each compiling them while a
    test waits for them (docs/performance.md, "Compilation and the cache")."""
    from contour_control.jit import warm_up

    warm_up()


@pytest.fixture
def rclpy_context() -> Iterator[Any]:
    """A fresh, initialised ``rclpy.Context``, shut down after the test.

    Pass it to nodes (``context=``) and executors (``context=``) so each test has its own
    middleware session and no state leaks between tests.
    """
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture
def ros_executor(rclpy_context: Any) -> Iterator[Any]:
    """A ``SingleThreadedExecutor`` on :func:`rclpy_context`; nodes added to it are destroyed
    after the test."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        yield executor
    finally:
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


@pytest.fixture
def ros_subprocess_env() -> dict[str, str]:
    """Environment for node processes started by a test: same domain, loopback only."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


# ---------------------------------------------------------------- node test helpers
SIM_1KHZ = REPO / "config" / "simulation_1khz.yaml"


def overrides(values: dict[str, Any]) -> list[Any]:
    """rclpy Parameters for ``values`` (name -> value)."""
    from rclpy.parameter import Parameter

    return [Parameter(name, value=value) for name, value in values.items()]


def node_kwargs(context: Any, params_file: Path = SIM_1KHZ, **values: Any) -> dict[str, Any]:
    """Node constructor arguments: the parameter file plus explicit overrides."""
    return {
        "context": context,
        "cli_args": ["--ros-args", "--params-file", str(params_file)],
        "parameter_overrides": overrides(values),
    }


def spin_until(executor: Any, done: Callable[[], bool], timeout_s: float) -> bool:
    """Spin ``executor`` until ``done()`` or the timeout; returns ``done()``."""
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return done()


@pytest.fixture
def ros_helpers() -> Any:
    """The node-test helpers (``node_kwargs``, ``spin_until``, ``SIM_1KHZ``, ...)."""
    import types

    return types.SimpleNamespace(
        node_kwargs=node_kwargs, spin_until=spin_until, overrides=overrides,
        SIM_1KHZ=SIM_1KHZ, REPO=REPO,
    )


@pytest.fixture(scope="session")
def pin_arm() -> tuple[Any, Any, Any, int]:
    """The Section 5.1 arm built in Pinocchio: revolute z joints, links along x, the centre of
    mass at r_i on the link, inertia I_i about the centre of mass, gravity along -y."""
    pin = pytest.importorskip("pinocchio")
    import numpy as np
    from support import ARM

    p = ARM
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -p.g, 0.0])
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    model.appendBodyToJoint(
        j1,
        pin.Inertia(p.m1, np.array([p.r1, 0.0, 0.0]), np.diag([1.0, 1.0, p.i1])),
        pin.SE3.Identity(),
    )
    j2 = model.addJoint(
        j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([p.l1, 0.0, 0.0])), "joint2"
    )
    model.appendBodyToJoint(
        j2,
        pin.Inertia(p.m2, np.array([p.r2, 0.0, 0.0]), np.diag([1.0, 1.0, p.i2])),
        pin.SE3.Identity(),
    )
    tip = model.addFrame(
        pin.Frame("tip", j2, pin.SE3(np.eye(3), np.array([p.l2, 0.0, 0.0])), pin.FrameType.OP_FRAME)
    )
    return pin, model, model.createData(), tip
