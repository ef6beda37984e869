"""What the controller and the bridge add to a bare rclpy ping-pong over DDS, in one run.

    scripts/setup-env.sh && .venv/bin/python benchmarks/bench_dds.py [--seconds 1]
        [--config config/simulation_1khz.yaml] [--repeats 11]

Run by hand (no test asserts a latency). Discovery stays on localhost; without
ROS_DOMAIN_ID a free domain is picked (scripts/pick_ros_domain.py).

Three closed loops, run one after the other, alternating ``--repeats`` times (every other
round in reverse order), each measured for ``--seconds`` after one second of settling, by
the same passive probe in this process. The
probe runs no executor: every :data:`PROBE_POLL_S` it takes what its two readers hold,
serialised (rclpy's ``raw`` take), and decodes it only after the window, so it costs the
loop's vCPUs little more than DDS's own delivery (an earlier version took every sample
through a SingleThreadedExecutor as it came: on the 2-vCPU VM that probe used more CPU per
loop than both loop processes together, which slowed bare and chain alike):

- **bare**: two processes of plain rclpy. ``ping`` publishes a ``sensor_msgs/JointState``
  (two joints, stamped, best effort keep-last 1 as the bridge's states), ``pong`` answers each
  with a ``std_msgs/Float64MultiArray`` tagged with the state's stamp (reliable keep-last 1
  as the controller's commands), and ``ping`` publishes the next state when the answer
  arrives (or after 50 ms without one: a lost sample; one state is in flight at a time).
  Both reuse one message object: the least rclpy's messages let a Python loop do.
- **bare-raw**: the same loop on serialised samples, as the nodes take and publish them:
  both take raw (``raw=True``) and publish bytes, written and read by the package's codec
  as the nodes use it (``contour_control.nodes.wire``'s writers and layout-keeping
  readers: ``ping`` reads the answer's torques, ``pong`` the state's stamp). Against bare
  it shows what rclpy's message conversion costs a round trip; the chain's excess over it
  is what the nodes' own work adds.
- **chain**: planner_node, controller_node (``node.trigger: state``) and bridge_node in
  lockstep, unpaced (``backend.sim.real_time_factor: 0``, ``at_end: run_on``): each command
  is applied through the safety layer, the simulated plant advances one period (RK4
  sub-steps) and the next state is published (/clock and the controller's monitoring topics
  are published only while something subscribes to them: nothing does here).

A window in which the probe lost a state (a gap in the stamps) or the bridge tripped (its
log says "fault latched": then the states come on the wall clock with zero torque, not in
lockstep) is measured again, up to :data:`MEASURE_ATTEMPTS` times.

Figures, from the DDS source timestamps of the samples the probe receives (when each was
published, on the one system clock of this machine; the probe's own delivery and
scheduling are not in them): **state -> command** (the command's publication minus that of
the state it answers, matched by the stamp tag: one DDS hop plus the answering side's
work) and **round trip** (from one state's publication to the next one's: both hops plus
both sides' work), p50 and p99; and the excess of chain over bare, bare-raw over bare
and chain over bare-raw at each. The issue's target is the chain at most 20 % over bare
at p50 and p99. Each figure is the median over the rounds of that
round's percentile (one round the VM stalls does not decide it), and beside it the **CPU
per loop** of each process (its user + system time over the window, from /proc, divided by
the round trips): what a process costs.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ros_local import keep_dds_local

from contour_control.shared import EXECUTORS

REPO = Path(__file__).resolve().parents[1]
SETTLE_S = 1.0
PROBE_POLL_S = 0.005
"""The probe takes what its readers hold every this many seconds [s]."""
PROBE_DEPTH = 1000
"""History depth of the probe's readers: more samples than a loop publishes between two
polls."""
PROBE = "probe"
RAW = "bare-raw"
"""The bare ping-pong on serialised samples (the nodes' codec, contour_control.nodes.wire)."""
BARE = ("bare", RAW)
SETUPS = (*BARE, "chain")
STEP_NS = 1_000_000
"""Stamp step of one round trip in both loops (the chain's file runs at 1 kHz) [ns]."""

PING_PONG = r'''
import sys
import time
from array import array
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

role, kind, raw = sys.argv[1], sys.argv[2], sys.argv[3] == "raw"
rclpy.init()
node = rclpy.create_node(f"bare_{role}")
best_effort = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
reliable = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
FRAME, NAMES = "run=1 t0=0 plan=000000000000", ("joint1", "joint2")
if raw:  # serialised samples, the nodes' codec
    from contour_control.nodes.joint_input import stamp_ns, stamp_tag
    from contour_control.nodes.wire import (JointStateReader, JointStateWriter,
                                            MultiArrayReader, MultiArrayWriter)
if role == "ping":
    pub = node.create_publisher(JointState, "/joint_states", best_effort)
    k = [0]
    sent = [0.0]
    if raw:
        states, answers = JointStateWriter(NAMES, FRAME), MultiArrayReader()

        def publish(ns):
            pub.publish(states.encode(ns, (0.3, 0.3), (0.0, 0.0), (0.0, 0.0)))
    else:
        state = JointState()
        state.name = list(NAMES)
        state.header.frame_id = FRAME

        def publish(ns):
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            state.position = array("d", (0.3, 0.3))
            state.velocity = array("d", (0.0, 0.0))
            state.effort = array("d", (0.0, 0.0))
            pub.publish(state)

    def send():
        k[0] += 1
        sent[0] = time.monotonic()
        publish(k[0] * 1_000_000)

    def answered(m):
        answers.read(m).data if raw else m.data  # the answer's torques read, as the bridge
        send()

    node.create_subscription(Float64MultiArray, "/effort_controller/commands", answered,
                             best_effort, raw=raw)
    # restarts the loop after 50 ms without an answer (a lost state), as the bridge offers
    # its state again only after a silence: one state in flight at a time
    node.create_timer(0.05, lambda: send() if time.monotonic() - sent[0] > 0.05 else None)
else:
    pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", reliable)
    if raw:
        commands, states = MultiArrayWriter(NAMES), JointStateReader()

        def answer(data):
            s = states.read(data)
            pub.publish(commands.encode((0.1, 0.05), stamp_tag(stamp_ns(s.sec, s.nanosec))))
    else:
        command = Float64MultiArray()
        command.layout.dim = [MultiArrayDimension(label=",".join(NAMES), size=2, stride=2),
                              MultiArrayDimension(label="stamp_ns=0", size=1, stride=1)]

        def answer(m):
            command.layout.dim[1].label = (
                f"stamp_ns={m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec}")
            command.data = array("d", (0.1, 0.05))
            pub.publish(command)

    node.create_subscription(JointState, "/joint_states", answer, best_effort, raw=raw)
if kind == "events":
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor()
else:
    executor = rclpy.executors.SingleThreadedExecutor()
executor.add_node(node)
try:  # as run_node spins our nodes
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.05)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''

@dataclass
class Figures:
    """One round of one setup: the probe's intervals [s] and each process's CPU [s]."""

    answer_s: list[float]
    round_trip_s: list[float]
    window_s: float
    cpu_s: dict[str, float]

    def pct(self, which: str, p: float) -> float:
        values = sorted(getattr(self, which))
        return values[min(len(values) - 1, int(p / 100.0 * len(values)))]

    @property
    def loops_per_s(self) -> float:
        return len(self.round_trip_s) / self.window_s


def _cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _name(process: subprocess.Popen) -> str:
    args = [str(a) for a in process.args]
    return args[3] if args[1] == "-c" else Path(args[0]).name.removesuffix("_node")


def _processes(setup: str, executor: str, config: Path, log: Any) -> list[subprocess.Popen]:
    """The setup's processes, their output into the file ``log``."""
    out = {"stdout": log, "stderr": subprocess.STDOUT}
    if setup in BARE:
        return [subprocess.Popen([sys.executable, "-c", PING_PONG, role, executor,
                                  "raw" if setup == RAW else "messages"], **out)
                for role in ("pong", "ping")]
    binary = Path(sys.executable).parent
    args = ["--ros-args", "--params-file", str(config), "-p", f"loop.executor:={executor}"]
    return [
        subprocess.Popen([str(binary / "planner_node"), *args], **out),
        subprocess.Popen([str(binary / "controller_node"), *args,
                          "-p", "controller_node:node.trigger:=state"], **out),
        subprocess.Popen([str(binary / "bridge_node"), "--autostart", *args,
                          "-p", "bridge_node:backend.sim.real_time_factor:=0.0",
                          "-p", "bridge_node:backend.sim.at_end:=run_on"], **out),
    ]


def _take_all(subscription: Any, into: list[tuple[int, bytes]]) -> None:
    """Take every sample waiting in ``subscription``'s reader, serialised, with its DDS
    source timestamp [ns] (as rclpy's executors take them, without their wait set)."""
    with subscription.handle:
        while (taken := subscription.handle.take_message(subscription.msg_type, True)):
            into.append((taken[1]["source_timestamp"], taken[0]))


class NotTheLoop(RuntimeError):
    """A window whose figures are not the loop's."""


class ProbeLost(NotTheLoop):
    """The probe missed states in a window (a stamp gap)."""


class BridgeTripped(NotTheLoop):
    """The bridge latched a fault (its log says so): the states came on the wall clock with
    zero torque, not in lockstep with the commands."""


def measure(setup: str, executor: str, config: Path, seconds: float) -> Figures:
    """Run one setup with ``executor`` in its processes; the probe's figures over
    ``seconds`` after settling."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes.joint_input import answered_stamp_ns, stamp_ns

    log = tempfile.TemporaryFile()
    procs = _processes(setup, executor, config, log)
    rclpy.init()
    node = rclpy.create_node("bench_probe")
    qos = QoSProfile(depth=PROBE_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
    subscriptions = [node.create_subscription(kind, topic, lambda _m: None, qos, raw=True)
                     for kind, topic in ((JointState, "/joint_states"),
                                         (Float64MultiArray, "/effort_controller/commands"))]
    raw: tuple[list[tuple[int, bytes]], ...] = ([], [])

    def poll_until(t_end: float) -> None:
        while time.monotonic() < t_end:
            for subscription, into in zip(subscriptions, raw):
                _take_all(subscription, into)
            time.sleep(PROBE_POLL_S)

    try:
        deadline = time.monotonic() + 60.0
        while len(raw[1]) < 100 and time.monotonic() < deadline:
            poll_until(time.monotonic() + 0.05)
        poll_until(time.monotonic() + SETTLE_S)
        cpu0 = {_name(p): _cpu_s(p.pid) for p in procs}
        cpu0[PROBE] = _cpu_s(os.getpid())
        start_ns, t0 = time.time_ns(), time.monotonic()
        poll_until(t0 + seconds)
        end_ns, window = time.time_ns(), time.monotonic() - t0
        cpu = {_name(p): _cpu_s(p.pid) - cpu0[_name(p)] for p in procs}
        cpu[PROBE] = _cpu_s(os.getpid()) - cpu0[PROBE]
        poll_until(time.monotonic() + 2 * PROBE_POLL_S)  # what was published by end_ns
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
        log.seek(0)
        output = log.read().decode(errors="replace")
        log.close()
    tripped = [line for line in output.splitlines() if "fault latched" in line]
    if tripped:
        raise BridgeTripped(f"{setup} {executor}: {tripped[0]}")
    seen: dict[int, float] = {}
    for t, data in raw[0]:
        if start_ns <= t <= end_ns:
            stamp = deserialize_message(data, JointState).header.stamp
            # the first receipt (a lockstep resend repeats a stamp)
            seen.setdefault(stamp_ns(stamp.sec, stamp.nanosec), t * 1e-9)
    if not seen or len(seen) != (max(seen) - min(seen)) // STEP_NS + 1:
        # both loops step 1 ms of stamp per round trip: a gap is a sample the probe lost
        raise ProbeLost(f"{setup} {executor}: the probe lost states in the window")
    tags = ((t, answered_stamp_ns(
        [d.label for d in deserialize_message(data, Float64MultiArray).layout.dim]))
            for t, data in raw[1] if start_ns <= t <= end_ns)
    answer = [t * 1e-9 - seen[tag] for t, tag in tags if tag in seen]
    round_trip = [seen[ns + STEP_NS] - t for ns, t in seen.items() if ns + STEP_NS in seen]
    return Figures(answer, round_trip, window, cpu)


MEASURE_ATTEMPTS = 3
"""Windows tried per round and setup before a run ends with no window of the loop."""


def measure_again(setup: str, executor: str, config: Path, seconds: float) -> Figures:
    """:func:`measure`, once more (up to :data:`MEASURE_ATTEMPTS` in all) after a window that
    was not the loop's, said on the console: the probe lost states (on the 2-vCPU VM it at
    times misses a burst of some hundred, with the old code and the new alike) or the bridge
    tripped."""
    for attempt in range(1, MEASURE_ATTEMPTS + 1):
        try:
            return measure(setup, executor, config, seconds)
        except NotTheLoop as lost:
            print(f"{lost} (attempt {attempt} of {MEASURE_ATTEMPTS})", flush=True)
    raise SystemExit(f"{setup} {executor}: no window of the loop in {MEASURE_ATTEMPTS}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=11)
    parser.add_argument("--config", type=Path, default=REPO / "config" / "simulation_1khz.yaml")
    args = parser.parse_args()
    keep_dds_local()
    print(f"{args.seconds:g} s per setup, {args.repeats} rounds, ROS_DOMAIN_ID="
          f"{os.environ['ROS_DOMAIN_ID']}, load average {os.getloadavg()[0]:.2f}")
    setups = [(setup, kind) for kind in EXECUTORS for setup in SETUPS]
    runs: dict[tuple[str, str], list[Figures]] = {s: [] for s in setups}
    for round_ in range(args.repeats):
        # every other round in reverse order: a setup's place in the round (on this VM
        # the one after a chain ran slower in some series) is the same for all on average
        for setup, kind in setups if round_ % 2 == 0 else reversed(setups):
            runs[setup, kind].append(measure_again(setup, kind, args.config, args.seconds))
    us = 1e6

    def median(key: tuple[str, str], which: str, p: float) -> float:
        return statistics.median(f.pct(which, p) for f in runs[key]) * us

    print(f"medians over {args.repeats} rounds")
    print(f"{'':27s} {'loops/s':>8s} | state -> command p50 p99 [us] | round trip p50 p99 [us]"
          " | CPU per loop [us]")
    for key, rounds in runs.items():
        rate = statistics.median(f.loops_per_s for f in rounds)
        cpu = {name: statistics.median(f.cpu_s[name] / max(len(f.round_trip_s), 1) * us
                                       for f in rounds) for name in rounds[0].cpu_s}
        print(f"{' '.join(key):27s} {rate:8.0f} | {median(key, 'answer_s', 50):13.0f} "
              f"{median(key, 'answer_s', 99):5.0f}        | "
              f"{median(key, 'round_trip_s', 50):10.0f} {median(key, 'round_trip_s', 99):5.0f}"
              f" | {', '.join(f'{n} {c:.0f}' for n, c in cpu.items())}")
    for kind in EXECUTORS:
        for over, under in (("chain", "bare"), (RAW, "bare"), ("chain", RAW)):
            for which, name in (("answer_s", "state -> command"),
                                ("round_trip_s", "round trip")):
                excess = [100.0 * (median((over, kind), which, p)
                                   / median((under, kind), which, p) - 1.0) for p in (50, 99)]
                print(f"{kind}: {over} over {under}, {name}: p50 {excess[0]:+.0f} %, "
                      f"p99 {excess[1]:+.0f} %")
    spread = [f.pct("round_trip_s", 50) * us for f in runs["bare", EXECUTORS[-1]]]
    print(f"bare {EXECUTORS[-1]} round trip p50 per round [us]: "
          f"{', '.join(f'{s:.0f}' for s in spread)} (the machine's own noise)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
