"""controller_node: the configured controller between /joint_states and the torque command.

A thin rclpy shell over :class:`~contour_control.nodes.control_core.ControlCore`: it turns
JointState samples (taken serialised, :mod:`~contour_control.nodes.wire`) into (q, dq)
with :class:`JointStateMapper`, runs one step on every new state (``node.trigger: state``)
or on a timer (``timer``), and publishes the torques on ``/effort_controller/commands``
(serialised) plus the monitoring topics. Gains are runtime parameters:
a change is validated by the lead's loader (rejected with its message, old gains kept) and
applied after it is accepted. Interfaces: docs/interfaces.md.
"""

from __future__ import annotations

import sys
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from contour_control.control.factory import ControllerConfig
from contour_control.model.two_link import ModelError
from contour_control.nodes import ros_common as rc
from contour_control.nodes.control_core import ControlCore, StepOutput
from contour_control.nodes.joint_input import HOLD_PLAN, MALFORMED, JointStateMapper, RunTag
from contour_control.nodes.param_files import ParameterSources
from contour_control.nodes.reference_table import ReferenceTableError, decode
from contour_control.nodes.wire import JointStateReader, WireError
from contour_control.params import CONTROLLER_NODE, controller_config

REFERENCE_TOPIC = "/planner_node/reference"
COMMAND_TOPIC = "/effort_controller/commands"
STATE_TOPIC = "/joint_states"


class ControllerNode(Node):
    """See the module docstring; ``kwargs`` go to ``rclpy.node.Node`` (context, overrides);
    ``sources`` are its parameter files (default: the ``--params-file`` of ``cli_args``)."""

    def __init__(self, node_name: str = "controller_node",
                 sources: ParameterSources | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.params = rc.NodeParameters(
            self, CONTROLLER_NODE, rc.parameter_sources(node_name, sources, kwargs),
            controller_config, self._apply_gains)
        self.arm = self.params["arm"]
        config, model_error = self.params.prepared
        settings = self.params["node"]
        self.period_s = self.params["loop"].period_s
        self.executor_kind = self.params["loop"].executor
        self.core = ControlCore(config, model_error.apply(self.arm.params), self.arm.params,
                                self.period_s)
        self.mapper = JointStateMapper(self.arm.joint_names)
        self._states = JointStateReader()
        """Reads the serialised states (the layout of the bridge's run kept)."""
        self.decimation = settings.monitor_decimation
        self.reference_errors = 0
        self.commands_sent = 0
        self._latest: tuple[int, tuple[float, float], tuple[float, float],
                            RunTag | None] | None = None
        self._warned_stale = self._warned_failure = False
        self._fresh = False
        self._answered: StepOutput | None = None
        """The last step answered (a lockstep resend is answered with the same object)."""
        self._frame: str | None = None
        self._run: RunTag | None = None
        self.stale_ticks = 0
        self._state_triggered = settings.trigger == "state"

        self.endpoints = rc.Endpoints(self)
        self.command_pub = self.create_publisher(
            Float64MultiArray, COMMAND_TOPIC, rc.COMMAND_QOS,
            event_callbacks=self.endpoints.publishing(COMMAND_TOPIC))
        self.commands = rc.CommandPublisher(self.command_pub, self.arm.joint_names)
        self.monitor = rc.MonitorPublishers(self)
        self.diag_pub = rc.watched_publisher(self, rc.DiagnosticArray, "/diagnostics",
                                            rc.DIAGNOSTICS_DEPTH)
        self.create_subscription(JointState, STATE_TOPIC, self._on_state, rc.CONTROL_QOS,
                                 event_callbacks=self.endpoints.subscribing(STATE_TOPIC),
                                 raw=True)  # taken serialised: contour_control.nodes.wire
        self.create_subscription(Float64MultiArray, REFERENCE_TOPIC, self._on_reference,
                                 rc.REFERENCE_QOS,
                                 event_callbacks=self.endpoints.subscribing(REFERENCE_TOPIC))
        if not self._state_triggered:
            self.create_timer(self.period_s, self._on_timer)
        self.create_timer(settings.diagnostics_period_s, self._publish_diagnostics,
                          clock=rc.steady_clock())
        self.get_logger().info(
            f"{config.type} controller, trigger {settings.trigger} at "
            f"{1.0 / self.period_s:g} Hz, joints {list(self.arm.joint_names)}; waiting for the "
            "reference")

    # ---------------------------------------------------------------- callbacks
    def _on_reference(self, msg: Float64MultiArray) -> None:
        labels = [d.label for d in msg.layout.dim]
        sizes = [d.size for d in msg.layout.dim]
        try:
            table = decode(labels, sizes, msg.data)
        except ReferenceTableError as exc:
            self.reference_errors += 1
            self.get_logger().error(f"reference rejected: {exc}")
            return
        self.core.set_reference(table)
        self.get_logger().info(
            f"reference: {len(table)} samples every {table.period_s:g} s, "
            f"{table.duration_s:g} s long")

    def _on_state(self, data: bytes) -> None:
        try:
            state = rc.joint_state_fields(self._states, data)
        except WireError:
            self.mapper.reject(MALFORMED)
            return
        converted = self.mapper.convert(state.name, state.position, state.velocity,
                                        state.sec, state.nanosec)
        if converted is None:
            return
        # The stamp is the sample time, taken as it is: a lockstep run starts at exactly 0.
        ns, q, dq = converted
        frame = state.frame_id
        if frame != self._frame:  # parsed once per run, not per state
            self._frame, self._run = frame, RunTag.parse(frame)
        self._latest = (ns, q, dq, self._run)
        self._fresh = True
        if self._state_triggered:
            self._control()

    def _on_timer(self) -> None:
        if not self._fresh:
            self.stale_ticks += 1
            return
        self._control()

    def _control(self) -> None:
        assert self._latest is not None
        self._fresh = False
        ns, q, dq, run = self._latest
        c = self.core.counters
        before = (c.runs, c.stale_states, c.law_failures)
        out = self.core.step(ns, q, dq, run)
        if out is None:
            self._report(run, *before, ns)
            return
        # a repeat (lockstep resend) is answered again, tagged with the same stamp, in case
        # the first answer was lost; its monitoring values were published the first time
        self.commands.publish_answer(out.tau, ns)
        self.commands_sent += 1
        if before != (c.runs, c.stale_states, c.law_failures):
            self._report(run, *before, ns)
        if out is not self._answered:
            self._answered = out
            if out.step % self.decimation == 0:
                self.monitor.publish(out)

    def _report(self, run: RunTag | None, runs: int, stale: int, failures: int,
                ns: int) -> None:
        """Log each event of the step that just ran once: a new run, the first stale state
        of a run, the first law failure of a run."""
        c = self.core.counters
        log = self.get_logger()
        if c.runs != runs and run is not None:
            self._warned_stale = self._warned_failure = False
            if run.plan == HOLD_PLAN:
                log.info(f"bridge run {run.run} has no reference yet: holding the arm where "
                         "it is until the bridge has the planner's table")
            else:
                log.info(f"following bridge run {run.run} (plan {run.plan}, reference time 0 "
                         f"at stamp {run.t0_ns * 1e-9:.6f} s)")
        if c.stale_states != stale and not self._warned_stale:
            self._warned_stale = True
            log.warning(f"stale state dropped: stamp {ns * 1e-9:.6f} s is older than the last "
                        "one stepped (counted in /diagnostics; warned once per run)")
        if c.law_failures != failures and not self._warned_failure:
            self._warned_failure = True
            log.error("the control law failed on this state (arithmetic overflow): zero "
                      "torque sent (counted in /diagnostics; logged once per run)")

    def _publish_diagnostics(self) -> None:
        c = self.core.counters
        level = rc.OK if self.core.reference is not None else rc.WARN
        message = "running" if level == rc.OK else "no reference yet"
        values: dict[str, Any] = {
            "controller": self.core.config.type,
            "steps": c.steps,
            "commands_sent": self.commands_sent,
            "states_accepted": self.mapper.counters.accepted,
            "states_rejected": self.mapper.counters.rejected_total,
            "states_without_reference": c.no_reference,
            "stale_states_dropped": c.stale_states,
            "runs_followed": c.runs,
            "run": self.core.run.label() if self.core.run is not None else "",
            "integration_steps_clamped": c.dt_clamped,
            "law_failures": c.law_failures,
            "non_finite_torque": c.non_finite_torque,
            "gain_updates": c.gain_updates,
            "reference_updates": c.reference_updates,
            "reference_rejected": self.reference_errors,
            "timer_ticks_without_new_state": self.stale_ticks,
        }
        incompatible = self.endpoints.check()
        values["incompatible_endpoints"] = len(incompatible)
        if incompatible and level == rc.OK:
            level, message = rc.WARN, incompatible[0]
        for reason, n in self.mapper.counters.rejected.items():
            values[f"rejected: {reason}"] = n
        for reason, n in c.reasons.items():
            values[f"no command: {reason}"] = n
        status = rc.status(f"{self.get_name()}: controller", level, message, values)
        self.diag_pub.publish(rc.diagnostics(self, [status]))

    # ---------------------------------------------------------------- parameters
    def _apply_gains(self, prepared: tuple[ControllerConfig, ModelError], names: set[str]
                     ) -> None:
        """After an accepted ``ros2 param set``: new gains (validated once, on set)."""
        self.decimation = self.params["node"].monitor_decimation
        if any(not n.startswith("node.") for n in names):
            self.core.set_gains(prepared[0])
            self.get_logger().info(f"gains updated: {sorted(names)}")

    def publish_zero(self) -> None:
        """Command zero torque once, untagged (used on shutdown)."""
        self.commands.publish_zero()


ZERO_ACK_TIMEOUT_S = 1.0
"""How long the exit waits for reliable subscribers to acknowledge the zero command [s]."""


def _zero_on_exit(node: ControllerNode) -> None:
    """On every exit path: one untagged zero command, delivered before the node goes (an
    effort controller behind the topic would otherwise hold the last torque)."""
    if rclpy.ok(context=node.context):
        node.publish_zero()
        node.command_pub.wait_for_all_acked(Duration(seconds=ZERO_ACK_TIMEOUT_S))


def main(args: list[str] | None = None) -> int:
    """``ros2 run contour_control controller_node --ros-args --params-file <yaml>``."""
    return rc.run_node(ControllerNode, "controller_node", args, finish=_zero_on_exit)


if __name__ == "__main__":
    sys.exit(main())
