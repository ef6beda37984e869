"""The Python work of one controller and one bridge callback, called directly (no DDS).

    .venv/bin/python benchmarks/bench_callbacks.py [--steps 2000] [--batches 7] [--profile]
        [--cold] [--config config/simulation_1khz.yaml]

Run by hand (no test asserts a duration). What bench_dds.py's chain does per loop besides
rclpy's own work: planner_node, controller_node (``node.trigger: state``) and bridge_node
(lockstep, unpaced, ``at_end: run_on``, as in bench_dds.py) are built in this process on
one context and get the planner's table over DDS (localhost, own domain); then, with no
executor spinning, the loop is closed by hand: the state the bridge published is handed
to ``ControllerNode._on_state`` (the sample read, mapper, run tag, ``ControlCore.step``,
tagged command written, monitoring checks) and the command it published to
``BridgeNode._on_command`` (the sample read, tag, sequencer, safety layer, plant step of
ten RK4 sub-steps, state written). The two publishers of the loop are replaced by stubs
that keep the serialised sample the node publishes (the DDS write is not in the figures;
the nodes' own writing and reading of the samples, contour_control.nodes.wire, are; every
other publisher is real and has no subscriber). Each callback is timed with
``time.perf_counter_ns`` around the call, and from its start to its publish of the loop's
sample (the stub notes when: what the other side of the loop waits for; the bridge checks
the state it published after that); a batch is ``--steps`` loops, and the figure per
callback is the median over the loops of the batch with the lowest median (the VM's stalls
land in some batches, not in the code).
``--profile``: one more batch under cProfile, the top functions by own time per callback.
``--cold``: before each callback, untimed, other data is run through the CPU's caches, as
the other process, the executor and DDS's threads do between two messages of the DDS loop
(:func:`cache_thrasher`); called back to back, the callbacks' code and data stay cached and
cost a fifth to a third of what they cost timed inside the DDS chain (docs/performance.md).

The steps run past the 3 s table's end as bench_dds.py's do (the reference holds its
last point); the old code can be measured beside the new by running this script with
``PYTHONPATH`` pointing at another checkout.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ros_local import keep_dds_local

REPO = Path(__file__).resolve().parents[1]
FIGURES = ("controller_node._on_state", "  to its command's publish",
           "bridge_node._on_command", "  to its state's publish")
"""The figures of a batch: each callback whole, and from its start to its publish."""


class Kept:
    """A publisher stand-in: keeps the last sample published (serialised, as the loop's
    nodes publish it) and when it was published (``time.perf_counter_ns``)."""

    def __init__(self) -> None:
        self.msg: Any = None
        self.t_ns = 0

    def publish(self, msg: Any) -> None:
        self.t_ns = time.perf_counter_ns()
        self.msg = msg


def build(config: Path) -> tuple[Any, Any, Any, Kept, Kept]:
    """The three nodes on one context, the bridge active with its first state published;
    returns (context, controller, bridge, states, commands)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode
    from hardware_bridge.bridge_node import BridgeNode

    context = rclpy.Context()
    rclpy.init(context=context)
    args = {"context": context, "cli_args": ["--ros-args", "--params-file", str(config)]}
    planner = PlannerNode(**args)
    controller = ControllerNode(**args, parameter_overrides=[
        Parameter("node.trigger", value="state")])
    bridge = BridgeNode(**args, parameter_overrides=[
        Parameter("backend.sim.real_time_factor", value=0.0),
        Parameter("backend.sim.at_end", value="run_on")])
    executor = SingleThreadedExecutor(context=context)
    for node in (planner, controller, bridge):
        executor.add_node(node)
    if bridge.trigger_configure() != TransitionCallbackReturn.SUCCESS:
        raise SystemExit(f"bridge_node did not configure: {bridge.configure_error}")
    deadline = time.monotonic() + 10.0
    while (not controller.core.tables or bridge.runs.latest is None) \
            and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if not controller.core.tables or bridge.runs.latest is None:
        raise SystemExit("the planner's table did not reach both nodes within 10 s")
    states, commands = Kept(), Kept()
    bridge.state_pub = states
    controller.commands.publisher = commands
    if bridge.trigger_activate() != TransitionCallbackReturn.SUCCESS:
        raise SystemExit("bridge_node did not activate")
    executor.remove_node(planner)
    planner.destroy_node()
    return context, controller, bridge, states, commands


def cache_thrasher() -> Callable[[], None]:
    """What runs between two DDS messages, roughly: something else's data through the CPU's
    caches (16 MB of floats summed, a value in each of a list of 20000 dicts updated),
    untimed."""
    import numpy as np

    block = np.ones(2_000_000)
    records = [{"k": i, "v": float(i)} for i in range(20_000)]

    def thrash() -> None:
        block.sum()
        for r in records:
            r["v"] += 1.0

    return thrash


def batch(controller: Any, bridge: Any, states: Kept, commands: Kept, steps: int,
          between: Callable[[], None] | None = None) -> dict[str, list[int]]:
    """``steps`` loops closed by hand; the ns each controller and bridge callback took, and
    from its start to its publish of the loop's message (what the other side waits for;
    ``between``, if given, runs untimed before each callback)."""
    on_state, on_command = controller._on_state, bridge._on_command
    clock = time.perf_counter_ns
    ns = {name: [0] * steps for name in FIGURES}
    control, control_out, bridge_in, bridge_out = (ns[name] for name in FIGURES)
    for k in range(steps):
        if between is not None:
            between()
        t0 = clock()
        on_state(states.msg)
        t1 = clock()
        if between is not None:
            between()
        t2 = clock()
        on_command(commands.msg)
        t3 = clock()
        control[k], control_out[k] = t1 - t0, commands.t_ns - t0
        bridge_in[k], bridge_out[k] = t3 - t2, states.t_ns - t2
    if bridge.bridge.fault is not None:
        raise SystemExit(f"the bridge tripped during the batch: {bridge.bridge.fault}")
    return ns


def profile(controller: Any, bridge: Any, states: Kept, commands: Kept, steps: int) -> None:
    """One batch under cProfile per callback: the top functions by own time."""
    for name, first in (("controller_node._on_state", True),
                        ("bridge_node._on_command", False)):
        prof = cProfile.Profile()
        for _ in range(steps):
            if first:
                prof.runcall(controller._on_state, states.msg)
                bridge._on_command(commands.msg)
            else:
                controller._on_state(states.msg)
                prof.runcall(bridge._on_command, commands.msg)
        print(f"\n{name}, {steps} calls under cProfile (its overhead inflates every figure):")
        pstats.Stats(prof).sort_stats("tottime").print_stats(14)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--batches", type=int, default=7)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--cold", action="store_true",
                        help="thrash the CPU's caches before each callback (cache_thrasher)")
    parser.add_argument("--config", type=Path, default=REPO / "config" / "simulation_1khz.yaml")
    args = parser.parse_args()
    keep_dds_local()
    import rclpy

    import contour_control

    context, controller, bridge, states, commands = build(args.config)
    try:
        batch(controller, bridge, states, commands, args.steps)  # warm-up: kernels, caches
        between = cache_thrasher() if args.cold else None
        medians: dict[str, list[tuple[float, float]]] = {name: [] for name in FIGURES}
        for _ in range(args.batches):
            figures = batch(controller, bridge, states, commands, args.steps, between)
            for name, values in figures.items():
                medians[name].append((statistics.median(values),
                                      statistics.quantiles(values, n=100)[98]))
        print(f"{Path(contour_control.__file__).parent.parent}: {args.batches} batches of "
              f"{args.steps} loops{', caches thrashed before each call' if args.cold else ''}"
              f", load average {os.getloadavg()[0]:.2f}")
        print("per call [us]              median (best batch)  p99 (that batch)  "
              "medians of all batches")
        for name, rounds in medians.items():
            best = min(rounds)
            print(f"{name:27s} {best[0] / 1e3:8.1f}             {best[1] / 1e3:8.1f}"
                  f"          {', '.join(f'{m[0] / 1e3:.1f}' for m in rounds)}")
        if args.profile:
            profile(controller, bridge, states, commands, args.steps)
    finally:
        controller.destroy_node()
        bridge.destroy_node()
        rclpy.shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
