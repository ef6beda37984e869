"""controller_node and bridge_node with real rclpy in one executor: malformed inputs, a late
reference, runtime gains, lifecycle transitions."""

from __future__ import annotations

import math
from typing import Any

import pytest


@pytest.fixture
def probe(rclpy_context: Any, ros_executor: Any) -> Any:
    """A node that publishes JointStates and records torque commands."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc

    node = rclpy.create_node("probe", context=rclpy_context)
    record = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.commands = []
    node.states = []
    node.state_pub = node.create_publisher(JointState, "/joint_states", rc.CONTROL_QOS)
    node.create_subscription(Float64MultiArray, "/effort_controller/commands",
                             lambda m: node.commands.append(list(m.data)), record)
    node.create_subscription(JointState, "/joint_states",
                             lambda m: node.states.append(m), record)
    ros_executor.add_node(node)

    def send(names: list[str], pos: list[float], vel: list[float], t: float) -> None:
        msg = JointState()
        msg.header.stamp.sec = int(t)
        msg.header.stamp.nanosec = round((t - int(t)) * 1e9)
        msg.name, msg.position, msg.velocity = names, pos, vel
        node.state_pub.publish(msg)

    node.send = send
    return node


def _wait_matched(executor: Any, helpers: Any, pub: Any) -> None:
    assert helpers.spin_until(executor, lambda: pub.get_subscription_count() > 0, 5.0)


def _controller_following_the_planner(context: Any, executor: Any, probe: Any,
                                      helpers: Any) -> Any:
    """A controller_node (the 1 kHz file) with the planner's table, matched to the probe's
    states."""
    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode

    controller = ControllerNode(**helpers.node_kwargs(context))
    planner = PlannerNode(**helpers.node_kwargs(context))
    executor.add_node(controller)
    executor.add_node(planner)
    assert helpers.spin_until(executor, lambda: controller.core.reference is not None, 10.0)
    _wait_matched(executor, helpers, probe.state_pub)
    return controller


def test_controller_rejects_bad_states_and_waits_for_the_reference(
        rclpy_context: Any, ros_executor: Any, probe: Any, ros_helpers: Any) -> None:
    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode

    spin = ros_helpers.spin_until
    controller = ControllerNode(**ros_helpers.node_kwargs(rclpy_context))
    ros_executor.add_node(controller)
    _wait_matched(ros_executor, ros_helpers, probe.state_pub)

    # valid state but no reference yet: no torque
    probe.send(["joint1", "joint2"], [0.3, 0.3], [0.0, 0.0], 1.0)
    assert spin(ros_executor, lambda: controller.core.counters.no_reference >= 1, 5.0)
    assert probe.commands == []

    planner = PlannerNode(**ros_helpers.node_kwargs(rclpy_context))
    ros_executor.add_node(planner)
    assert spin(ros_executor, lambda: controller.core.reference is not None, 10.0)

    bad = [
        (["joint1"], [0.3], [0.0]),                              # missing joint
        (["joint1", "joint2"], [0.3], [0.0, 0.0]),               # wrong length
        (["joint1", "joint2"], [0.3, math.nan], [0.0, 0.0]),     # NaN
        (["joint1", "joint1"], [0.3, 0.3], [0.0, 0.0]),          # duplicate
    ]
    for i, (names, pos, vel) in enumerate(bad):
        probe.send(names, pos, vel, 2.0 + 0.001 * i)
        assert spin(ros_executor,
                    lambda i=i: controller.mapper.counters.rejected_total >= i + 1, 5.0)
    spin(ros_executor, lambda: False, 0.1)
    assert probe.commands == []

    # reordered names with an extra joint: accepted, torque in joint_names order
    probe.send(["joint2", "gripper", "joint1"], [0.3, 0.0, 0.3], [0.0, 0.0, 0.0], 3.0)
    assert spin(ros_executor, lambda: len(probe.commands) == 1, 5.0)
    tau = probe.commands[0]
    assert len(tau) == 2 and all(math.isfinite(v) for v in tau)
    assert controller.mapper.counters.rejected_total == 4


def test_gain_changes_are_validated_then_applied(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    from rclpy.parameter import Parameter

    from contour_control.nodes.controller_node import ControllerNode

    controller = ControllerNode(**ros_helpers.node_kwargs(rclpy_context))
    ros_executor.add_node(controller)
    before = controller.core.config

    result = controller.set_parameters([Parameter("surface.alpha", value=4)])[0]
    assert not result.successful and "surface.alpha" in result.reason
    assert controller.core.config is before

    result = controller.set_parameters([Parameter("pid.kp", value=[1.0, 2.0, 3.0])])[0]
    assert not result.successful and "pid.kp" in result.reason

    result = controller.set_parameters([Parameter("controller.type", value="pid")])[0]
    assert not result.successful  # read-only: structural

    state = controller.core.controller.state
    result = controller.set_parameters([Parameter("antsmc.xi", value=1000.0)])[0]
    assert result.successful
    assert controller.core.config.antsmc.xi == pytest.approx(1000.0)
    assert controller.core.counters.gain_updates == 1
    assert controller.core.controller.state == state


def test_bridge_lifecycle_transitions(rclpy_context: Any, ros_executor: Any, probe: Any,
                                      ros_helpers: Any) -> None:
    from lifecycle_msgs.msg import State
    from rclpy.lifecycle import TransitionCallbackReturn

    from hardware_bridge.bridge_node import BridgeNode

    spin = ros_helpers.spin_until
    free_run = {"backend.mode": "free_run", "loop.rate_hz": 200.0}
    bridge = BridgeNode(**ros_helpers.node_kwargs(rclpy_context, **free_run))
    ros_executor.add_node(bridge)

    def state() -> int:
        return bridge._state_machine.current_state[0]

    assert state() == State.PRIMARY_STATE_UNCONFIGURED
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert state() == State.PRIMARY_STATE_INACTIVE
    backend = bridge.bridge.backend
    assert backend._open and not backend.enabled  # opened, not powered
    spin(ros_executor, lambda: False, 0.1)
    assert probe.states == []  # inactive: nothing published

    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert backend.enabled
    assert spin(ros_executor, lambda: len(probe.states) >= 5, 5.0)
    msg = probe.states[-1]
    assert list(msg.name) == ["joint1", "joint2"] and len(msg.effort) == 2

    assert bridge.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert not backend.enabled and bridge.bridge.last_applied == (0.0, 0.0)
    n = len(probe.states)
    spin(ros_executor, lambda: False, 0.1)
    assert len(probe.states) <= n + 1

    assert bridge.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert state() == State.PRIMARY_STATE_UNCONFIGURED
    assert not backend._open and bridge.bridge is None

    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    backend = bridge.bridge.backend
    assert bridge.trigger_shutdown() == TransitionCallbackReturn.SUCCESS
    assert state() == State.PRIMARY_STATE_FINALIZED
    assert not backend.enabled and not backend._open


def test_bridge_configure_fails_cleanly_on_bad_parameters(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    from lifecycle_msgs.msg import State
    from rclpy.lifecycle import TransitionCallbackReturn

    from contour_control.schema import ConfigError
    from hardware_bridge.bridge_node import BridgeNode

    bad = {"backend.type": "warp_drive"}
    with pytest.raises(ConfigError, match=r"backend\.type: must be one of"):
        BridgeNode(**ros_helpers.node_kwargs(rclpy_context, **bad))
    # valid parameters, a link that cannot open: configure fails, the node stays unconfigured
    no_port = {"backend.type": "serial", "backend.mode": "free_run",
               "backend.serial.port": "/nonexistent/tty", "safety.torque_limit_nm": [20.0, 20.0]}
    bridge = BridgeNode(**ros_helpers.node_kwargs(rclpy_context, **no_port))
    ros_executor.add_node(bridge)
    assert bridge.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert bridge._state_machine.current_state[0] == State.PRIMARY_STATE_UNCONFIGURED
    assert "cannot open '/nonexistent/tty'" in bridge.configure_error


def test_controller_commands_reach_a_reliable_subscriber_tagged_with_the_state(
        rclpy_context: Any, ros_executor: Any, probe: Any, ros_helpers: Any) -> None:
    """ros2_control's forward command controller subscribes reliable: a best-effort command
    publisher would never reach it. The first lockstep state is stamped exactly 0 and is a
    sample time like any other (not 'unstamped'), also without use_sim_time; a repeated
    stamp is answered again with the same tag but publishes no second monitoring sample."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes.joint_input import answered_stamp_ns

    spin = ros_helpers.spin_until
    reliable: list[Any] = []
    probe.create_subscription(Float64MultiArray, "/effort_controller/commands",
                              reliable.append, QoSProfile(depth=100,
                                                          reliability=ReliabilityPolicy.RELIABLE))
    contour: list[Any] = []
    probe.create_subscription(Float64MultiArray, "/controller_node/contour_error",
                              contour.append, 100)
    controller = _controller_following_the_planner(rclpy_context, ros_executor, probe,
                                                   ros_helpers)
    assert spin(ros_executor, lambda: controller.command_pub.get_subscription_count() >= 2, 5.0)

    for i, t in enumerate((0.0, 0.001, 0.001)):
        probe.send(["joint1", "joint2"], [0.3, 0.3], [0.0, 0.0], t)
        assert spin(ros_executor, lambda i=i: len(reliable) >= i + 1, 5.0)
    tags = [answered_stamp_ns([d.label for d in m.layout.dim]) for m in reliable]
    assert tags == [0, 1_000_000, 1_000_000]
    assert list(reliable[2].data) == list(reliable[1].data)
    assert [len(m.data) for m in reliable] == [2, 2, 2]  # forward-command layout: 2 torques
    assert controller.core.t0_ns == 0
    assert controller.core.counters.steps == 2 and controller.core.counters.repeated_states == 1
    spin(ros_executor, lambda: False, 0.2)
    assert len(contour) == 2


def test_bridge_does_not_publish_samples_that_are_not_fresh(
        rclpy_context: Any, ros_executor: Any, probe: Any, ros_helpers: Any) -> None:
    from rclpy.lifecycle import TransitionCallbackReturn

    from hardware_bridge.bridge_node import BridgeNode

    spin = ros_helpers.spin_until
    bridge = BridgeNode(**ros_helpers.node_kwargs(
        rclpy_context, **{"backend.mode": "free_run", "loop.rate_hz": 200.0}))
    ros_executor.add_node(bridge)
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert spin(ros_executor, lambda: len(probe.states) >= 5, 5.0)
    # the backend latches a fault: from now on its samples are marked not fresh
    bridge.bridge.backend.latch_fault("feedback lost (test)")
    spin(ros_executor, lambda: False, 0.05)  # whatever was in flight
    n = len(probe.states)
    assert spin(ros_executor, lambda: bridge.invalid_samples >= 10, 5.0)
    spin(ros_executor, lambda: False, 0.05)
    assert len(probe.states) == n, "stale samples published as new states"
    assert bridge.bridge.last_applied == (0.0, 0.0) and not bridge.bridge.backend.enabled


def test_watched_topics_add_no_waitables_and_a_mismatch_is_still_reported(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    """The controller's and the bridge's endpoints have none of rclpy's QoS-event handlers
    (each is a waitable the single-threaded executor polls at every spin; rclpy's own
    /parameter_events publisher keeps its two), and a subscriber asking for what a watched
    topic does not offer still learns it on its side, as ``ros2 topic echo`` and rosbag2
    do."""
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes.controller_node import ControllerNode
    from hardware_bridge.bridge_node import BridgeNode

    controller = ControllerNode(**ros_helpers.node_kwargs(rclpy_context))
    bridge = BridgeNode(**ros_helpers.node_kwargs(rclpy_context))
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    for node in (controller, bridge):
        ros_executor.add_node(node)
        handled = {e.topic_name for e in (*node.publishers, *node.subscriptions)
                   if e.event_handlers}
        assert handled == {"/parameter_events"}, node.get_name()
        assert len(list(node.waitables)) == 2, node.get_name()
    told: list[Any] = []
    listener = rclpy.create_node("late_joiner", context=rclpy_context)
    listener.create_subscription(  # volatile publisher, transient-local subscriber
        Float64MultiArray, "/controller_node/contour_error", lambda _m: None,
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=told.append))
    ros_executor.add_node(listener)
    assert ros_helpers.spin_until(ros_executor, lambda: bool(told), 10.0)
    assert told[0].last_policy_kind == rclpy.qos.QoSPolicyKind.DURABILITY


class Said:
    """A logger stand-in that keeps the warnings (and drops every other level)."""

    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warning(self, message: str) -> None:
        self.warnings.append(message)

    def __getattr__(self, level: str) -> Any:
        return lambda *_args, **_kwargs: None


def test_the_loop_endpoints_report_peers_that_cannot_talk_to_them_once(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """What rclpy's default handlers would have said, from the graph: a reliable subscriber
    of the best-effort states, a volatile publisher of the transient-local reference and a
    publisher of another type on the command topic are each logged once and counted while
    they are there; the chain's own endpoints (planner, controller, bridge) match each
    other; a topic the node has no endpoint on yet (the states of an unconfigured bridge)
    is not judged; a peer that leaves is no longer counted."""
    import rclpy
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Float64MultiArray

    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode
    from hardware_bridge.bridge_node import BridgeNode

    spin = ros_helpers.spin_until
    nodes = [PlannerNode(**ros_helpers.node_kwargs(rclpy_context)),
             ControllerNode(**ros_helpers.node_kwargs(rclpy_context)),
             BridgeNode(**ros_helpers.node_kwargs(rclpy_context))]
    _, controller, bridge = nodes
    said = {}
    for node in nodes:
        ros_executor.add_node(node)
        said[node.get_name()] = logger = Said()
        monkeypatch.setattr(node, "get_logger", lambda logger=logger: logger)

    def strangers(node: Any) -> list[str]:
        """Its problems now, each naming the stranger (the graph may show an endpoint
        before its node's name; peers of other tests may linger in the graph)."""
        return [p for p in node.endpoints.check() if "/stranger" in p]

    def topics(problems: list[str]) -> set[str]:
        return {p.split(":")[0] for p in problems}

    other = rclpy.Context()  # another participant: Fast DDS keeps one type per topic in one
    rclpy.init(context=other)
    stranger = rclpy.create_node("stranger", context=other)
    stranger.create_subscription(JointState, "/joint_states", lambda _m: None,
                                 QoSProfile(depth=10))  # reliable
    volatile = stranger.create_publisher(Float64MultiArray, "/planner_node/reference",
                                         QoSProfile(depth=1))
    stranger.create_publisher(Float64, "/effort_controller/commands", QoSProfile(depth=1))
    reference, commands = "/planner_node/reference", "/effort_controller/commands"
    try:
        assert spin(ros_executor, lambda: topics(strangers(controller)) == {reference}
                    and topics(strangers(bridge)) == {reference, commands}, 10.0)
        assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert spin(ros_executor, lambda: len(strangers(bridge)) == 3, 10.0)
        for node in (controller, bridge):
            chain = [p for p in node.endpoints.check()
                     if any(f"of /{n}_node " in p for n in ("planner", "controller", "bridge"))]
            assert chain == []
        warnings = said["bridge_node"].warnings
        assert len(warnings) == len(set(warnings)), warnings  # each once, though checked again
        named = [w for w in warnings if "/stranger" in w]
        assert len(named) == 3
        assert any(w.startswith("/joint_states: a subscription of /stranger has "
                                "incompatible QoS (Best effort publisher and reliable "
                                "subscription)") for w in named)
        assert any(w.startswith(f"{reference}: a publisher of /stranger has incompatible "
                                "QoS (Volatile publisher and transient local subscription)")
                   for w in named)
        assert any(w.startswith(f"{commands}: a publisher of /stranger uses "
                                "std_msgs/msg/Float64, this node std_msgs/msg/Float64MultiArray")
                   for w in named)
        assert [w for w in said["controller_node"].warnings if "/stranger" in w] == [
            w for w in named if w.startswith(reference)]
        stranger.destroy_publisher(volatile)
        assert spin(ros_executor, lambda: strangers(controller) == [], 10.0)
        assert said["planner_node"].warnings == []
    finally:
        stranger.destroy_node()
        rclpy.shutdown(context=other)


def test_heard_asks_the_graph_once_a_period_and_sees_a_change_within_it() -> None:
    from contour_control.nodes.ros_common import Heard

    class Publisher:
        subscribers, asked = 0, 0

        def get_subscription_count(self) -> int:
            self.asked += 1
            return self.subscribers

    now = [10.0]
    pub = Publisher()
    heard = Heard(pub, period_s=0.1, clock=lambda: now[0])
    assert [heard() for _ in range(50)] == [False] * 50 and pub.asked == 1
    pub.subscribers = 1
    now[0] += 0.09
    assert not heard() and pub.asked == 1  # remembered within the period
    now[0] += 0.01
    assert heard() and pub.asked == 2
    pub.subscribers = 0
    now[0] += 0.1
    assert not heard() and pub.asked == 3


def test_heard_over_several_publishers_is_true_while_any_one_has_a_subscriber() -> None:
    from contour_control.nodes.ros_common import Heard

    class Publisher:
        def __init__(self) -> None:
            self.subscribers = 0

        def get_subscription_count(self) -> int:
            return self.subscribers

    now = [0.0]
    first, last = Publisher(), Publisher()
    heard = Heard(first, last, period_s=0.1, clock=lambda: now[0])
    assert not heard()
    last.subscribers = 1
    now[0] += 0.1
    assert heard()
    last.subscribers, first.subscribers = 0, 2
    now[0] += 0.1
    assert heard()
    first.subscribers = 0
    now[0] += 0.1
    assert not heard()


def test_a_monitoring_subscriber_that_joins_or_leaves_is_seen_within_the_check_period(
        rclpy_context: Any, ros_executor: Any, probe: Any, ros_helpers: Any) -> None:
    """The controller publishes a monitoring topic only while it has a subscriber, asking
    the graph every HEARD_CHECK_PERIOD_S: one that joins mid-run (``ros2 topic echo``) gets
    the samples of the states after that, and after it leaves none are published."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes.ros_common import HEARD_CHECK_PERIOD_S

    spin = ros_helpers.spin_until
    controller = _controller_following_the_planner(rclpy_context, ros_executor, probe,
                                                   ros_helpers)
    published: list[Any] = []
    contour_pub = controller.monitor.contour.publisher
    publish = contour_pub.publish
    contour_pub.publish = lambda m: (published.append(list(m.data)), publish(m))
    t = [0.0]

    def states(n: int) -> None:
        for _ in range(n):
            t[0] += 0.001
            probe.send(["joint1", "joint2"], [0.3, 0.3], [0.0, 0.0], t[0])
            steps = controller.core.counters.steps
            assert spin(ros_executor, lambda s=steps: controller.core.counters.steps > s, 5.0)

    states(5)
    assert published == []  # nobody listens
    echo = rclpy.create_node("echo", context=rclpy_context)
    received: list[Any] = []
    sub = echo.create_subscription(Float64MultiArray, "/controller_node/contour_error",
                                   received.append, 100)
    ros_executor.add_node(echo)
    assert spin(ros_executor, lambda: contour_pub.get_subscription_count() > 0, 5.0)
    spin(ros_executor, lambda: False, HEARD_CHECK_PERIOD_S)
    states(5)
    assert len(published) == 5
    assert spin(ros_executor, lambda: len(received) == 5, 5.0)
    echo.destroy_subscription(sub)
    assert spin(ros_executor, lambda: contour_pub.get_subscription_count() == 0, 5.0)
    spin(ros_executor, lambda: False, HEARD_CHECK_PERIOD_S)
    states(5)
    assert len(published) == 5


def test_samples_that_do_not_parse_are_refused_and_counted(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    """Both loop topics are taken serialised. Bytes that are not a sample of the topic's
    type (published raw: any node can, rclpy does not check them) are refused and counted:
    the controller sends no command for such a state, the bridge takes such a command as
    one without torque (rejected by the safety layer, no trip); each goes on with the next
    good sample. (Taken as messages, such a sample never reached the nodes' callbacks and
    was not counted.)"""
    import rclpy
    from rclpy.lifecycle import TransitionCallbackReturn
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc
    from contour_control.nodes import wire
    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.joint_input import MALFORMED
    from contour_control.nodes.planner_node import PlannerNode
    from hardware_bridge.bridge_node import BridgeNode

    spin = ros_helpers.spin_until
    garbage = (b"\x00\x01\x00\x00\x07", b"\x00\x01\x00\x00" + b"\xff" * 40)
    feeder = rclpy.create_node("feeder", context=rclpy_context)
    commands: list[bytes] = []
    feeder.create_subscription(Float64MultiArray, "/effort_controller/commands",
                               commands.append, 100, raw=True)
    states = feeder.create_publisher(JointState, "/joint_states", rc.CONTROL_QOS)
    controller = ControllerNode(**ros_helpers.node_kwargs(rclpy_context))
    planner = PlannerNode(**ros_helpers.node_kwargs(rclpy_context))
    for node in (feeder, controller, planner):
        ros_executor.add_node(node)
    assert spin(ros_executor, lambda: controller.core.reference is not None, 10.0)
    assert spin(ros_executor, lambda: states.get_subscription_count() == 1, 5.0)
    for i, sample in enumerate(garbage):
        states.publish(sample)
        assert spin(ros_executor, lambda i=i: controller.mapper.counters.rejected.get(
            MALFORMED) == i + 1, 5.0)
    spin(ros_executor, lambda: False, 0.1)
    assert commands == []
    states.publish(JointState(name=["joint1", "joint2"], position=[0.3, 0.3],
                              velocity=[0.0, 0.0]))
    assert spin(ros_executor, lambda: len(commands) == 1, 5.0)
    fields = wire.decode_multiarray(commands[0])
    assert len(fields.data) == 2 and all(math.isfinite(v) for v in fields.data)
    for node in (controller, planner):
        ros_executor.remove_node(node)
        node.destroy_node()

    bridge = BridgeNode(**ros_helpers.node_kwargs(rclpy_context))  # lockstep sim
    ros_executor.add_node(bridge)
    sent = feeder.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                   rc.COMMAND_QOS)
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert spin(ros_executor, lambda: sent.get_subscription_count() == 2, 5.0)
    safety = bridge.bridge.safety.counters
    for i, sample in enumerate(garbage):
        sent.publish(sample)
        assert spin(ros_executor, lambda i=i: safety.commands_rejected == i + 1, 5.0)
    assert bridge.sequencer.counters.steps == 0 and bridge.bridge.fault is None
    sent.publish(rc.multiarray(["joint1", "joint2"], (0.0, 0.0)))  # untagged: the answer
    assert spin(ros_executor, lambda: bridge.sequencer.counters.steps == 1, 5.0)
    assert bridge.bridge.fault is None and safety.commands_accepted == 1


def test_an_endpoint_of_a_node_not_named_yet_is_said_so() -> None:
    """The graph lists an endpoint discovered before its participant named its node (a
    ``ros2 topic pub`` started a moment ago) under placeholder names: a trip or a warning
    says "a node not named yet", not the placeholders."""
    from types import SimpleNamespace

    from contour_control.nodes import ros_common as rc

    unnamed = SimpleNamespace(node_name="_NODE_NAME_UNKNOWN_",
                              node_namespace="_NODE_NAMESPACE_UNKNOWN_")
    assert rc.node_of(unnamed) == "a node not named yet"
    assert rc.node_of(SimpleNamespace(node_name="pub", node_namespace="/")) == "/pub"
    assert rc.node_of(SimpleNamespace(node_name="pub", node_namespace="/rig")) == "/rig/pub"
