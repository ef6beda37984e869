"""Closed loop on the simulated plant: nodes over DDS against the composed loop, rate by rate.

    scripts/setup-env.sh && ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=<free id> \
        .venv/bin/python benchmarks/bench_ros_loop.py [--seconds 5] [--rates 500,1000,2000] \
        [--config config/simulation_1khz.yaml] [--mode dds|composed|both]

Without ROS_DOMAIN_ID the script picks a free one (scripts/pick_ros_domain.py); discovery is
always kept on localhost.

DDS: planner_node, controller_node (``node.trigger: state``) and bridge_node (sim backend in
free run at the rate under test) as three processes; a probe in this process subscribes to
``/joint_states`` and ``/effort_controller/commands``.
- rate: states received per second of the measuring window;
- period error: |stamp difference - period| of consecutive states, from the bridge's own
  header stamps (its clock at publish), so the probe's scheduling does not enter;
- latency: receive time of a command minus receive time of the state it answers, matched by
  the command's ``stamp_ns`` tag (docs/interfaces.md): one DDS hop each way plus the
  controller's step, as the probe sees them;
- answered: share of the states that got a command back (best-effort states can be lost).

Composed: the ROS-free ControlLoop that composed_node runs (controller and plant in one
thread, absolute deadlines); period error = lateness against the deadlines; latency = the
controller step (read -> torque). A rate is *sustained* when the achieved rate is at least
95 % of it and, over DDS, at least 95 % of the states are answered with a p99 latency below
one period; composed, when at most 1 % of the cycles overran.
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
from dataclasses import dataclass, replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SETTLE_S = 1.0
"""Loop running before the measuring window opens [s]."""


@dataclass
class Figures:
    mode: str
    target_hz: float
    rate_hz: float
    period_error_s: list[float]
    latency_s: list[float]
    answered: float
    overruns: float

    @property
    def sustained(self) -> bool:
        period = 1.0 / self.target_hz
        if not self.latency_s or self.rate_hz < 0.95 * self.target_hz:
            return False
        if self.mode == "DDS":
            return self.answered >= 0.95 and _pct(self.latency_s, 99) < period
        return self.overruns <= 0.01


def _pct(values: list[float], p: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(p / 100.0 * len(s)))]


def _report(f: Figures) -> None:
    us = 1e6
    if not f.latency_s:
        print(f"{f.mode:9s} {f.target_hz:6.0f} Hz: no closed loop (too few samples)")
        return
    extra = (f"answered {100 * f.answered:5.1f} %" if f.mode == "DDS"
             else f"overruns {100 * f.overruns:5.2f} %")
    print(f"{f.mode:9s} {f.target_hz:6.0f} Hz: rate {f.rate_hz:7.1f} Hz | period error "
          f"p50 {_pct(f.period_error_s, 50) * us:6.0f} p99 {_pct(f.period_error_s, 99) * us:6.0f}"
          f" max {max(f.period_error_s) * us:7.0f} us | latency "
          f"p50 {statistics.median(f.latency_s) * us:5.0f} p99 {_pct(f.latency_s, 99) * us:6.0f}"
          f" max {max(f.latency_s) * us:7.0f} us | {extra} | "
          f"{'sustained' if f.sustained else 'NOT sustained'}")


def bench_dds(config: Path, rate_hz: float, seconds: float) -> Figures:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes.joint_input import answered_stamp_ns, stamp_ns

    binary = Path(sys.executable).parent
    args = ["--ros-args", "--params-file", str(config)]
    # node-qualified overrides: a plain `-p name:=value` is a `/**` value, and the file's
    # node section takes precedence over it
    rate = ["-p", f"controller_node:node.rate_hz:={rate_hz}"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        subprocess.Popen([str(binary / "planner_node"), *args], **quiet),
        subprocess.Popen([str(binary / "controller_node"), *args, *rate,
                          "-p", "controller_node:node.trigger:=state"], **quiet),
        subprocess.Popen([str(binary / "bridge_node"), "--autostart", *args,
                          "-p", "bridge_node:backend.mode:=free_run",
                          "-p", f"bridge_node:backend.rate_hz:={rate_hz}"],
                         **quiet),
    ]
    rclpy.init()
    node = rclpy.create_node("bench_probe")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    states: dict[int, float] = {}
    commands: list[tuple[float, int | None]] = []
    node.create_subscription(
        JointState, "/joint_states",
        lambda m: states.setdefault(stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec),
                                    time.monotonic()), qos)
    node.create_subscription(
        Float64MultiArray, "/effort_controller/commands",
        lambda m: commands.append((time.monotonic(),
                                   answered_stamp_ns([d.label for d in m.layout.dim]))), qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        while len(commands) < 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        t_end = time.monotonic() + SETTLE_S
        while time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.01)
        states.clear()
        commands.clear()
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            executor.spin_once(timeout_sec=0.001)
        window = time.monotonic() - t0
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
    stamps = sorted(states)
    period = 1.0 / rate_hz
    period_error = [abs((b - a) * 1e-9 - period) for a, b in itertools.pairwise(stamps)]
    latency = [t - states[tag] for t, tag in commands if tag in states]
    answered = len({tag for _, tag in commands if tag in states}) / max(1, len(states))
    return Figures("DDS", rate_hz, len(states) / window, period_error or [0.0], latency,
                   answered, 0.0)


def bench_composed(config: Path, rate_hz: float, seconds: float) -> Figures:
    from contour_control.nodes.composed_node import build_loop

    loop = build_loop(str(config), rate_hz, 10)
    # the loop thread paces itself; the plant advances one period per applied command
    loop.bridge.backend.config = replace(loop.bridge.backend.config, mode="lockstep")
    latency: list[float] = []
    step = loop.core.step

    def timed_step(stamp: float, q: tuple, dq: tuple) -> object:
        t = time.perf_counter()
        out = step(stamp, q, dq)
        latency.append(time.perf_counter() - t)
        return out

    loop.core.step = timed_step  # type: ignore[method-assign]
    settle = round(SETTLE_S * rate_hz)
    t0 = time.monotonic()
    loop.run(max_cycles=settle + round(seconds * rate_hz))
    wall = time.monotonic() - t0
    s = loop.stats
    lateness = list(s.lateness_s)[settle:]
    return Figures("composed", rate_hz, s.cycles / wall, lateness, latency[settle:], 1.0,
                   s.overruns / max(1, s.cycles))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="measuring window per rate")
    parser.add_argument("--rates", default="500,1000,2000",
                        help="comma-separated loop rates [Hz]")
    parser.add_argument("--config", type=Path, default=REPO / "config" / "simulation_1khz.yaml")
    parser.add_argument("--mode", choices=["dds", "composed", "both"], default="both")
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if "ROS_DOMAIN_ID" not in os.environ:
        picked = subprocess.run([sys.executable, str(REPO / "scripts" / "pick_ros_domain.py")],
                                capture_output=True, text=True, check=True)
        os.environ["ROS_DOMAIN_ID"] = picked.stdout.strip()
    print(f"config {args.config.name}, {args.seconds:g} s per rate, "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, load average "
          f"{os.getloadavg()[0]:.2f}")
    best: dict[str, float] = {}
    for rate in rates:
        for mode in ("dds", "composed"):
            if args.mode not in (mode, "both"):
                continue
            bench = bench_dds if mode == "dds" else bench_composed
            figures = bench(args.config, rate, args.seconds)
            _report(figures)
            if figures.sustained:
                best[figures.mode] = max(best.get(figures.mode, 0.0), rate)
    for mode, rate in best.items():
        print(f"fastest sustained rate, {mode}: {rate:.0f} Hz (of {args.rates} Hz)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
