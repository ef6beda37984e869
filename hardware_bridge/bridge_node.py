"""bridge_node: lifecycle (managed) node between ROS and a backend behind the safety layer.

The parameters are validated at construction (a bad file stops the node, exit 2). Then:
configure builds the backend and opens it (no power); activate enables the actuators with
zero torque, arms the safety layer, starts a run and starts publishing ``/joint_states``;
deactivate writes zero torque and disables; cleanup closes the backend; shutdown does
whatever of these is still needed, so the actuators always end disabled with zero torque.
Commands on ``/effort_controller/commands`` go through the safety layer: watchdog, torque
clamp, position limits and, against the planner's reference that the bridge follows itself
(``/planner_node/reference``), the following and contour errors
(contour_control.nodes.bridge_core). A second publisher on the command topic trips it too.
Every trip, activate and deactivate is logged once (trips at ERROR with the figure). The
commands are taken and the states published serialised (contour_control.nodes.wire; a
command that does not parse is one without torque).

``backend.mode: lockstep`` (simulated plant): ``/clock`` is published with every state and
the plant advances one period per command, so nodes with ``use_sim_time`` see exactly the
sampled loop of contour-sim. ``free_run``: a timer at ``loop.rate_hz``. Interfaces:
docs/interfaces.md.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import rclpy
import rclpy.time
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from contour_control.nodes import ros_common as rc
from contour_control.nodes import wire
from contour_control.nodes.bridge_core import (
    FreeRunSequencer,
    LockstepSequencer,
    Runs,
)
from contour_control.nodes.controller_node import COMMAND_TOPIC, REFERENCE_TOPIC, STATE_TOPIC
from contour_control.nodes.joint_input import HOLD_PLAN, AnswerTags, RunTag
from contour_control.nodes.param_files import ParameterSources
from contour_control.nodes.reference_table import ReferenceTableError, decode
from contour_control.params import BRIDGE_NODE
from hardware_bridge.backends import make_backend
from hardware_bridge.backends.base import JointSample
from hardware_bridge.bridge import Bridge
from hardware_bridge.config import BridgeConfig, bridge_config
from hardware_bridge.safety import SafetyLayer

SOURCE_CHECK_PERIOD_S = 0.1
"""How often the bridge counts the publishers on the command topic [s]."""


class BridgeNode(LifecycleNode):
    """See the module docstring; ``kwargs`` go to ``rclpy.lifecycle.LifecycleNode``;
    ``sources`` are its parameter files (default: the ``--params-file`` of ``cli_args``)."""

    def __init__(self, node_name: str = "bridge_node",
                 sources: ParameterSources | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.params = rc.NodeParameters(self, BRIDGE_NODE,
                                        rc.parameter_sources(node_name, sources, kwargs),
                                        bridge_config)
        self.settings = self.params["node"]
        self.executor_kind = self.params["loop"].executor
        self.config: BridgeConfig | None = None
        self.bridge: Bridge | None = None
        self.sequencer: LockstepSequencer | FreeRunSequencer | None = None
        self.runs = Runs()
        self.joint_names = tuple(self.params["arm"].joint_names)
        self._states = wire.JointStateWriter(self.joint_names)
        """The states, serialised (their frame_id set once per run)."""
        self._commands = wire.MultiArrayReader()
        """Reads the serialised commands (the layout of the controller's kept)."""
        self._clock_msg = Clock()
        self._clock_heard: rc.Heard | None = None
        self._tag: RunTag | None = None
        self._answers = AnswerTags()
        """The commands' tags, an answer to the last state published expected (formatted
        after the publish, while the controller computes its answer)."""
        self._timer = None
        self._tick_period_s = 0.0
        self._active = False
        self._fault_logged: str | None = None
        self.invalid_samples = 0
        """Samples not published because the backend marked them not fresh."""
        self.max_tick_gap_s = 0.0
        """Longest wall time between two cycle ticks since activate [s]: how late the
        watchdog can be checked (executor stalls, a publish blocking in the middleware)."""
        self.max_publish_s = 0.0
        """Longest time one state (+ /clock) publish took [s]."""
        self.reference_errors = 0
        self._last_tick = 0.0
        self.configure_error = ""
        self.state_pub = None
        self.clock_pub = None
        self.diag_pub = rc.watched_publisher(self, rc.DiagnosticArray, "/diagnostics",
                                            rc.DIAGNOSTICS_DEPTH)
        self.endpoints = rc.Endpoints(self)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command,
                                 rc.CONTROL_QOS,
                                 event_callbacks=self.endpoints.subscribing(COMMAND_TOPIC),
                                 raw=True)  # taken serialised: contour_control.nodes.wire
        self.create_subscription(Float64MultiArray, REFERENCE_TOPIC, self._on_reference,
                                 rc.REFERENCE_QOS,
                                 event_callbacks=self.endpoints.subscribing(REFERENCE_TOPIC))
        self.create_timer(self.settings.diagnostics_period_s, self._publish_diagnostics,
                          clock=rc.steady_clock())
        self.create_timer(SOURCE_CHECK_PERIOD_S, self._check_sources, clock=rc.steady_clock())

    # ---------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        config = self.params.prepared
        try:
            backend = make_backend(config)
            backend.open()
        except Exception as exc:  # every cause is reported: console, /diagnostics
            self.configure_error = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"configure failed: {self.configure_error}")
            self._publish_diagnostics()
            return TransitionCallbackReturn.FAILURE
        self.configure_error = ""
        self.config = config
        self.bridge = Bridge(backend, SafetyLayer(config.safety, config.arm))
        self.state_pub = self.create_lifecycle_publisher(
            JointState, STATE_TOPIC, rc.CONTROL_QOS,
            event_callbacks=self.endpoints.publishing(STATE_TOPIC))
        self.clock_pub = self.create_lifecycle_publisher(
            Clock, "/clock", rc.CLOCK_QOS, event_callbacks=self.endpoints.publishing("/clock"))
        self._clock_heard = (rc.Heard(self.clock_pub)  # for nodes with use_sim_time
                             if config.mode == "lockstep" and self.settings.publish_clock
                             else None)
        self.get_logger().info(
            f"configured: {config.backend_type} backend, {config.mode}, "
            f"{config.rate_hz:g} Hz, watchdog {watchdog_s(config)} s")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self.bridge is not None and self.config is not None
        result = super().on_activate(state)  # activates the lifecycle publishers
        cfg = self.config
        try:
            if cfg.mode == "lockstep":
                self.sequencer = LockstepSequencer(
                    self.bridge, watchdog_s(cfg), self.runs, cfg.sim.real_time_factor,
                    cfg.sim.at_end, cfg.sim.hold_s)
            else:
                self.sequencer = FreeRunSequencer(self.bridge, self.runs, self._clock_ns)
            self.bridge.backend.clear_fault()
            sample = self.sequencer.start(self._now())
        except Exception as exc:  # the actuators end disabled, the cause on the console
            self.get_logger().error(f"activate failed: {type(exc).__name__}: {exc}")
            shutdown_safe(self.bridge)
            return TransitionCallbackReturn.FAILURE
        self._active = True
        self._fault_logged = None
        self.max_tick_gap_s = self.max_publish_s = 0.0
        self._last_tick = self._now()
        self._publish(sample)
        self._start_ticks(self.sequencer.tick_period_s(cfg.period_s))
        self.get_logger().info(f"activated: actuators enabled at zero torque, "
                               f"{self._run_text()}")
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop()
        self.get_logger().info("deactivated: zero torque, actuators disabled")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._teardown()

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._teardown()

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._teardown()

    def _teardown(self) -> TransitionCallbackReturn:
        """Cleanup, shutdown and error processing: zero torque, disable, close, release."""
        self._stop()
        if self.bridge is not None:
            shutdown_safe(self.bridge)
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _stop(self) -> None:
        """Zero torque and disable; stop the cycle timer."""
        self._active = False
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self.bridge is not None:
            backend = self.bridge.backend
            try:
                if backend.enabled:
                    backend.write_torque((0.0, 0.0))
            finally:
                backend.disable()
            self.bridge.last_applied = (0.0, 0.0)

    def _release(self) -> None:
        if self.state_pub is not None:
            self.destroy_lifecycle_publisher(self.state_pub)
            self.state_pub = None
        if self.clock_pub is not None:
            self.destroy_lifecycle_publisher(self.clock_pub)
            self.clock_pub = self._clock_heard = None
        self.bridge = None
        self.sequencer = None

    # ---------------------------------------------------------------- inputs
    def _now(self) -> float:
        return time.monotonic()  # the bridge's wall time base (watchdog, pace)

    def _clock_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_reference(self, msg: Float64MultiArray) -> None:
        try:
            table = decode([d.label for d in msg.layout.dim], [d.size for d in msg.layout.dim],
                           msg.data)
        except ReferenceTableError as exc:
            self.reference_errors += 1
            self.get_logger().error(f"reference rejected: {exc}")
            return
        if not self.runs.receive(table):
            return
        if self._active and self.sequencer is not None:
            sample = self.sequencer.new_reference(self._now())
            self.get_logger().info(f"new reference: {self._run_text()}")
            if sample is not None:
                self._publish(sample)

    def _on_command(self, data: bytes) -> None:
        if not self._active or self.sequencer is None:
            return
        try:
            command = rc.multiarray_fields(self._commands, data)
            tau, tag = command.data, self._answers.answered_ns(command.labels)
        except wire.WireError:  # no torque: refused by the safety layer as a wrong length
            tau, tag = (), None
        was_paused, run = self.sequencer.paused, self.runs.number
        sample = self.sequencer.on_command(self._now(), tau, tag)
        if sample is not None:
            self._publish(sample)  # first: the state is what the controller waits for
            if isinstance(self.sequencer, LockstepSequencer):
                self.sequencer.check_offered()  # while the controller computes its answer
        self._report_run_end(was_paused, run)
        if self.bridge is not None and self.bridge.fault is not None:
            self._retime()  # a command changes the cycle's period only by a trip

    def _check_sources(self) -> None:
        """Trip when a second node publishes on the command topic: two controllers (or a
        controller and a hand-typed ``ros2 topic pub``) fighting over the arm."""
        if (not self._active or self.bridge is None or self.bridge.fault is not None
                or self.count_publishers(COMMAND_TOPIC) < 2):  # the cheaper graph query
            return
        infos = self.get_publishers_info_by_topic(COMMAND_TOPIC)
        if len(infos) > 1:
            names = sorted(rc.node_of(i) for i in infos)
            self.bridge.trip(f"{len(infos)} command sources on {COMMAND_TOPIC}: "
                             f"{', '.join(names)}")
            self._report_fault()
            self._retime()

    # ---------------------------------------------------------------- cycle
    def _on_tick(self) -> None:
        if self.sequencer is None:
            return
        now = self._now()
        self.max_tick_gap_s = max(self.max_tick_gap_s, now - self._last_tick)
        self._last_tick = now
        was_paused, run = self.sequencer.paused, self.runs.number
        if isinstance(self.sequencer, LockstepSequencer):
            sample, _ = self.sequencer.on_tick(now)
        else:
            sample = self.sequencer.on_tick(now)
        self._report_run_end(was_paused, run)
        if sample is not None:
            self._publish(sample)
        self._report_fault()
        self._retime()

    def _retime(self) -> None:
        """Keep the cycle timer at the period the sequencer needs now (lockstep: the loop
        period once tripped, a slower watch of the silence before)."""
        if self._timer is None or self.sequencer is None or self.config is None:
            return
        period_s = self.sequencer.tick_period_s(self.config.period_s)
        if period_s != self._tick_period_s:
            self._start_ticks(period_s)

    def _start_ticks(self, period_s: float) -> None:
        """(Re)start the cycle timer at ``period_s`` [s]."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(period_s, self._on_tick)
        self._tick_period_s = period_s

    def _report_fault(self) -> None:
        """Log a newly latched fault once, at ERROR, with its figure."""
        fault = self.bridge.fault if self.bridge is not None else None
        if fault is not None and fault != self._fault_logged:
            self._fault_logged = fault
            self.get_logger().error(f"fault latched, zero torque, actuators disabled: {fault}")

    def _report_run_end(self, was_paused: bool, run: int) -> None:
        """Log a lockstep run's end once; a pause also stops the cycle timer (no CPU)."""
        seq = self.sequencer
        if not isinstance(seq, LockstepSequencer) or self.config is None:
            return
        if seq.paused and not was_paused:
            if self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = None
            self.get_logger().info(
                f"run {run} complete at t = {seq.sample.t:.3f} s (the reference plus "
                f"{self.config.sim.hold_s:g} s): paused; deactivate and activate to run again")
        elif self.runs.number != run:
            self.get_logger().info(f"run {run} complete; repeating: {self._run_text()}")

    def _run_text(self) -> str:
        tag = self.runs.tag
        if tag is None:
            return "no run"
        if self.runs.table is None:
            held = ": our controller holds the arm where it is" if tag.plan == HOLD_PLAN else ""
            return (f"run {tag.run} without a reference{held} (no following-error check "
                    "until the planner's table arrives)")
        return (f"run {tag.run} following plan {tag.plan} ({self.runs.table.duration_s:g} s) "
                f"from t = {tag.t0_ns * 1e-9:.3f} s")

    def _publish(self, sample: JointSample) -> None:
        """Publish a fresh sample (and, in lockstep, /clock), tagged with its run. A sample
        the backend marks not fresh (missed or rejected feedback, latched fault) repeats old
        values: it is counted, not published, so no controller computes a torque from it as
        if it were new."""
        assert self.config is not None and self.state_pub is not None
        assert self.sequencer is not None and self.runs.tag is not None
        if not sample.valid:
            self.invalid_samples += 1
            return
        t_start = time.monotonic()
        stamp_ns = self.sequencer.stamp_ns
        if self._clock_heard is not None and self._clock_heard():
            clock = self._clock_msg.clock
            clock.sec, clock.nanosec = divmod(stamp_ns, 1_000_000_000)
            self.clock_pub.publish(self._clock_msg)
        tag = self.runs.tag
        if tag is not self._tag:  # the label is formatted once per run
            self._tag = tag
            self._states.set_frame(tag.label())
        self.state_pub.publish(self._states.encode(stamp_ns, sample.position_rad,
                                                   sample.velocity_rad_s, sample.effort_nm))
        self.max_publish_s = max(self.max_publish_s, time.monotonic() - t_start)
        self._answers.expect(stamp_ns)

    def _publish_diagnostics(self) -> None:
        state = self._state_machine.current_state[1] if hasattr(self, "_state_machine") else ""
        values: dict[str, Any] = {"lifecycle_state": state,
                                  "invalid_samples_not_published": self.invalid_samples,
                                  "max_tick_gap_s": self.max_tick_gap_s,
                                  "max_publish_s": self.max_publish_s,
                                  "run": self.runs.tag.label() if self.runs.tag else "",
                                  "reference_rejected": self.reference_errors}
        level, message = rc.OK, state
        incompatible = self.endpoints.check()
        values["incompatible_endpoints"] = len(incompatible)
        if incompatible:
            level, message = rc.WARN, incompatible[0]
        if self.configure_error:
            level, message = rc.ERROR, f"configure failed: {self.configure_error}"
        if self.bridge is not None:
            fault = self.bridge.fault
            if fault is not None and self._active:
                level, message = rc.ERROR, fault
            values["fault"] = fault or ""
            values["applied_torque_nm"] = list(self.bridge.last_applied)
            values.update({f"backend.{k}": v
                           for k, v in self.bridge.backend.counters.as_dict().items()})
            values.update({f"safety.{k}": v
                           for k, v in self.bridge.safety.counters.as_dict().items()})
        if self.sequencer is not None:
            values.update({f"sequencer.{k}": getattr(self.sequencer.counters, k)
                           for k in self.sequencer.counters.__slots__})
            values["paused"] = self.sequencer.paused
        status = rc.status(f"{self.get_name()}: bridge", level, message, values,
                           hardware_id=self.config.backend_type if self.config else "")
        self.diag_pub.publish(rc.diagnostics(self, [status]))


def watchdog_s(config: BridgeConfig) -> float:
    """The command watchdog of the configured mode [s]: lockstep's wall-time stall bound,
    or free run's ``safety.command_timeout_s``."""
    if config.mode == "lockstep":
        return config.sim.lockstep_timeout_s
    return config.safety.command_timeout_s


def shutdown_safe(bridge: Bridge) -> None:
    """Zero torque, disable, close; never raises."""
    try:
        bridge.stop()
    except Exception as exc:  # shutting down must not fail
        rclpy.logging.get_logger("bridge_node").error(f"shutdown: {exc}")


def main(args: list[str] | None = None) -> int:
    """``ros2 run contour_control bridge_node --ros-args --params-file <yaml>``; then
    ``ros2 lifecycle set /bridge_node configure`` and ``activate``. ``--autostart`` (before
    ``--ros-args``) configures and activates at once, and exits 1 if either fails (the
    launch files use it, so a bridge that cannot start ends the launch)."""
    argv = list(sys.argv if args is None else args)
    autostart = "--autostart" in argv
    argv = [a for a in argv if a != "--autostart"]

    def start(node: BridgeNode) -> bool:
        return not autostart or (
            node.trigger_configure() == TransitionCallbackReturn.SUCCESS
            and node.trigger_activate() == TransitionCallbackReturn.SUCCESS)

    def finish(node: BridgeNode) -> None:
        if node.bridge is not None:
            shutdown_safe(node.bridge)

    return rc.run_node(BridgeNode, "bridge_node", argv, start, finish)


if __name__ == "__main__":
    sys.exit(main())
