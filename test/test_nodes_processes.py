"""The three nodes as separate processes talking over DDS on loopback (the console scripts
of the installed package), and the bridge's watchdog when the controller process dies."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
SIM_1KHZ = REPO / "config" / "simulation_1khz.yaml"
BIN = Path(sys.executable).parent
WATCHDOG_S = 0.25
"""Generous for a loaded 2-core CI VM, where DDS gaps of tens of ms happen."""


def _script(name: str) -> str:
    path = BIN / name
    if not path.exists():
        found = shutil.which(name)
        assert found, f"console script {name} is not installed (pip install -e .)"
        return found
    return str(path)


def _start(name: str, env: dict[str, str], *extra: str, pre: tuple[str, ...] = ()
           ) -> subprocess.Popen:
    cmd = [_script(name), *pre, "--ros-args", "--params-file", str(SIM_1KHZ), *extra]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.stdout.read() if proc.stdout else ""


def test_split_nodes_over_dds_and_watchdog_on_controller_death(
        rclpy_context: Any, ros_executor: Any, ros_subprocess_env: dict[str, str],
        ros_helpers: Any) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc

    spin = ros_helpers.spin_until
    probe = rclpy.create_node("process_probe", context=rclpy_context)
    ros_executor.add_node(probe)
    states: list[tuple[float, list[float]]] = []
    contour: list[float] = []
    best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    probe.create_subscription(
        JointState, "/joint_states",
        lambda m: states.append((time.monotonic(), list(m.effort))), best_effort)
    probe.create_subscription(Float64MultiArray, "/controller_node/contour_error",
                              lambda m: contour.append(time.monotonic()), rc.MONITOR_QOS)

    procs: list[subprocess.Popen] = []
    try:
        procs.append(_start("planner_node", ros_subprocess_env))
        controller = _start("controller_node", ros_subprocess_env)
        procs.append(controller)
        # the controller is up (it subscribes /joint_states) before the bridge activates
        assert spin(ros_executor, lambda: probe.count_publishers(
            "/effort_controller/commands") >= 1, 30.0), "controller_node did not start"
        spin(ros_executor, lambda: False, 1.0)  # reference delivered (transient local)
        procs.append(_start(
            "bridge_node", ros_subprocess_env,
            "-p", "backend.mode:=free_run", "-p", "backend.rate_hz:=1000.0",
            "-p", "backend.sim.substeps:=10",
            "-p", "backend.sim.initial_position_rad:=[0.3, 0.3]",
            "-p", "safety.torque_limit_nm:=[80.0, 20.0]",
            "-p", f"safety.command_timeout_s:={WATCHDOG_S}",
            pre=("--autostart",)))
        assert spin(ros_executor, lambda: len(contour) > 200, 30.0), "no contour error"

        # rates over one second of steady running
        t0 = time.monotonic()
        n_states, n_contour = len(states), len(contour)
        spin(ros_executor, lambda: time.monotonic() - t0 > 1.0, 5.0)
        dt = time.monotonic() - t0
        state_rate = (len(states) - n_states) / dt
        contour_rate = (len(contour) - n_contour) / dt
        assert state_rate > 600.0, f"/joint_states at {state_rate:.0f} Hz (configured 1000)"
        assert contour_rate > 400.0, f"~/contour_error at {contour_rate:.0f} Hz"
        assert any(abs(e) > 0.0 for _, eff in states for e in eff), "no torque applied"
        assert not all(eff == [0.0, 0.0] for _, eff in states[-20:]), \
            "torque zeroed before the controller was killed (watchdog tripped early?)"

        # kill the controller: the bridge must apply zero torque within its watchdog
        os.killpg(controller.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        controller.wait(5)

        def zeroed() -> bool:
            return any(t > t_kill and eff == [0.0, 0.0] for t, eff in states[-200:])

        assert spin(ros_executor, zeroed, 5.0), "torque not zeroed after the controller died"
        t_zero = next(t for t, eff in states if t > t_kill and eff == [0.0, 0.0])
        # watchdog + one bridge period + delivery to the probe on a noisy 2-core VM
        assert t_zero - t_kill < WATCHDOG_S + 0.25, f"zeroed after {t_zero - t_kill:.3f} s"
        spin(ros_executor, lambda: False, 0.2)
        assert all(eff == [0.0, 0.0] for t, eff in states if t > t_zero + 0.01)
    finally:
        logs = [_stop(p) for p in procs]
    for p, log in zip(procs, logs, strict=True):
        assert "Traceback" not in log, log
        if p is not controller:
            assert p.returncode in (0, -signal.SIGINT), log


@pytest.mark.parametrize("script", ["planner_node", "controller_node", "bridge_node"])
def test_node_exits_with_a_message_on_a_bad_parameter_file(
        tmp_path: Path, script: str, ros_subprocess_env: dict[str, str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(SIM_1KHZ.read_text().replace("gravity_mps2: 9.8", "gravity_mps2: fast"))
    cmd = [_script(script), *(["--autostart"] if script == "bridge_node" else []),
           "--ros-args", "--params-file", str(bad)]
    out = subprocess.run(cmd, env=ros_subprocess_env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "arm.gravity_mps2" in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr
