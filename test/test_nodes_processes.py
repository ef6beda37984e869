"""The three nodes as separate processes talking over DDS on loopback (the console scripts
of the installed package), and the bridge's watchdog when the controller process dies.

The bridge runs config/simulation_1khz.yaml's lockstep simulated rig, as sim.launch.py does:
the plant advances one period per command, so the run does not depend on how fast DDS and
the loaded machine deliver (a free-running 1 kHz loop over DDS on a starved 2-core VM gets
a fraction of the states to the controller, the commands are held for several periods and
the arm runs into its position limit, which says nothing about the nodes). Every state the
probe sees must therefore equal contour-sim's sampled run at its stamp. After the kill, the
watchdog trips within its timeout (measured by the bridge) and the bridge runs on the wall
clock at the configured rate, zero torque.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contour_control.params import load_bridge_file, load_config
from contour_control.runs import run_one

REPO = Path(__file__).resolve().parents[1]
SIM_1KHZ = REPO / "config" / "simulation_1khz.yaml"
BIN = Path(sys.executable).parent
LOCKSTEP_STEPS = 300
"""Closed-loop steps to see over DDS before the controller is killed."""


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


@pytest.mark.parametrize("executor", ["single_threaded", "events"])
def test_split_nodes_over_dds_and_watchdog_on_controller_death(
        rclpy_context: Any, ros_executor: Any, ros_subprocess_env: dict[str, str],
        ros_helpers: Any, executor: str) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc

    bridge_cfg = load_bridge_file(SIM_1KHZ)
    assert bridge_cfg.mode == "lockstep" and bridge_cfg.backend_type == "sim"
    watchdog_s = bridge_cfg.sim.lockstep_timeout_s
    config = load_config(SIM_1KHZ)
    reference = run_one(config, "raw", config.controller.type).result

    spin = ros_helpers.spin_until
    probe = rclpy.create_node("process_probe", context=rclpy_context)
    ros_executor.add_node(probe)
    # (wall time, stamp [ns], position, effort)
    states: list[tuple[float, int, list[float], list[float]]] = []
    contour: list[float] = []
    best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    probe.create_subscription(
        JointState, "/joint_states",
        lambda m: states.append((time.monotonic(),
                                 m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                                 list(m.position), list(m.effort))), best_effort)
    # keep last 1: the newest state as soon as the probe spins, whatever backlog the deep
    # subscription above has; its arrival times measure the watchdog and the rate
    latest: list[tuple[float, int, list[float]]] = []
    probe.create_subscription(
        JointState, "/joint_states",
        lambda m: latest.append((time.monotonic(),
                                 m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                                 list(m.effort))),
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    probe.create_subscription(Float64MultiArray, "/controller_node/contour_error",
                              lambda m: contour.append(m.data[0]), rc.MONITOR_QOS)
    bridge_diagnostics: list[tuple[str, dict[str, str]]] = []
    probe.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: bridge_diagnostics.extend(
            (st.message, {kv.key: kv.value for kv in st.values}) for st in m.status
            if st.name.startswith("bridge_node")), 100)

    procs: list[subprocess.Popen] = []
    try:
        choice = ("-p", f"loop.executor:={executor}")
        procs.append(_start("planner_node", ros_subprocess_env, *choice))
        # the bridge first: activated without a controller it offers state 0 (again every
        # half timeout) at zero torque and waits; the probe is matched before the loop runs
        procs.append(_start("bridge_node", ros_subprocess_env, *choice, pre=("--autostart",)))
        assert spin(ros_executor, lambda: bool(states), 30.0), "bridge_node did not start"
        assert all(ns == 0 for _, ns, _, _ in states), "the bridge stepped without commands"
        controller = _start("controller_node", ros_subprocess_env, "-p", "use_sim_time:=true",
                            *choice)
        procs.append(controller)

        def steps_seen() -> int:
            return max((ns for _, ns, _, _ in states), default=0) // 1_000_000

        assert spin(ros_executor, lambda: steps_seen() >= LOCKSTEP_STEPS, 120.0), \
            f"lockstep over DDS stalled at step {steps_seen()}"
        closed_loop = list(states)

        # every state seen is contour-sim's sampled run at its stamp: no step lost, shifted
        # or repeated with another command, however DDS delivered
        horizon = len(reference.q) - 1
        compared = 0
        for _, ns, position, _ in closed_loop:
            assert ns % 1_000_000 == 0, f"stamp {ns} ns is off the 1 ms grid"
            k = ns // 1_000_000
            if k <= horizon:
                np.testing.assert_allclose(position, reference.q[k], rtol=1e-9, atol=1e-12)
                compared += 1
        assert compared >= LOCKSTEP_STEPS // 2, f"only {compared} states seen to compare"
        assert any(abs(e) > 0.0 for *_, eff in closed_loop for e in eff), "no torque applied"
        # ~/contour_error reaches the probe once it has matched that publisher (discovery
        # may lag behind a fast lockstep start); the loop runs on meanwhile
        assert spin(ros_executor, lambda: bool(contour), 10.0), "no contour error published"
        assert all(np.isfinite(contour))
        assert not all(eff == [0.0, 0.0] for *_, eff in states[-20:]), \
            "torque zeroed before the controller was killed (watchdog tripped early?)"

        # kill the controller: the bridge must apply zero torque within its watchdog
        os.killpg(controller.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        controller.wait(5)

        def zeroed() -> bool:
            return any(t > t_kill and eff == [0.0, 0.0] for t, _, eff in latest[-50:])

        assert spin(ros_executor, zeroed, 10.0), "torque not zeroed after the controller died"
        # The bridge trips on the first cycle after its timeout without a command and reports
        # the silence it measured, on its own clock.
        def trips() -> list[tuple[str, dict[str, str]]]:
            return [(m, v) for m, v in bridge_diagnostics if m.startswith("watchdog")]

        assert spin(ros_executor, lambda: bool(trips()), 5.0), \
            f"the bridge reports no watchdog trip: {bridge_diagnostics[-1:]}"
        trip, _ = trips()[0]
        silence_s = float(re.search(r"no command for ([0-9.]+) s", trip).group(1))
        assert silence_s > watchdog_s, trip  # never before its timeout (timing: benchmarks/)

        # tripped: the plant advances on the wall clock, one period per cycle (stamps on
        # the 1 ms grid, increasing), and the torque stays zero
        n0 = len(latest)
        spin(ros_executor, lambda: len(latest) > n0 + 20, 10.0)
        window = latest[n0:]
        assert len(window) > 20
        assert all(b[1] > a[1] and (b[1] - a[1]) % 1_000_000 == 0
                   for a, b in pairwise(window))
        assert all(eff == [0.0, 0.0] for *_, eff in window)
    finally:
        logs = [_stop(p) for p in procs]
    for p, log in zip(procs, logs, strict=True):
        assert "Traceback" not in log, log
        assert ("EventsExecutor" in log) == (executor == "events"), log
        if p is not controller:
            assert p.returncode == 0, log


MISSPELT = {  # a key of each node's section, misspelt as the fuzz found them ignored
    "planner_node": ("      profile: raw", "      profle: raw", "planner.profle"),
    "controller_node": ("      xi: 2000.0", "      xii: 2000.0", "antsmc.xii"),
    "bridge_node": ("      torque_limit_nm: [80.0, 20.0]  # at most",
                    "      torque_limt_nm: [1.0, 1.0]  # at most", "safety.torque_limt_nm"),
    "composed_node": ("      xi: 2000.0", "      xii: 2000.0", "antsmc.xii"),
}


@pytest.mark.parametrize("fault", ["bad value", "misspelt key"])
@pytest.mark.parametrize("script",
                         ["planner_node", "controller_node", "bridge_node", "composed_node"])
def test_node_exits_2_naming_file_and_key_on_a_bad_parameter_file(
        tmp_path: Path, script: str, fault: str, ros_subprocess_env: dict[str, str]) -> None:
    text = SIM_1KHZ.read_text()
    if fault == "bad value":
        old, new, key = "gravity_mps2: 9.8", "gravity_mps2: fast", "arm.gravity_mps2"
    else:
        old, new, key = MISSPELT[script]
    assert old in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(old, new))
    cmd = [_script(script), *(["--autostart"] if script == "bridge_node" else []),
           "--ros-args", *(["-p", f"config_file:={bad}"] if script == "composed_node"
                           else ["--params-file", str(bad)])]
    out = subprocess.run(cmd, env=ros_subprocess_env, capture_output=True, text=True,
                         timeout=60)
    text_out = out.stdout + out.stderr
    assert out.returncode == 2, text_out
    assert f"{bad}: {key}" in text_out and "Traceback" not in text_out
