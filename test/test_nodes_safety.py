"""The safety layer as deployed, over DDS (planner, controller and bridge in one executor on
the simulated plant, lockstep) and in the composed loop: a plant pushed off the path trips
within one cycle of crossing the bound, with zero torque, a latched fault and the figure in
the message; a second command source trips it; a bridge at another rate than the
controller's nominal one reproduces contour-sim at the bridge's rate."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contour_control.params import load_config
from contour_control.runs import run_one

SIM_1KHZ = Path(__file__).resolve().parents[1] / "config" / "simulation_1khz.yaml"
PUSHED = {  # the paper's scenario with a fault ten times the paper's on joint 1 at 0.3 s
    "fault.magnitude_scale": [10.0, 0.0], "fault.onset_time_s": [0.3, 0.3],
    "safety.following_error_rad": [0.7, 1.5], "safety.contour_error_m": 0.12,
}


def _split_nodes(executor: Any, context: Any, helpers: Any, bridge_values: dict[str, Any],
                 controller_values: dict[str, Any] | None = None) -> tuple[Any, Any, list]:
    """Planner, controller and bridge (lockstep, activated) and the states seen over DDS:
    (stamp ns, q, effort)."""
    from rclpy.lifecycle import TransitionCallbackReturn
    from sensor_msgs.msg import JointState

    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode
    from contour_control.nodes.ros_common import CONTROL_QOS
    from hardware_bridge.bridge_node import BridgeNode

    planner = PlannerNode(**helpers.node_kwargs(context))
    controller = ControllerNode(**helpers.node_kwargs(context, use_sim_time=True,
                                                      **(controller_values or {})))
    bridge = BridgeNode(**helpers.node_kwargs(context, **bridge_values))
    for node in (planner, controller, bridge):
        executor.add_node(node)
    states: list[tuple[int, list[float], list[float]]] = []
    controller.create_subscription(
        JointState, "/joint_states",
        lambda m: states.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                 list(m.position), list(m.effort))), CONTROL_QOS)
    assert helpers.spin_until(executor, lambda: controller.core.reference is not None
                              and bridge.runs.latest is not None, 10.0)
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    return controller, bridge, states


def _beyond(config: Any, q: Any, ref: Any) -> bool:
    """The state ``q`` [rad] is past a safety bound against the reference sample ``ref``
    (computed here from the kinematics, not by the safety layer)."""
    from contour_control.contour import contour_error
    from contour_control.model.two_link import forward_kinematics

    bound = config.safety.following_error_rad
    eps = contour_error(*forward_kinematics(config.arm, q[0], q[1]), ref)[0]
    return (abs(q[0] - ref.q1) > bound[0] or abs(q[1] - ref.q2) > bound[1]
            or abs(eps) > config.safety.contour_error_m)


FAULT = re.compile(r"(following error: joint \d q - q_d = (-?[0-9.]+) rad|contour error "
                   r"(-?[0-9.]+) m)"
                   r" \(bound ([0-9.]+)\)")


def test_a_plant_pushed_off_the_path_trips_within_one_cycle_over_dds(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    _, bridge, states = _split_nodes(ros_executor, rclpy_context, ros_helpers,
                                     PUSHED)
    period_ns = round(bridge.config.period_s * 1e9)
    from contour_control.nodes.bridge_core import WATCH_FRACTION

    # unpaced lockstep: the cycle timer only watches the silence, 1/20 of the timeout apart
    assert bridge._timer.timer_period_ns == round(
        WATCH_FRACTION * bridge.config.sim.lockstep_timeout_s * 1e9) > period_ns
    assert ros_helpers.spin_until(ros_executor, lambda: bridge.bridge.fault is not None, 60.0)
    assert bridge._timer.timer_period_ns == period_ns  # tripped: the plant on the wall clock
    m = FAULT.fullmatch(bridge.bridge.fault)
    assert m, bridge.bridge.fault
    figure = float(m.group(2) or m.group(3))
    assert abs(figure) > float(m.group(4))
    ros_helpers.spin_until(ros_executor, lambda: False, 0.3)
    # the state that crossed the bound (by the states seen over DDS and the plan) is the
    # first with zero torque after it: the effort of a state is the torque applied over the
    # period before it
    table, t0 = bridge.runs.table, bridge.runs.tag.t0_ns
    run = [s for s in states if s[0] >= t0]
    first = next(i for i, (ns, q, _) in enumerate(run)
                 if _beyond(bridge.config, q, table.sample((ns - t0) * 1e-9)))
    assert first > 100 and all(any(e != 0.0 for e in eff) for _, _, eff in run[1:first + 1])
    assert all(eff == [0.0, 0.0] for _, _, eff in run[first + 1:])
    assert len(run) > first + 1 and not bridge.bridge.backend.enabled
    counters = bridge.bridge.safety.counters
    assert counters.following_error_trips + counters.contour_error_trips == 1


def test_a_plant_pushed_off_the_path_trips_in_the_composed_loop(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any, tmp_path: Path) -> None:
    import yaml
    from rclpy.parameter import Parameter

    from contour_control.nodes.composed_node import ComposedNode
    from contour_control.reference import sample_of
    from contour_control.schema import nest

    data = yaml.safe_load(SIM_1KHZ.read_text())
    section = data["bridge_node"]["ros__parameters"]
    for key, value in nest(PUSHED).items():
        section[key].update(value)
    path = tmp_path / "pushed.yaml"
    path.write_text(yaml.safe_dump(data))
    node = ComposedNode(context=rclpy_context, parameter_overrides=[
        Parameter("config_file", value=str(path))])
    ros_executor.add_node(node)
    bridge = node.loop.bridge
    cycles: list[tuple[Any, Any, tuple[float, float]]] = []  # (state, reference, applied)
    apply = bridge.apply

    def recording_apply(t_s: float, ref: Any = None) -> tuple[float, float]:
        tau = apply(t_s, ref)  # ref: the table's lookup buffer, read now
        cycles.append((bridge.last_sample, None if ref is None else sample_of(ref), tau))
        return tau

    bridge.apply = recording_apply  # the loop thread looks it up every cycle
    assert ros_helpers.spin_until(ros_executor, lambda: bridge.fault is not None, 60.0)
    assert FAULT.fullmatch(bridge.fault), bridge.fault
    ros_helpers.spin_until(ros_executor, lambda: False, 0.2)
    with_ref = [(s, r, tau) for s, r, tau in cycles if r is not None]
    first = next(i for i, (s, r, _) in enumerate(with_ref)
                 if _beyond(node.config.bridge, s.position_rad, r))
    assert first > 100 and all(tau != (0.0, 0.0) for _, _, tau in with_ref[:first])
    after = cycles[cycles.index(with_ref[first]):]
    assert len(after) > 1 and all(tau == (0.0, 0.0) for _, _, tau in after)
    assert not bridge.backend.enabled


def test_a_second_command_source_trips_the_bridge_naming_both(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc

    controller, bridge, _ = _split_nodes(ros_executor, rclpy_context, ros_helpers, {})
    assert ros_helpers.spin_until(ros_executor, lambda: controller.commands_sent > 50, 30.0)
    assert bridge.bridge.fault is None
    rogue = rclpy.create_node("rogue_controller", context=rclpy_context)
    ros_executor.add_node(rogue)
    rogue.create_publisher(Float64MultiArray, "/effort_controller/commands", rc.COMMAND_QOS)
    assert ros_helpers.spin_until(ros_executor, lambda: bridge.bridge.fault is not None, 10.0)
    assert bridge.bridge.fault == ("2 command sources on /effort_controller/commands: "
                                   "/controller_node, /rogue_controller")
    assert bridge.bridge.last_applied == (0.0, 0.0) and not bridge.bridge.backend.enabled


@pytest.mark.parametrize("rate_hz", [500.0])
def test_a_bridge_at_another_rate_matches_contour_sim_at_that_rate(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any, rate_hz: float) -> None:
    """The bridge at 500 Hz, the controller's nominal rate left at 1 kHz: the controller
    integrates over the measured 2 ms, so every state equals contour-sim's at 2 ms."""
    config = load_config(SIM_1KHZ)
    period = 1.0 / rate_hz
    sim = replace(config.simulation, duration_s=1.0, control_period_s=period,
                  integration_step_s=period / 10, log_period_s=period)
    reference = run_one(config, "raw", config.controller.type, sim).result
    controller, bridge, states = _split_nodes(
        ros_executor, rclpy_context, ros_helpers, {"loop.rate_hz": rate_hz})
    assert bridge.config.rate_hz == rate_hz and controller.period_s == 1e-3
    steps = len(reference.t) - 1
    assert ros_helpers.spin_until(ros_executor,
                                  lambda: bridge.sequencer.counters.steps >= steps, 60.0)
    seen = {ns: q for ns, q, _ in states if ns <= round(sim.duration_s * 1e9)}
    compared = 0
    for k, t in enumerate(reference.t):
        ns = round(t * 1e9)
        if ns in seen:
            np.testing.assert_allclose(seen[ns], reference.q[k], rtol=1e-9, atol=1e-12)
            compared += 1
    assert compared > 0.5 * len(reference.t) and controller.core.counters.dt_clamped == 0
