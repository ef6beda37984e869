"""composed_node: controller and backend in one process, in a dedicated loop thread.

No DDS inside the loop: :class:`~contour_control.nodes.loop.ControlLoop` reads the backend,
runs :class:`ControlCore` and writes the torque through the safety layer at ``loop.rate_hz``
against absolute deadlines, optionally with SCHED_FIFO,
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
from typing import Any

import rclpy.time
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from contour_control.control.factory import ControllerConfig
from contour_control.model.two_link import ModelError
from contour_control.nodes import ros_common as rc
from contour_control.nodes.control_core import ControlCore
from contour_control.nodes.loop import ControlLoop
from contour_control.nodes.param_files import ParameterSources
from contour_control.nodes.reference_table import decode, encode, plan_samples
from contour_control.params import (
    COMPOSED_NODE,
    CONTROLLER_GROUPS,
    Config,
    controller_config,
    load_config,
)
from contour_control.schema import ConfigError
from hardware_bridge.backends import make_backend
from hardware_bridge.backends.base import BackendError
from hardware_bridge.bridge import Bridge
from hardware_bridge.config import BACKEND_TYPES
from hardware_bridge.safety import SafetyLayer


def controller_file_values(config: Config) -> dict[str, Any]:
    """The control groups' parameters of a loaded file's ``controller_node`` section (what
    composed_node declares with the file's values), by dotted name; not controller_node's
    own ``node.*`` settings, which composed_node has its own of."""
    names = {e.name for g in CONTROLLER_GROUPS for e in g.entries}
    return {k: v for k, v in config.sections["controller_node"].values.items() if k in names}


def build_loop(config: Config, controller: ControllerConfig, model_error: ModelError,
               decimation: int, at_end: str = "") -> ControlLoop:
    """Everything of the composed loop from a loaded parameter file and the (possibly
    overridden) controller parameters (raises ConfigError); ``at_end`` replaces the file's
    ``backend.sim.at_end`` (lockstep simulated plant only)."""
    arm = config.arm.params
    table = encode(plan_samples(config.planner, arm, config.source))
    period = config.loop.period_s
    core = ControlCore(controller, model_error.apply(arm), arm, period)
    core.set_reference(decode(table.labels, table.sizes, table.data))
    bridge_cfg = config.bridge
    bridge = Bridge(make_backend(bridge_cfg), SafetyLayer(bridge_cfg.safety, bridge_cfg.arm))
    if bridge_cfg.mode != "lockstep":
        return ControlLoop(bridge, core, period, decimation)
    reference = core.reference
    assert reference is not None
    end_ns = round((reference.duration_s + bridge_cfg.sim.hold_s) * 1e9)
    return ControlLoop(bridge, core, period, decimation, at_end or bridge_cfg.sim.at_end,
                       end_ns)


WATCH_PERIOD_S = 0.1
"""How often the executor checks the loop thread [s]."""


class ComposedNode(Node):
    """See the module docstring; ``kwargs`` go to ``rclpy.node.Node``."""

    def __init__(self, node_name: str = "composed_node",
                 sources: ParameterSources | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        source = rc.parameter_sources(node_name, sources, kwargs)
        given = rc.overrides(self)
        config_file = given.get("config_file")
        if not isinstance(config_file, str) or not config_file:
            raise ConfigError(source("config_file"), "config_file", "missing (the parameter "
                              "file with the planner_node, controller_node and bridge_node "
                              "sections)")
        backend_type = given.get("node.backend_type") or None
        if backend_type is not None and backend_type not in BACKEND_TYPES:
            raise ConfigError(source("node.backend_type"), "node.backend_type", f"must be one "
                              f"of {list(BACKEND_TYPES)}, got {backend_type!r}")
        self.config = load_config(config_file, backend_type)
        self.executor_kind = self.config.loop.executor
        self.params = rc.NodeParameters(self, COMPOSED_NODE, source, controller_config,
                                        self._apply_gains, controller_file_values(self.config))
        settings = self.params["node"]
        controller, model_error = self.params.prepared
        try:
            self.loop = build_loop(self.config, controller, model_error,
                                   settings.monitor_decimation, settings.at_end)
        except (BackendError, OSError) as exc:
            raise rc.StartError(f"{self.config.bridge.backend_type} backend did not start: "
                                f"{exc}") from exc
        self.joint_names = list(self.config.arm.joint_names)
        self.state_pub = rc.watched_publisher(self, JointState, "/joint_states", rc.MONITOR_QOS)
        # monitoring copy of the applied command, in the node's namespace: never on the
        # actuation topic, where a bridge or a ros2_control rig would apply it
        self.command_pub = rc.watched_publisher(self, Float64MultiArray, "~/commands",
                                                rc.MONITOR_QOS)
        self.command_copy = rc.RowPublisher(self.command_pub, self.joint_names)
        self.monitor = rc.MonitorPublishers(self)
        self.diag_pub = rc.watched_publisher(self, rc.DiagnosticArray, "/diagnostics",
                                            rc.DIAGNOSTICS_DEPTH)
        self.create_timer(self.loop.period_s * self.loop.decimation, self._drain)
        self.create_timer(settings.diagnostics_period_s, self._publish_diagnostics,
                          clock=rc.steady_clock())
        self.create_timer(WATCH_PERIOD_S, self._watch, clock=rc.steady_clock())
        self._warned = 0
        self._fault_logged: str | None = None
        self._completion_logged = False
        self._runs_seen = 1
        self.requested_exit: int | None = None
        duration = settings.duration_s
        max_cycles = round(duration / self.loop.period_s) if duration > 0 else 0
        try:  # last: nothing after it can fail and leave the backend enabled without a loop
            self.loop.open()
        except (BackendError, OSError) as exc:
            self.loop.bridge.stop()
            raise rc.StartError(f"{self.config.bridge.backend_type} backend did not start: "
                                f"{exc}") from exc
        self.loop.start(settings.realtime, settings.priority, settings.cpu, max_cycles)
        self.get_logger().info(
            f"loop at {1.0 / self.loop.period_s:g} Hz, {self.loop.core.config.type}, "
            f"{self.config.bridge.backend_type} backend enabled")

    def _apply_gains(self, prepared: tuple[ControllerConfig, ModelError], names: set[str]
                     ) -> None:
        """After an accepted ``ros2 param set``: hand the new gains to the loop thread."""
        self.loop.decimation = self.params["node"].monitor_decimation
        if any(not n.startswith("node.") for n in names):
            self.loop.request_gains(prepared[0])
            self.get_logger().info(f"gains updated: {sorted(names)}")

    def _drain(self) -> None:
        for warning in self.loop.warnings[self._warned:]:
            self.get_logger().warning(warning)
        self._warned = len(self.loop.warnings)
        while self.loop.monitor:
            sample, out = self.loop.monitor.popleft()
            if not sample.valid:
                continue  # not fresh (as bridge_node: not published as a state)
            msg = JointState()  # stamped with the sample time, as the monitoring values are
            msg.header.stamp = rclpy.time.Time(nanoseconds=round(sample.t * 1e9)).to_msg()
            msg.name = self.joint_names
            msg.position = [float(x) for x in sample.position_rad]
            msg.velocity = [float(x) for x in sample.velocity_rad_s]
            msg.effort = [float(x) for x in sample.effort_nm]
            self.state_pub.publish(msg)
            if out is not None:
                self.command_copy.publish(out.tau)
                self.monitor.publish(out)

    def _watch(self) -> None:
        """Report what the loop thread cannot: a latched fault once (ERROR, with the
        figure), a repeated run, the loop's end (an error: exit 1; its duration over:
        exit 0; a paused run: logged, the node stays up)."""
        fault = self.loop.bridge.fault
        if fault and fault != self._fault_logged:
            self._fault_logged = fault
            self.get_logger().error(f"fault latched, zero torque: {fault}")
        if self.loop.runs != self._runs_seen:
            self._runs_seen = self.loop.runs
            self.get_logger().info(f"run {self.loop.runs - 1} complete; repeating: run "
                                   f"{self.loop.runs} from the initial state")
        if self.loop.running or self.requested_exit is not None:
            return
        if self.loop.error:
            self.get_logger().error(f"control loop ended: {self.loop.error}; the backend is "
                                    "at zero torque, disabled and closed")
            self.requested_exit = rc.EXIT_FAILURE
        elif self.loop.completed:
            if not self._completion_logged:
                self._completion_logged = True
                self.get_logger().info(
                    f"run {self.loop.runs} complete after {self.loop.stats.cycles} cycles "
                    "(the reference plus backend.sim.hold_s): paused at zero torque, backend "
                    "disabled; Ctrl-C to exit")
        else:
            self.get_logger().info(f"control loop done after {self.loop.stats.cycles} cycles "
                                   "(node.duration_s)")
            self.requested_exit = rc.EXIT_CLEAN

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
