"""rclpy helpers shared by the node shells: start-up, QoS, parameters, message building."""

from __future__ import annotations

import math
import signal
import sys
import time
from array import array
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, TypeVar

import rclpy
import rclpy.executors
import rclpy.logging
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_endpoint_info import TopicEndpointInfo
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from contour_control import schema
from contour_control.nodes import wire
from contour_control.nodes.control_core import (
    ADAPTIVE_FIELDS,
    CONTOUR_FIELDS,
    TIME_FIELDS,
    TRACKING_FIELDS,
    StepOutput,
)
from contour_control.nodes.joint_input import stamp_tag
from contour_control.nodes.param_files import ParameterSources, params_files
from contour_control.nodes.reference_table import EncodedTable
from contour_control.schema import ConfigError, Entry, NodeSchema, Parsed
from contour_control.shared import EXECUTORS

NodeT = TypeVar("NodeT", bound=Node)
SPIN_TIMEOUT_S = 0.05
"""Longest wait of run_node's loop: how soon it sees a signal or a requested exit [s]."""
PreparedT = TypeVar("PreparedT")

CONTROL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""States (and the bridge's command subscription): best effort, keep last 1 (a late sample
is worthless). A best-effort subscription matches reliable and best-effort publishers."""
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""The controller's command publisher: reliable, keep last 1. A best-effort publisher would
not match ros2_control's forward command controller, which subscribes reliable
(SystemDefaultsQoS); a reliable one matches both it and our best-effort bridge."""
REFERENCE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""The reference table: reliable, transient local, so a late controller still gets it."""
MONITOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Monitoring topics (errors, estimate): reliable, depth 10, for plotting and rosbag."""
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""/clock as rclpy's time source subscribes to it (best effort, depth 1)."""
DIAGNOSTICS_DEPTH = 10
"""/diagnostics: reliable, keep last 10 (rclpy's default profile of a depth)."""


QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)
"""Event callbacks that create none of rclpy's default QoS-event handlers on a publisher."""
QUIET_SUBSCRIPTION = SubscriptionEventCallbacks(use_default_callbacks=False)
"""The same for a subscription."""


def watched_publisher(node: Node, msg_type: type, topic: str,
                      qos: QoSProfile | int) -> Publisher:
    """A publisher of a topic that only people and recorders watch (/diagnostics, the
    monitoring topics), without rclpy's default QoS-event handlers (see :class:`Endpoints`
    for their cost). An incompatible subscriber still says so: ``ros2 topic echo``, rosbag2
    and rqt log incompatible QoS on their own side."""
    return node.create_publisher(msg_type, topic, qos, event_callbacks=QUIET_PUBLISHER)


class Endpoints:
    """rclpy's default QoS-event handlers of the loop's topics, as a check of the ROS graph.

    rclpy gives every publisher and subscription two handlers (incompatible QoS, incompatible
    type), and each is a waitable that the SingleThreadedExecutor adds to its wait set and
    polls at every spin: 6-14 us a handler and spin on the 2-vCPU VM of docs/performance.md,
    so the eight of the bridge's states, /clock, commands and reference cost it some 50-100 us
    per state. The loop's endpoints are created without them (:meth:`publishing`,
    :meth:`subscribing` give the callbacks to create them with) and :meth:`check`, called
    from the node's diagnostics timer, compares each with the endpoints the graph shows on
    its topic, as those handlers would: a peer whose QoS cannot match (a reliable
    subscriber of the best-effort states, a volatile publisher of the transient-local
    reference) or whose message type differs is logged at WARN once, and counted in the
    node's diagnostics while it is there. The graph's profiles are compared with each other
    (rclpy's ``qos_check_compatible``), not with the profile the endpoint was created with,
    whose default deadline and lease read differently.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._watched: list[tuple[str, bool]] = []
        """(fully qualified topic, whether this node publishes it)."""
        self._said: set[tuple[str, tuple[int, ...]]] = set()
        """(sentence, peer's gid) logged."""

    def publishing(self, topic: str) -> PublisherEventCallbacks:
        """Watch the subscribers of ``topic`` against this node's publisher of it; returns
        the event callbacks to create that publisher with."""
        self._watch(topic, True)
        return QUIET_PUBLISHER

    def subscribing(self, topic: str) -> SubscriptionEventCallbacks:
        """Watch the publishers of ``topic`` against this node's subscription of it;
        returns the event callbacks to create that subscription with."""
        self._watch(topic, False)
        return QUIET_SUBSCRIPTION

    def _watch(self, topic: str, publishing: bool) -> None:
        entry = (self._node.resolve_topic_name(topic), publishing)
        if entry not in self._watched:  # a lifecycle node creates its publishers again
            self._watched.append(entry)

    def check(self) -> list[str]:
        """The peers on the watched topics that cannot talk to this node's endpoint now, one
        sentence each. Each sentence is also logged at WARN, once per peer (a peer seen
        before its node's name is known is said again with the name). A topic on which this
        node has no endpoint now (a lifecycle publisher not configured) is skipped."""
        node = self._node
        name, namespace = node.get_name(), node.get_namespace()
        problems = []
        publishers, subscriptions = (node.get_publishers_info_by_topic,
                                     node.get_subscriptions_info_by_topic)
        for topic, publishing in self._watched:
            ours, theirs = ((publishers, subscriptions) if publishing
                            else (subscriptions, publishers))
            own = [i for i in ours(topic)
                   if i.node_name == name and i.node_namespace == namespace]
            if not own:
                continue
            for peer in theirs(topic):
                problem = mismatch(topic, own[0], peer, publishing)
                if problem is None:
                    continue
                problems.append(problem)
                key = (problem, tuple(peer.endpoint_gid))  # again once its node is known
                if key not in self._said:
                    self._said.add(key)
                    node.get_logger().warning(problem)
        return problems


UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
"""The graph's node name of an endpoint whose node is not known (yet)."""


def node_of(endpoint: TopicEndpointInfo) -> str:
    """The node of a graph endpoint as a sentence names it: ``/namespace/name``, or "a node
    not named yet" for one discovered before its participant named it (the graph then says
    ``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_``; ``ros2 topic pub`` is often seen so)."""
    if endpoint.node_name == UNKNOWN_NODE:
        return "a node not named yet"
    return f"{endpoint.node_namespace.rstrip('/')}/{endpoint.node_name}"


def mismatch(topic: str, own: TopicEndpointInfo, peer: TopicEndpointInfo, publishing: bool
             ) -> str | None:
    """Why the graph endpoint ``peer`` cannot talk to this node's ``own`` on ``topic``
    (``publishing``: own is the publisher), or None when it can."""
    who = f"{'subscription' if publishing else 'publisher'} of {node_of(peer)}"
    if peer.topic_type != own.topic_type:
        return (f"{topic}: a {who} uses {peer.topic_type}, this node {own.topic_type}: "
                "no messages pass")
    pub, sub = (own, peer) if publishing else (peer, own)
    compatibility, reason = qos_check_compatible(pub.qos_profile, sub.qos_profile)
    if compatibility != QoSCompatibility.ERROR:
        return None
    reasons = "; ".join(r.removeprefix("ERROR: ") for r in reason.split(";") if r)
    return f"{topic}: a {who} has incompatible QoS ({reasons}): no messages pass"


HEARD_CHECK_PERIOD_S = 0.1
"""How often :class:`Heard` asks the graph whether a topic has subscribers [s of wall
time]: a subscriber that appears is served within this time."""


class Heard:
    """Whether any of ``publishers`` has a matched subscription, asked of the ROS graph at
    most every ``period_s`` [s] of ``clock`` (wall time) and remembered in between.

    rclpy's ``get_subscription_count`` costs 1-3 us (docs/performance.md), which the
    per-state paths that publish only while someone listens (the monitoring topics,
    /clock) would otherwise pay at every step.
    """

    def __init__(self, *publishers: Publisher, period_s: float = HEARD_CHECK_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.publishers = publishers
        self.period_s = period_s
        self._clock = clock
        self._heard = False
        self._next_check_s = -math.inf

    def __call__(self) -> bool:
        now = self._clock()
        if now >= self._next_check_s:
            self._heard = any(p.get_subscription_count() > 0 for p in self.publishers)
            self._next_check_s = now + self.period_s
        return self._heard


_ROS_TYPES = {
    schema.DOUBLE: Parameter.Type.DOUBLE,
    schema.INTEGER: Parameter.Type.INTEGER,
    schema.BOOL: Parameter.Type.BOOL,
    schema.STRING: Parameter.Type.STRING,
    schema.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
    schema.INTEGER_ARRAY: Parameter.Type.INTEGER_ARRAY,
    schema.STRING_ARRAY: Parameter.Type.STRING_ARRAY,
}


def descriptor(entry: Entry) -> ParameterDescriptor:
    """The ParameterDescriptor of a schema entry: type, description (unit, equation),
    read-only, range and the constraints in words."""
    fields = entry.descriptor_fields()
    d = ParameterDescriptor(
        name=entry.name, type=_ROS_TYPES[entry.type].value, description=fields["description"],
        read_only=fields["read_only"], additional_constraints=fields["additional_constraints"])
    if "floating_point_range" in fields:
        lo, hi, step = fields["floating_point_range"]
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=step)]
    if "integer_range" in fields:
        lo, hi, step = fields["integer_range"]
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=step)]
    return d


def to_plain(value: Any) -> Any:
    """A ROS parameter value (array.array, list) as the schema takes it (a list)."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    return list(value)


def overrides(node: Node) -> dict[str, Any]:
    """The values rcl gave ``node`` for its parameters (the ``--params-file`` sections, ``/**``
    and ``-p`` overrides, constructor overrides) by name, before any declaration."""
    # rclpy keeps them in Node._parameter_overrides (Humble to Jazzy) and has no public
    # accessor; test_nodes_parameters.py fails if that changes.
    return {name: to_plain(p.value) for name, p in node._parameter_overrides.items()}


class NodeParameters(Generic[PreparedT]):
    """A node's parameters by its schema: validated, declared, and checked on every change.

    At construction every override is validated (an unknown or misspelt name, a wrong type,
    a value out of bounds, a failed check: :class:`ConfigError` naming the file that set it)
    and every parameter of the schema is declared with its descriptor and value. A runtime
    change (``ros2 param set``) is validated once, in the on-set callback, on the whole
    proposed set, and ``prepare`` builds what the node will use from it (it may reject the
    change too, by raising ConfigError): rejected, the old values stay and the reason names
    the key; accepted, ``on_change`` receives the prepared result and the changed names in
    the post-set callback.

    Parameters
    ----------
    node : the node to declare on.
    schema_ : its :class:`NodeSchema`.
    source : the node's parameter sources (``ParameterSources``, or a fixed string).
    prepare : parsed parameters -> what the node uses (a controller configuration, a plan).
    on_change : called with ``(prepared, changed names)`` after an accepted change.
    base : values the schema's defaults give way to and overrides win over (composed_node:
        the controller section of its ``config_file``).
    """

    def __init__(self, node: Node, schema_: NodeSchema, source: str | Callable[[str], str],
                 prepare: Callable[[Parsed], PreparedT],
                 on_change: Callable[[PreparedT, set[str]], None] | None = None,
                 base: Mapping[str, Any] | None = None) -> None:
        self.node = node
        self.schema = schema_
        self.runtime_source = f"{node.get_name()}: ros2 param set"
        self.parsed = schema_.parse({**(base or {}), **overrides(node)}, source)
        self._prepare = prepare
        self.prepared: PreparedT = prepare(self.parsed)
        for entry in schema_.entries:
            value = self.parsed.values[entry.name]
            if value is None:
                node.declare_parameter(entry.name, _ROS_TYPES[entry.type], descriptor(entry))
            else:
                node.declare_parameter(entry.name, _ros_value(entry, value), descriptor(entry),
                                       ignore_override=True)
        self._on_change = on_change
        self._pending: tuple[Parsed, PreparedT] | None = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def __getitem__(self, prefix: str) -> Any:
        return self.parsed[prefix]

    def _validate(self, changes: list[Parameter]) -> SetParametersResult:
        proposed = dict(self.parsed.values)
        for p in changes:
            proposed[p.name] = None if p.type_ == Parameter.Type.NOT_SET else to_plain(p.value)
        try:
            parsed = self.schema.parse(proposed, self.runtime_source)
            self._pending = (parsed, self._prepare(parsed))
        except ConfigError as exc:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, changes: list[Parameter]) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        self.parsed, self.prepared = pending
        if self._on_change is not None:
            self._on_change(self.prepared, {p.name for p in changes})


def parameter_sources(node_name: str, sources: ParameterSources | None,
                      kwargs: Mapping[str, Any]) -> ParameterSources:
    """The parameter files of a node: ``sources`` (run_node reads the command line), else
    the ``--params-file`` arguments of the node's own ``cli_args``."""
    if sources is not None:
        return sources
    return ParameterSources(node_name, params_files(kwargs.get("cli_args") or []))


def _ros_value(entry: Entry, value: Any) -> Any:
    """A schema value as rclpy declares it (lists for arrays)."""
    return list(value) if entry.is_array else value


EXIT_CLEAN = 0
EXIT_FAILURE = 1
EXIT_INVALID_PARAMETERS = 2


class StartError(RuntimeError):
    """A node could not start (a backend that does not open, a module that is missing); the
    message says why. run_node logs it as FATAL and exits EXIT_FAILURE, no traceback."""


class StopSignals:
    """SIGINT and SIGTERM handlers that ask :func:`run_node`'s loop to end.

    They replace rclpy's, which shut the context down at once: a node could then no longer
    send its last message (the controller's zero command), and the finish hook found the
    middleware gone. Here the loop ends, the hook runs with the context still valid, and
    then rclpy shuts down.

    A node gets more than one signal as a rule (a Ctrl-C under ``ros2 launch`` reaches it
    from the terminal and again from launch, and a Ctrl-C is often typed twice). Once the
    node is down, :meth:`ignore` makes the rest of the process ignore them: Python's exit
    puts back the default action of any signal a Python handler catches, and a second
    SIGINT during the middleware's teardown then killed the process (exit -2, "process has
    died" in launch, at times a KeyboardInterrupt traceback; SIGTERM -15). An ignored signal
    stays ignored through the exit; SIGKILL still ends a process that hangs there.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None

    def install(self) -> None:
        for sig in self.SIGNALS:
            signal.signal(sig, self._on_signal)

    def ignore(self) -> None:
        """Ignore SIGINT and SIGTERM from now on (the node has stopped)."""
        for sig in self.SIGNALS:
            signal.signal(sig, signal.SIG_IGN)

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self.received is None:
            self.received = signum


SINGLE_THREADED, EVENTS = EXECUTORS


def make_executor(kind: str) -> rclpy.executors.Executor:
    """The rclpy executor ``loop.executor`` names: rclpy's SingleThreadedExecutor, or the
    EventsExecutor (rclpy.experimental; far less overhead per callback)."""
    if kind == EVENTS:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return rclpy.executors.SingleThreadedExecutor()


def run_node(factory: Callable[..., NodeT], name: str, args: list[str] | None = None,
             start: Callable[[NodeT], bool] | None = None,
             finish: Callable[[NodeT], None] | None = None) -> int:
    """The ``main`` of every node executable: check the parameter files, init, build, spin,
    clean up; the exit code.

    Parameters
    ----------
    factory : builds the node (after ``rclpy.init``) from ``sources=`` (its parameter
        files, already read and checked); a ConfigError it raises is logged as ``invalid
        parameters: <file>: <key>: <reason>`` (fatal), a StartError as ``could not start:
        <reason>``, never a traceback.
    name : logger name and node name (the section of the parameter files).
    args : command line (None: ``sys.argv``).
    start : run on the new node before spinning; False ends it with EXIT_FAILURE (it logs
        why).
    finish : run before the node is destroyed, on every exit path (a signal, a failed
        start, an error, a requested exit), while the context is still valid if it was
        (the controller's zero command, the bridge's zero torque and disable).

    The node ends its own run by setting ``requested_exit`` (an exit code) after logging the
    reason; SIGINT and SIGTERM end it cleanly, and once it is down they are ignored to the
    end of the process (:class:`StopSignals`; an in-process caller puts its own handlers
    back).

    Returns
    -------
    int
        EXIT_CLEAN (0) after a signal, an external shutdown or a clean requested exit;
        EXIT_FAILURE (1) on a failed ``start`` or a requested failure; EXIT_INVALID_PARAMETERS
        (2) on a parameter file that cannot be read or parsed or invalid parameters.
    """
    argv = list(sys.argv if args is None else args)
    logger = rclpy.logging.get_logger(name)
    try:
        sources = ParameterSources(name, params_files(argv))
    except ConfigError as exc:  # before rcl parses the files and raises an RCLError
        logger.fatal(f"invalid parameters: {exc}")
        return EXIT_INVALID_PARAMETERS
    stop = StopSignals()
    stop.install()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    executor: rclpy.executors.Executor | None = None
    node: NodeT | None = None
    code = EXIT_CLEAN
    try:
        node = factory(sources=sources)
        kind = getattr(node, "executor_kind", SINGLE_THREADED)
        executor = make_executor(kind)
        if kind != SINGLE_THREADED:
            logger.info(f"spinning with rclpy's EventsExecutor (loop.executor: {kind})")
        executor.add_node(node)
        if start is not None and not start(node):
            code = EXIT_FAILURE
        else:
            while stop.received is None and getattr(node, "requested_exit", None) is None:
                executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            code = getattr(node, "requested_exit", None) or EXIT_CLEAN
            if stop.received is not None:
                logger.info(f"{signal.Signals(stop.received).name}: shutting down")
    except ConfigError as exc:
        logger.fatal(f"invalid parameters: {exc}")
        code = EXIT_INVALID_PARAMETERS
    except StartError as exc:
        logger.fatal(f"could not start: {exc}")
        code = EXIT_FAILURE
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # an external shutdown can land between the executor's context check and its
        # wait-set creation ("the given context is not valid"): a shutdown, not an error.
        # Anything else is.
        if rclpy.ok():
            raise
    finally:
        try:
            if node is not None:
                if finish is not None:
                    finish(node)
                if executor is not None:
                    executor.remove_node(node)
                node.destroy_node()
        finally:
            if executor is not None:
                executor.shutdown()
            if rclpy.ok():
                rclpy.shutdown()
            stop.ignore()
    return code


MONITOR_CONTOUR = (*TIME_FIELDS, *CONTOUR_FIELDS)
MONITOR_TRACKING = (*TIME_FIELDS, *TRACKING_FIELDS)
MONITOR_ADAPTIVE = (*TIME_FIELDS, *ADAPTIVE_FIELDS)
"""The field names of the monitoring topics, in the dim label of each message."""


def steady_clock() -> Clock:
    """A monotonic wall clock for timers that must run whatever /clock does (diagnostics,
    watchdogs): with use_sim_time a timer on the node's clock stops when the simulation
    pauses."""
    return Clock(clock_type=ClockType.STEADY_TIME)


class MonitorPublishers:
    """The monitoring topics of a node running ControlCore, in its namespace (MONITOR_QOS):
    ``~/contour_error``, ``~/tracking_error`` and ``~/adaptive_estimate``."""

    def __init__(self, node: Node) -> None:
        def publisher(topic: str, fields: Sequence[str]) -> RowPublisher:
            return RowPublisher(watched_publisher(node, Float64MultiArray, topic, MONITOR_QOS),
                                fields)

        self.contour = publisher("~/contour_error", MONITOR_CONTOUR)
        self.tracking = publisher("~/tracking_error", MONITOR_TRACKING)
        self.adaptive = publisher("~/adaptive_estimate", MONITOR_ADAPTIVE)
        self.heard = Heard(*(t.publisher for t in (self.contour, self.tracking, self.adaptive)))
        """Whether any of the three has a subscriber: one check per step while none has."""

    def publish(self, out: StepOutput) -> None:
        """One step's monitoring values, one message per topic that has a subscriber (see
        :class:`Heard`), each led by the :data:`TIME_FIELDS` (the state's stamp and the step
        count)."""
        if not self.heard():
            return
        for topic, values in ((self.contour, out.contour), (self.tracking, out.tracking),
                              (self.adaptive, out.adaptive)):
            if topic.heard():
                topic.publish((*out.time_values, *values))


def multiarray(fields: Sequence[str], values: Sequence[float]) -> Float64MultiArray:
    """A one-row Float64MultiArray whose dim label lists the field names."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(fields), size=len(fields),
                                          stride=len(fields))]
    msg.data = array("d", values)
    return msg


class RowPublisher:
    """Publishes one-row Float64MultiArrays of fixed fields from one message object, built
    once: a publish only sets ``data`` (rclpy serialises the message during ``publish``, so
    reusing it is safe), which saves the per-message construction of the layout.
    :attr:`heard` says whether anyone subscribes (:class:`Heard`)."""

    def __init__(self, publisher: Publisher, fields: Sequence[str]) -> None:
        self.publisher = publisher
        self.heard = Heard(publisher)
        self.msg = multiarray(fields, [0.0] * len(fields))

    def publish(self, values: Sequence[float]) -> None:
        self.msg.data = array("d", values)
        self.publisher.publish(self.msg)


class CommandPublisher:
    """Torque commands (ros2_control forward-command layout), each tagged with the stamp
    [ns] of the state it answers: dims ``joint names`` (size 2) x ``stamp_ns=<ns>`` (size
    1), published serialised (:class:`~contour_control.nodes.wire.MultiArrayWriter`)."""

    def __init__(self, publisher: Publisher, joint_names: Sequence[str]) -> None:
        self.publisher = publisher
        self._writer = wire.MultiArrayWriter(joint_names)

    def publish_answer(self, tau: Sequence[float], answered_ns: int) -> None:
        self.publisher.publish(self._writer.encode(tau, stamp_tag(answered_ns)))

    def publish_zero(self) -> None:
        """Zero torque, untagged (the answer to whatever state is current)."""
        self.publisher.publish(self._writer.encode((0.0,) * self._writer.n))


def _deserialised(data: bytes, msg_type: type) -> Any:
    """rclpy's own deserialisation of ``data`` as ``msg_type``, for a sample in an
    encapsulation the codec does not read; :class:`wire.WireError` if it fails too."""
    try:
        return deserialize_message(data, msg_type)
    except Exception as exc:  # whatever the middleware's deserialiser raises
        raise wire.WireError(f"not a {msg_type.__name__}: {exc}") from None


def joint_state_fields(reader: wire.JointStateReader, data: bytes) -> wire.JointStateFields:
    """A JointState taken serialised: read by ``reader`` (one per subscription), or by
    rclpy's own deserialisation for a sample in another encapsulation; raises
    :class:`wire.WireError` for one that neither reads."""
    fields = reader.read(data)
    if fields is not None:
        return fields
    msg = _deserialised(data, JointState)
    stamp = msg.header.stamp
    return wire.JointStateFields(stamp.sec, stamp.nanosec, msg.header.frame_id,
                                 tuple(msg.name), tuple(msg.position), tuple(msg.velocity),
                                 tuple(msg.effort))


def multiarray_fields(reader: wire.MultiArrayReader, data: bytes) -> wire.MultiArrayFields:
    """A Float64MultiArray taken serialised, as :func:`joint_state_fields` a JointState."""
    fields = reader.read(data)
    if fields is not None:
        return fields
    msg = _deserialised(data, Float64MultiArray)
    dims = msg.layout.dim
    return wire.MultiArrayFields(tuple(d.label for d in dims), tuple(d.size for d in dims),
                                 tuple(d.stride for d in dims), msg.layout.data_offset,
                                 tuple(msg.data))


def table_message(table: EncodedTable) -> Float64MultiArray:
    """The reference table as a Float64MultiArray (samples x fields)."""
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=label, size=size, stride=stride)
        for label, size, stride in zip(table.labels, table.sizes, table.strides, strict=True)
    ]
    msg.data = table.data
    return msg


def status(name: str, level: int, message: str, values: Mapping[str, Any],
           hardware_id: str = "") -> DiagnosticStatus:
    """One DiagnosticStatus with ``values`` as key/value strings."""
    return DiagnosticStatus(
        level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=_text(v)) for k, v in values.items()],
    )


def diagnostics(node: Node, statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.status = list(statuses)
    return msg


def _text(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def stamp_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time as float seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


OK = 0
WARN = 1
ERROR = 2
