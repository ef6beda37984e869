"""Closed loop at 1 kHz: controller and bridge as two processes over DDS vs the composed loop.

    scripts/setup-env.sh && ROS_DOMAIN_ID=42 .venv/bin/python benchmarks/bench_ros_loop.py \
        [--seconds 5] [--config config/simulation_1khz.yaml]

DDS: bridge_node (sim backend, free run at 1 kHz) and controller_node run as separate
processes; a probe in this process subscribes to /joint_states and the torque commands and
reports the achieved state rate, the period jitter of the states as received, and the
state -> command latency (receive time of a command minus receive time of the state with
the same sequence position; both seen by the probe, so it includes one DDS hop each way).
Composed: the ROS-free ControlLoop (what composed_node runs) on the same plant and
controller; its period error is the lateness against the absolute deadlines, its
state -> command latency the time from the backend read to the torque write.
Compare the two in one run: the VM is noisy (docs/interfaces.md).
"""

from __future__ import annotations

import argparse
import itertools
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _pct(values: list[float], p: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(p / 100.0 * len(s)))]


def _report(name: str, rate: float, jitter: list[float], latency: list[float]) -> None:
    us = 1e6
    print(f"{name:9s} rate {rate:7.1f} Hz | period error p50 {_pct(jitter, 50) * us:7.0f} us "
          f"p99 {_pct(jitter, 99) * us:7.0f} us max {max(jitter) * us:8.0f} us | latency "
          f"p50 {statistics.median(latency) * us:6.0f} us p99 {_pct(latency, 99) * us:7.0f} us "
          f"max {max(latency) * us:8.0f} us")


def bench_dds(config: Path, seconds: float) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    binary = Path(sys.executable).parent
    args = ["--ros-args", "--params-file", str(config)]
    procs = [
        subprocess.Popen([str(binary / "planner_node"), *args], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen([str(binary / "controller_node"), *args], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen([str(binary / "bridge_node"), "--autostart", *args,
                          "-p", "backend.mode:=free_run"],
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
    ]
    rclpy.init()
    node = rclpy.create_node("bench_probe")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    states: list[float] = []
    commands: list[float] = []
    node.create_subscription(JointState, "/joint_states",
                             lambda m: states.append(time.monotonic()), qos)
    node.create_subscription(Float64MultiArray, "/effort_controller/commands",
                             lambda m: commands.append(time.monotonic()), qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        while len(commands) < 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        states.clear()
        commands.clear()
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            executor.spin_once(timeout_sec=0.01)
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        node.destroy_node()
        rclpy.shutdown()
    if len(states) < 10 or len(commands) < 10:
        print("DDS: too few samples (is the domain shared with another run?)")
        return
    periods = [b - a for a, b in itertools.pairwise(states)]
    jitter = [abs(p - 1e-3) for p in periods]
    latency = []
    j = 0
    for t in states:
        while j < len(commands) and commands[j] < t:
            j += 1
        if j < len(commands):
            latency.append(commands[j] - t)
    _report("DDS", len(states) / seconds, jitter, latency)
    print(f"          commands/states = {len(commands) / len(states):.3f} "
          "(best effort: lost samples get no reply)")


def bench_composed(config: Path, seconds: float) -> None:
    from dataclasses import replace

    from contour_control.nodes.composed_node import build_loop
    from contour_control.nodes.loop import ControlLoop

    loop: ControlLoop = build_loop(str(config), 1000.0, 10)
    cfg = loop.bridge.backend.config
    loop.bridge.backend.config = replace(cfg, mode="lockstep")
    latency: list[float] = []
    step = loop.core.step

    def timed(stamp: float, q: tuple, dq: tuple) -> object:
        t = time.perf_counter()
        out = step(stamp, q, dq)
        latency.append(time.perf_counter() - t)
        return out

    loop.core.step = timed  # type: ignore[method-assign]
    loop.run(max_cycles=round(seconds * 1000))
    lateness = list(loop.stats.lateness_s)
    _report("composed", loop.stats.cycles / (seconds + loop.stats.max_lateness_s), lateness,
            latency)
    print(f"          overruns {loop.stats.overruns} of {loop.stats.cycles} cycles")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--config", type=Path, default=REPO / "config" / "simulation_1khz.yaml")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bench_dds(args.config, args.seconds)
    bench_composed(args.config, args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
