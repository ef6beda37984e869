"""rclpy helpers shared by the node shells: start-up, QoS, parameters, message building."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, TypeVar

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
from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from contour_control.nodes import parameters as schema
from contour_control.nodes.control_core import (
    ADAPTIVE_FIELDS,
    CONTOUR_FIELDS,
    TRACKING_FIELDS,
    StepOutput,
)
from contour_control.nodes.joint_input import stamp_tag
from contour_control.nodes.parameters import ParamSpec
from contour_control.nodes.reference_table import EncodedTable
from contour_control.params import ConfigError

NodeT = TypeVar("NodeT", bound=Node)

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

_ROS_TYPES = {
    schema.DOUBLE: Parameter.Type.DOUBLE,
    schema.INTEGER: Parameter.Type.INTEGER,
    schema.BOOL: Parameter.Type.BOOL,
    schema.STRING: Parameter.Type.STRING,
    schema.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
    schema.INTEGER_ARRAY: Parameter.Type.INTEGER_ARRAY,
    schema.STRING_ARRAY: Parameter.Type.STRING_ARRAY,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of a spec (type, description, read-only, range)."""
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.minimum is not None and spec.maximum is not None:
        if spec.type == schema.INTEGER:
            d.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                            to_value=int(spec.maximum), step=1)]
        elif spec.type == schema.DOUBLE:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum),
                                                         to_value=float(spec.maximum),
                                                         step=0.0)]
    return d


def run_node(factory: Callable[[], NodeT], name: str, args: list[str] | None = None,
             start: Callable[[NodeT], bool] | None = None,
             finish: Callable[[NodeT], None] | None = None) -> int:
    """The ``main`` of every node executable: init, build, spin, clean up; the exit code.

    Parameters
    ----------
    factory : builds the node (after ``rclpy.init``); a ConfigError it raises is logged as
        ``invalid parameters: ...`` (fatal) and gives exit code 1, never a traceback.
    name : logger name for that message.
    args : command line for ``rclpy.init`` (None: ``sys.argv``).
    start : run on the new node before spinning; False means exit code 1 without spinning.
    finish : run before the node is destroyed (also after Ctrl-C or an external shutdown),
        e.g. to leave the actuators at zero torque.

    Returns
    -------
    int
        0 after Ctrl-C / external shutdown (also when the shutdown races the executor's
        wait set), 1 on invalid parameters or a failed ``start``.
    """
    rclpy.init(args=args)
    node: NodeT | None = None
    code = 0
    try:
        node = factory()
        if start is not None and not start(node):
            code = 1
        else:
            rclpy.spin(node)
    except ConfigError as exc:
        rclpy.logging.get_logger(name).fatal(f"invalid parameters: {exc}")
        code = 1
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # Ctrl-C's shutdown can land between the executor's context check and its wait-set
        # creation ("the given context is not valid"): a shutdown, not an error. Anything
        # else is.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            if finish is not None:
                finish(node)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def declare(node: Node, specs: Iterable[ParamSpec], source: str,
            values_from_file: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Declare every spec on ``node``; returns the set values by name (unset ones left out).

    ``values_from_file`` (optional) gives the value of specs without a default of their own
    (composed_node: its config file's sections); a parameter override still wins.

    Raises
    ------
    ConfigError
        A value of the wrong type in the parameter file, or a required parameter missing.
    """
    values: dict[str, Any] = {}
    from_file = values_from_file or {}
    for spec in specs:
        ros_type = _ROS_TYPES[spec.type]
        try:
            if spec.default is not None:
                node.declare_parameter(spec.name, spec.default, descriptor(spec))
            elif spec.name in from_file:
                value = from_file[spec.name]
                if not schema.matches_type(spec.type, value):
                    raise ConfigError(source, spec.name, f"expected a {spec.type}, got {value!r}")
                node.declare_parameter(spec.name, value, descriptor(spec))
            else:
                node.declare_parameter(spec.name, ros_type, descriptor(spec))
        except InvalidParameterTypeException as exc:
            raise ConfigError(source, spec.name, f"expected a {spec.type}: {exc}") from exc
        try:
            value = node.get_parameter(spec.name).value
        except ParameterUninitializedException:
            if not spec.optional:
                raise ConfigError(source, spec.name, "missing") from None
            continue
        values[spec.name] = schema.to_plain(value)
    return values


def overlay(values: Mapping[str, Any], changes: Sequence[Parameter]) -> dict[str, Any]:
    """``values`` with the proposed parameter changes applied (unset ones removed)."""
    out = dict(values)
    for p in changes:
        if p.type_ == Parameter.Type.NOT_SET:
            out.pop(p.name, None)
        else:
            out[p.name] = schema.to_plain(p.value)
    return out


def check_controller(values: Mapping[str, Any], changes: Sequence[Parameter], source: str
                     ) -> SetParametersResult:
    """The on-set check of a node with the controller parameters, without side effects: the
    whole proposed set through the lead's loader; a ConfigError rejects the change with its
    message (the old gains stay)."""
    try:
        schema.load_controller_values(overlay(values, changes), source)
    except ConfigError as exc:
        return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


class MonitorPublishers:
    """The monitoring topics of a node running ControlCore, in its namespace (MONITOR_QOS):
    ``~/contour_error``, ``~/tracking_error`` and ``~/adaptive_estimate``."""

    def __init__(self, node: Node) -> None:
        def publisher(topic: str) -> Publisher:
            return node.create_publisher(Float64MultiArray, topic, MONITOR_QOS)

        self.contour = publisher("~/contour_error")
        self.tracking = publisher("~/tracking_error")
        self.adaptive = publisher("~/adaptive_estimate")

    def publish(self, out: StepOutput) -> None:
        """One step's monitoring values, one message per topic."""
        self.contour.publish(multiarray(CONTOUR_FIELDS, out.contour))
        self.tracking.publish(multiarray(TRACKING_FIELDS, out.tracking))
        self.adaptive.publish(multiarray(ADAPTIVE_FIELDS, out.adaptive))


def multiarray(fields: Sequence[str], values: Sequence[float]) -> Float64MultiArray:
    """A one-row Float64MultiArray whose dim label lists the field names."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(fields), size=len(fields),
                                          stride=len(fields))]
    msg.data = [float(v) for v in values]
    return msg


def command_message(joint_names: Sequence[str], tau: Sequence[float], answered_ns: int
                    ) -> Float64MultiArray:
    """A torque command (ros2_control forward-command layout) tagged with the stamp [ns] of
    the state it answers: dims ``joint names`` (size 2) x ``stamp_ns=<ns>`` (size 1)."""
    msg = multiarray(joint_names, tau)
    msg.layout.dim.append(MultiArrayDimension(label=stamp_tag(answered_ns), size=1, stride=1))
    return msg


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
