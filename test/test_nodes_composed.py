"""composed_node as a ROS node (rclpy, in-process executor) on the simulated plant with
config/simulation_1khz.yaml: the loop thread drives the plant, the monitoring topics come
at the configured decimated rate, gains change at runtime as on controller_node, and
destroying the node stops the loop with zero torque."""

from __future__ import annotations

import re
import time
from itertools import pairwise
from typing import Any

import pytest


def test_composed_node_runs_monitors_takes_gains_and_stops_at_zero_torque(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc
    from contour_control.nodes.composed_node import ComposedNode
    from contour_control.nodes.ros_common import MONITOR_CONTOUR

    spin = ros_helpers.spin_until
    decimation = 10
    node = ComposedNode(context=rclpy_context, parameter_overrides=[
        Parameter("config_file", value=str(ros_helpers.SIM_1KHZ))])  # its default decimation
    ros_executor.add_node(node)
    probe = rclpy.create_node("composed_probe", context=rclpy_context)
    ros_executor.add_node(probe)
    states: list[tuple[float, list[float]]] = []
    contour: list[tuple[float, Any]] = []
    probe.create_subscription(JointState, "/joint_states",
                              lambda m: states.append((time.monotonic(), list(m.effort))),
                              rc.MONITOR_QOS)
    probe.create_subscription(Float64MultiArray, "/composed_node/contour_error",
                              lambda m: contour.append((time.monotonic(), m)), rc.MONITOR_QOS)
    copies: list[Any] = []
    actuation: list[Any] = []  # the split bridge's command topic: composed must stay off it
    probe.create_subscription(Float64MultiArray, "/composed_node/commands", copies.append,
                              rc.MONITOR_QOS)
    probe.create_subscription(Float64MultiArray, "/effort_controller/commands",
                              actuation.append, rc.CONTROL_QOS)

    loop = node.loop
    period_s = loop.period_s
    assert period_s == 1e-3  # loop.rate_hz of the file
    assert spin(ros_executor, lambda: len(contour) >= 20, 30.0), "no ~/contour_error"
    assert loop.running and loop.error is None
    label = contour[-1][1].layout.dim[0].label
    assert label == ",".join(MONITOR_CONTOUR)

    # decimated by the configured factor: the step counts of the monitoring samples are
    # multiples of it (the stamp and step lead every message, in the label's order)
    steps = [m.data[1] for _, m in contour]
    stamps = [m.data[0] for _, m in contour]
    assert all(k % decimation == 0 for k in steps) and steps == sorted(steps)
    for (a, b), (u, v) in zip(pairwise(steps), pairwise(stamps)):
        assert v - u == pytest.approx((b - a) * period_s, rel=1e-9)  # one period a step
    # torques flow: the controller's torque is applied to the plant
    assert any(abs(e) > 0.0 for _, eff in states for e in eff)
    assert loop.core.counters.steps > 0 and loop.bridge.fault is None
    assert copies and actuation == []

    # a gain change: validated, then swapped in by the loop thread
    before = loop.core.config
    result = node.set_parameters([Parameter("antsmc.xi", value=1000.0)])[0]
    assert result.successful, result.reason
    assert spin(ros_executor, lambda: loop.core.counters.gain_updates == 1, 5.0)
    assert loop.core.config.antsmc.xi == 1000.0 and before.antsmc.xi != 1000.0
    # rejected: the reason names the key, the gains in force stay
    in_force = loop.core.config
    result = node.set_parameters([Parameter("surface.alpha", value=4)])[0]
    assert not result.successful and "surface.alpha" in result.reason
    result = node.set_parameters([Parameter("controller.type", value="pid")])[0]
    assert not result.successful  # read-only: structural
    spin(ros_executor, lambda: False, 0.1)
    assert loop.core.config is in_force and loop.core.counters.gain_updates == 1
    # the monitoring decimation is a runtime parameter of the loop
    assert node.set_parameters([Parameter("node.monitor_decimation", value=20)])[0].successful
    assert loop.decimation == 20

    # destroying the node stops the loop; the backend ends at zero torque, disabled, closed
    ros_executor.remove_node(node)
    node.destroy_node()
    assert not loop.running
    backend = loop.bridge.backend
    assert not backend.enabled and not backend._open
    assert backend.rig.command_nm == (0.0, 0.0)
    cycles = loop.stats.cycles
    time.sleep(0.05)
    assert loop.stats.cycles == cycles


def test_composed_node_rejects_a_file_value_of_the_wrong_type(
        rclpy_context: Any, tmp_path: Any, ros_helpers: Any) -> None:
    """controller_node refuses `ccc.kp: 5000` (an integer for a double) at start-up: so must
    composed_node, which declares the same parameters from its config file (rclpy would
    otherwise type the parameter as an integer and reject every later double set)."""
    import pytest
    from rclpy.parameter import Parameter

    from contour_control.nodes.composed_node import ComposedNode
    from contour_control.params import ConfigError

    bad = tmp_path / "int_gain.yaml"
    text, count = re.subn(r"(\n\s+ccc:[^\n]*\n\s+kp: )[^\s#]+", r"\g<1>5000",
                          ros_helpers.SIM_1KHZ.read_text())
    assert count == 1
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"ccc\.kp"):
        ComposedNode(context=rclpy_context,
                     parameter_overrides=[Parameter("config_file", value=str(bad))])
