"""composed_node: controller and backend in one process, in a dedicated loop thread.

No DDS inside the loop: :class:`~contour_control.nodes.loop.ControlLoop` reads the backend,
runs :class:`ControlCore` and writes the torque through the safety layer at ``node.rate_hz``
(default ``backend.rate_hz``) against absolute deadlines, optionally with SCHED_FIFO,
mlockall and CPU pinning (``node.realtime``; each that fails is logged as a warning and the
loop runs anyway). The node publishes the same monitoring topics as the split setup,
decimated by ``node.monitor_decimation``, from the executor thread: the loop only appends
to a bounded deque and never blocks on ROS. All settings come from ``config_file`` (the
ROS 2 parameter file of the split setup: its planner_node, controller_node and bridge_node
sections). The controller_node parameters (gains) are also declared on this node, with the
file's values, and change at runtime as on controller_node: validated by the lead's loader
(a rejected change keeps the old gains and says why), then handed to the loop thread, which
swaps them in at the start of its next cycle.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from contour_control.nodes import parameters as schema
from contour_control.nodes import ros_common as rc
from contour_control.nodes.control_core import ControlCore
from contour_control.nodes.loop import ControlLoop
from contour_control.nodes.parameters import load_controller_values
from contour_control.nodes.reference_table import decode, encode, plan_samples
from contour_control.params import ConfigError, load_config, node_parameters, read_yaml
from hardware_bridge.backends import make_backend
from hardware_bridge.bridge import Bridge
from hardware_bridge.config import BACKEND_TYPES, load_bridge_file
from hardware_bridge.safety import SafetyLayer

SOURCE = "composed_node parameters"


def controller_file_values(config_file: str) -> dict[str, Any]:
    """The ``controller_node`` parameters of ``config_file``, by dotted name."""
    section = node_parameters(read_yaml(config_file), "controller_node", config_file)
    return schema.subset(schema.flatten(section.data), schema.CONTROLLER_PARAMS)


def build_loop(config_file: str, rate_hz: float, decimation: int,
               controller_values: dict[str, Any] | None = None,
               backend_type: str = "") -> ControlLoop:
    """Everything of the composed loop from one parameter file (raises ConfigError).

    ``controller_values`` (dotted ``controller_node`` parameters) replace the file's
    controller section when given; ``backend_type`` (non-empty) its ``backend.type``.
    """
    config = load_config(config_file)
    bridge_cfg = load_bridge_file(config_file)
    if backend_type:
        if backend_type not in BACKEND_TYPES:
            raise ConfigError(SOURCE, "node.backend_type", f"must be one of {BACKEND_TYPES}")
        bridge_cfg = replace(bridge_cfg, backend_type=backend_type)
    arm = config.arm.params
    table = encode(plan_samples(config.planner_section, config.source, arm))
    period = 1.0 / (rate_hz if rate_hz > 0.0 else bridge_cfg.rate_hz)
    controller, model = config.controller, config.control_model
    if controller_values is not None:
        controller, model_error = load_controller_values(controller_values, config_file)
        model = model_error.apply(arm)
    core = ControlCore(controller, model, arm, period)
    core.set_reference(decode(table.labels, table.sizes, table.data))
    bridge = Bridge(make_backend(bridge_cfg), SafetyLayer(bridge_cfg.safety, bridge_cfg.arm))
    return ControlLoop(bridge, core, period, decimation)


class ComposedNode(Node):
    """See the module docstring; ``kwargs`` go to ``rclpy.node.Node``."""

    def __init__(self, node_name: str = "composed_node", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.values = rc.declare(self, schema.COMPOSED_NODE_PARAMS, SOURCE)
        v = self.values
        self.values.update(rc.declare(self, schema.CONTROLLER_PARAMS, SOURCE,
                                      controller_file_values(v["config_file"])))
        self.loop = build_loop(v["config_file"], v["node.rate_hz"], v["node.monitor_decimation"],
                               schema.subset(v, schema.CONTROLLER_PARAMS),
                               v["node.backend_type"])
        self.joint_names = list(load_config(v["config_file"]).arm.joint_names)
        self.state_pub = self.create_publisher(JointState, "/joint_states", rc.MONITOR_QOS)
        # monitoring copy of the applied command, in the node's namespace: never on the
        # actuation topic, where a bridge or a ros2_control rig would apply it
        self.command_pub = self.create_publisher(Float64MultiArray, "~/commands",
                                                 rc.MONITOR_QOS)
        self.monitor = rc.MonitorPublishers(self)
        self.diag_pub = self.create_publisher(rc.DiagnosticArray, "/diagnostics", 10)
        self.create_timer(self.loop.period_s * self.loop.decimation, self._drain)
        self.create_timer(v["node.diagnostics_period_s"], self._publish_diagnostics)
        duration = v["node.duration_s"]
        max_cycles = round(duration / self.loop.period_s) if duration > 0 else 0
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.loop.start(v["node.realtime"], v["node.priority"], v["node.cpu"], max_cycles)
        self.get_logger().info(
            f"loop at {1.0 / self.loop.period_s:g} Hz, {self.loop.core.config.type}")
        self._warned = 0

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        return rc.check_controller(self.values, params, SOURCE)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self.values = rc.overlay(self.values, params)
        names = {p.name for p in params}
        config = schema.controller_update(self.values, names, SOURCE)
        if config is not None:
            self.loop.request_gains(config)
            self.get_logger().info(f"gains updated: {sorted(names)}")
        self.loop.decimation = max(1, int(self.values["node.monitor_decimation"]))

    def _drain(self) -> None:
        for warning in self.loop.warnings[self._warned:]:
            self.get_logger().warning(warning)
        self._warned = len(self.loop.warnings)
        while self.loop.monitor:
            sample, out = self.loop.monitor.popleft()
            if not sample.valid:
                continue  # not fresh (as bridge_node: not published as a state)
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.name = self.joint_names
            msg.position = [float(x) for x in sample.position_rad]
            msg.velocity = [float(x) for x in sample.velocity_rad_s]
            msg.effort = [float(x) for x in sample.effort_nm]
            self.state_pub.publish(msg)
            if out is not None:
                self.command_pub.publish(rc.multiarray(self.joint_names, out.tau))
                self.monitor.publish(out)

    def _publish_diagnostics(self) -> None:
        s = self.loop.stats
        bridge = self.loop.bridge
        fault = bridge.fault
        level = rc.ERROR if (fault and self.loop.running) or self.loop.error else rc.OK
        message = self.loop.error or fault or ("running" if self.loop.running else "stopped")
        values: dict[str, Any] = {
            "running": self.loop.running, "cycles": s.cycles, "overruns": s.overruns,
            "max_lateness_s": s.max_lateness_s, "cycles_without_command": s.no_command,
            "fault": fault or "", "loop_error": self.loop.error or "",
            "gain_updates": self.loop.core.counters.gain_updates,
        }
        values.update({f"safety.{k}": n for k, n in bridge.safety.counters.as_dict().items()})
        values.update({f"backend.{k}": n for k, n in bridge.backend.counters.as_dict().items()})
        status = rc.status(f"{self.get_name()}: loop", level, message, values)
        self.diag_pub.publish(rc.diagnostics(self, [status]))

    def destroy_node(self) -> None:
        self.loop.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """``ros2 run contour_control composed_node --ros-args -p config_file:=<yaml>``."""
    return rc.run_node(ComposedNode, "composed_node", args)


if __name__ == "__main__":
    sys.exit(main())
