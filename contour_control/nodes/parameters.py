"""Parameter schemas of the nodes, ROS-free: names, types, ranges, read-only flags.

Each node declares exactly the parameters of its schema with a ``ParameterDescriptor``
(type, description, range, read-only) and hands the values, nested by their dots, to the
owner's loader (``contour_control.params``, ``contour_control.planning``,
``hardware_bridge.config``), which validates them as it does for the ROS-free CLI
(:func:`load_arm_values`, :func:`load_controller_values` and :func:`controller_update` do it
for the arm and controller sections). A spec without a default is taken from the parameter
file; an optional one that the file does not set is left out, so the loader's default
applies. ``node.*`` parameters belong to the node shell itself (loop trigger, rates,
decimation) and have defaults here.

The bridge's ``backend.*`` and ``safety.*`` specs are derived from the bridge helper's
config dataclasses, so they follow that module when it changes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from contour_control.control.factory import ControllerConfig
from contour_control.params import ArmConfig, ModelError, Section, load_arm, load_controller
from hardware_bridge.config import (
    CanConfig,
    DriveConfig,
    SafetyConfig,
    SerialConfig,
    SimConfig,
)

DOUBLE = "double"
INTEGER = "integer"
BOOL = "bool"
STRING = "string"
DOUBLE_ARRAY = "double_array"
INTEGER_ARRAY = "integer_array"
STRING_ARRAY = "string_array"
TYPES = (DOUBLE, INTEGER, BOOL, STRING, DOUBLE_ARRAY, INTEGER_ARRAY, STRING_ARRAY)


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One declared parameter.

    Attributes
    ----------
    name : dotted ROS parameter name (``surface.c1``).
    type : one of :data:`TYPES`.
    description : what it is, with its unit.
    read_only : structural: fixed at start-up (changing it needs a restart).
    default : value when the parameter file does not set it; None = from the file.
    optional : the file may leave it out (the owner's loader then uses its default).
    minimum, maximum : range of a scalar number (enforced by rclpy through the descriptor).
    """

    name: str
    type: str
    description: str
    read_only: bool = False
    default: Any = None
    optional: bool = False
    minimum: float | None = None
    maximum: float | None = None

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown parameter type {self.type!r}")


def _arm() -> list[ParamSpec]:
    return [
        ParamSpec("arm.masses_kg", DOUBLE_ARRAY, "link masses m1, m2 [kg]", True),
        ParamSpec("arm.link_lengths_m", DOUBLE_ARRAY, "link lengths l1, l2 [m]", True),
        ParamSpec("arm.com_distances_m", DOUBLE_ARRAY, "joint to centre of mass r1, r2 [m]",
                  True),
        ParamSpec("arm.inertias_kgm2", DOUBLE_ARRAY, "link inertias I1, I2 [kg m^2]", True),
        ParamSpec("arm.gravity_mps2", DOUBLE, "gravity g [m/s^2]", True),
        ParamSpec("arm.joint_names", STRING_ARRAY, "joint names, the order of every array",
                  True),
    ]


ARM_PARAMS: tuple[ParamSpec, ...] = tuple(_arm())
"""The shared ``/**: arm`` parameters every node reads."""

CONTROLLER_NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("node.trigger", STRING,
              "when to run a control step: 'state' (every new joint state) or 'timer'",
              True, "state"),
    ParamSpec("node.rate_hz", DOUBLE,
              "control rate [Hz]: the timer rate, and 1/dt of the controller's integrator",
              True, 1000.0, minimum=1.0, maximum=10000.0),
    ParamSpec("node.monitor_decimation", INTEGER,
              "publish the monitoring topics every N control steps", False, 1,
              minimum=1, maximum=100000),
    ParamSpec("node.diagnostics_period_s", DOUBLE, "period of /diagnostics [s]", True, 1.0,
              minimum=0.01, maximum=60.0),
)

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("controller.type", STRING, "pid | ntsmc | antsmc | ccc_pid | ccc_ntsmc | "
              "ccc_antsmc", True),
    ParamSpec("controller.model_coriolis", STRING, "Coriolis form of the controller's model",
              True),
    ParamSpec("controller.gain_scale_nm_per_unit", DOUBLE,
              "multiplies every torque-producing gain (docs/model.md)"),
    ParamSpec("pid.kp", DOUBLE_ARRAY, "PID proportional gains [N m/rad] (before gain scale)"),
    ParamSpec("pid.ki", DOUBLE_ARRAY, "PID integral gains [N m/(rad s)]"),
    ParamSpec("pid.kd", DOUBLE_ARRAY, "PID derivative gains [N m s/rad]"),
    ParamSpec("pid.integral_limit_rad_s", DOUBLE_ARRAY, "PID integral clamp [rad s]"),
    ParamSpec("surface.c1", DOUBLE_ARRAY, "sliding surface gains c1 (eq 11)"),
    ParamSpec("surface.c2", DOUBLE_ARRAY, "sliding surface gains c2 (eq 11)"),
    ParamSpec("surface.eta", DOUBLE_ARRAY, "reaching law gains eta"),
    ParamSpec("surface.alpha", INTEGER, "terminal exponent numerator alpha (odd, eq 11)"),
    ParamSpec("surface.beta", INTEGER, "terminal exponent denominator beta (odd, eq 11)"),
    ParamSpec("surface.singularity_threshold_rad", DOUBLE,
              "error below which the terminal term is regularised [rad]"),
    ParamSpec("switching.upsilon", DOUBLE_ARRAY, "switching gains upsilon [N m]"),
    ParamSpec("switching.norm", STRING, "switching function norm"),
    ParamSpec("ntsmc.uncertainty_bound_nm", DOUBLE, "NTSMC uncertainty bound [N m] (eq 21)"),
    ParamSpec("antsmc.xi", DOUBLE, "adaptation rate xi (eq 26)"),
    ParamSpec("antsmc.adaptive_law", STRING, "adaptive law variant", True),
    ParamSpec("antsmc.switching_gain", STRING, "switching gain variant", True),
    ParamSpec("antsmc.estimate_limit_nm", DOUBLE_ARRAY, "bound of the estimate K-hat [N m]"),
    ParamSpec("ccc.kp", DOUBLE, "cross-coupling proportional gain (eq 42)"),
    ParamSpec("ccc.kd", DOUBLE, "cross-coupling derivative gain (eq 42)"),
    ParamSpec("ccc.sign", STRING, "sign convention of the coupling term (eq 42)"),
    ParamSpec("model_error.mass_scale", DOUBLE_ARRAY,
              "controller model masses / true masses", True),
    ParamSpec("model_error.inertia_scale", DOUBLE_ARRAY,
              "controller model inertias / true inertias", True),
)
"""The lead's ``controller_node`` keys (contour_control.params.load_controller)."""
_CONTROLLER_NAMES = frozenset(s.name for s in CONTROLLER_PARAMS)

PLANNER_NODE_PARAMS: tuple[ParamSpec, ...] = ()

PLANNER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("path.x", DOUBLE_ARRAY, "waypoint x [path units]"),
    ParamSpec("path.y", DOUBLE_ARRAY, "waypoint y [path units]"),
    ParamSpec("path.unit_m", DOUBLE, "metres per path unit [m]"),
    ParamSpec("path.segment_types", STRING_ARRAY, "line | arc_ccw | arc_cw per segment",
              optional=True),
    ParamSpec("path.arc_centre_x", DOUBLE_ARRAY, "arc centre x per segment [path units]",
              optional=True),
    ParamSpec("path.arc_centre_y", DOUBLE_ARRAY, "arc centre y per segment [path units]",
              optional=True),
    ParamSpec("planner.profile", STRING, "timing profile", optional=True),
    ParamSpec("planner.elbow", INTEGER, "elbow branch +1 / -1", optional=True),
    ParamSpec("planner.timing", STRING, "duration | speed", optional=True),
    ParamSpec("planner.segment_durations_s", DOUBLE_ARRAY, "segment durations [s]",
              optional=True),
    ParamSpec("planner.segment_speeds_mps", DOUBLE_ARRAY, "segment speeds [m/s]",
              optional=True),
    ParamSpec("planner.blend", STRING, "corner blend mode", optional=True),
    ParamSpec("planner.max_acceleration_mps2", DOUBLE, "blend acceleration [m/s^2]",
              optional=True),
    ParamSpec("planner.blend_time_s", DOUBLE, "blend duration [s]", optional=True),
    ParamSpec("planner.start", STRING, "start condition", optional=True),
    ParamSpec("planner.end", STRING, "end condition", optional=True),
    ParamSpec("planner.singularity_margin", DOUBLE, "minimum |sin q2| along the path",
              optional=True),
    ParamSpec("planner.table_period_s", DOUBLE,
              "spacing of the published reference table [s]", optional=True),
    ParamSpec("planner.precompensation.mode", STRING, "joint lead precompensation",
              optional=True),
    ParamSpec("planner.precompensation.lead_time_s", DOUBLE_ARRAY,
              "per-joint lead time [s]", optional=True),
)
"""The planner helper's ``planner_node`` keys (contour_control.planning.load_planner_section)."""


def _type_of(value: Any) -> str:
    if isinstance(value, bool):
        return BOOL
    if isinstance(value, int):
        return INTEGER
    if isinstance(value, float):
        return DOUBLE
    if isinstance(value, str):
        return STRING
    if isinstance(value, tuple) and value:
        inner = _type_of(value[0])
        if inner in (DOUBLE, INTEGER, STRING):
            return f"{inner}_array"
    raise TypeError(f"no ROS parameter type for {value!r}")


def matches_type(spec_type: str, value: Any) -> bool:
    """Whether a plain (YAML) value has the ROS parameter type ``spec_type`` as rclpy sees it
    (a double must be written 1.0, not 1; arrays are non-empty and of one type)."""
    scalar = {
        DOUBLE: lambda v: isinstance(v, float),
        INTEGER: lambda v: isinstance(v, int) and not isinstance(v, bool),
        BOOL: lambda v: isinstance(v, bool),
        STRING: lambda v: isinstance(v, str),
    }
    if spec_type.endswith("_array"):
        inner = scalar[spec_type.removesuffix("_array")]
        return isinstance(value, (list, tuple)) and bool(value) and all(inner(v) for v in value)
    return scalar[spec_type](value)


def specs_from_dataclass(prefix: str, cls: type, read_only: bool = True) -> list[ParamSpec]:
    """Optional specs for every field of a config dataclass, typed from its defaults."""
    out = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        out.append(ParamSpec(f"{prefix}.{f.name}", _type_of(default),
                             f"{cls.__name__}.{f.name} (default {default!r})",
                             read_only, optional=True))
    return out


BRIDGE_NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("node.publish_clock", BOOL,
              "lockstep: publish /clock = sample time (for nodes with use_sim_time)", True,
              True),
    ParamSpec("node.diagnostics_period_s", DOUBLE, "period of /diagnostics [s]", True, 1.0,
              minimum=0.01, maximum=60.0),
)

BRIDGE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("plant.coriolis", STRING, "Coriolis form of the simulated arm", True),
    ParamSpec("plant.torque_saturation", BOOL, "saturate the simulated actuators", True),
    ParamSpec("plant.torque_limit_nm", DOUBLE_ARRAY, "simulated actuator limits [N m]", True),
    ParamSpec("uncertainty.scale", DOUBLE, "scale of the lumped uncertainty", True),
    ParamSpec("fault.onset_time_s", DOUBLE_ARRAY, "actuator fault onset per joint [s]", True),
    ParamSpec("fault.evolution_rate_per_s", DOUBLE_ARRAY, "fault evolution rate [1/s]", True),
    ParamSpec("fault.magnitude_scale", DOUBLE_ARRAY, "fault magnitude per joint", True),
    ParamSpec("backend.type", STRING, "sim | can | serial", True, optional=True),
    ParamSpec("backend.rate_hz", DOUBLE, "bridge cycle rate [Hz]", True, optional=True),
    ParamSpec("backend.mode", STRING, "lockstep | free_run", True, optional=True),
    *specs_from_dataclass("backend.drive", DriveConfig),
    *specs_from_dataclass("backend.sim", SimConfig),
    *specs_from_dataclass("backend.can", CanConfig),
    *specs_from_dataclass("backend.serial", SerialConfig),
    *specs_from_dataclass("safety", SafetyConfig),
)
"""The bridge helper's ``bridge_node`` keys (hardware_bridge.config.load_bridge_config)."""

NODE_SCHEMAS: dict[str, tuple[ParamSpec, ...]] = {
    "planner_node": ARM_PARAMS + PLANNER_PARAMS + PLANNER_NODE_PARAMS,
    "controller_node": ARM_PARAMS + CONTROLLER_PARAMS + CONTROLLER_NODE_PARAMS,
    "bridge_node": ARM_PARAMS + BRIDGE_PARAMS + BRIDGE_NODE_PARAMS,
}
"""Every parameter each node declares (``use_sim_time`` aside, which rclpy declares)."""

COMPOSED_NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("config_file", STRING,
              "parameter file with the planner_node, controller_node and bridge_node sections",
              True),
    ParamSpec("node.backend_type", STRING,
              "backend: sim | can | serial (empty: backend.type of config_file)", True, ""),
    ParamSpec("node.rate_hz", DOUBLE, "loop rate [Hz] (default: backend.rate_hz)", True,
              0.0, minimum=0.0, maximum=10000.0),
    ParamSpec("node.monitor_decimation", INTEGER,
              "publish the monitoring topics every N loop cycles", False, 10,
              minimum=1, maximum=100000),
    ParamSpec("node.realtime", BOOL,
              "try SCHED_FIFO, mlockall and CPU affinity for the loop thread", True, False),
    ParamSpec("node.priority", INTEGER, "SCHED_FIFO priority", True, 80, minimum=1,
              maximum=99),
    ParamSpec("node.cpu", INTEGER, "CPU to pin the loop thread to (-1: no pinning)", True,
              -1, minimum=-1, maximum=1023),
    ParamSpec("node.duration_s", DOUBLE, "stop the loop after this time (0: run on)", True,
              0.0, minimum=0.0, maximum=1.0e6),
    ParamSpec("node.diagnostics_period_s", DOUBLE, "period of /diagnostics [s]", True, 1.0,
              minimum=0.01, maximum=60.0),
)
NODE_SCHEMAS["composed_node"] = COMPOSED_NODE_PARAMS + CONTROLLER_PARAMS
"""composed_node: its own parameters, then controller_node's (values from ``config_file``)."""


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{'a.b': 1, 'a.c': 2}`` -> ``{'a': {'b': 1, 'c': 2}}``."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def flatten(nested: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Inverse of :func:`nest`: dotted names of every leaf."""
    out: dict[str, Any] = {}
    for key, value in nested.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def subset(values: Mapping[str, Any], specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """The entries of ``values`` named by ``specs`` (unset optional ones left out)."""
    names = {s.name for s in specs}
    return {k: v for k, v in values.items() if k in names and v is not None}


def to_plain(value: Any) -> Any:
    """ROS parameter values (array.array, numpy arrays) as plain lists for the loaders."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    return list(value)


def load_arm_values(values: Mapping[str, Any], source: str) -> ArmConfig:
    """The ``arm.*`` parameters (dotted names) through the lead's loader (raises ConfigError)."""
    return load_arm(Section(nest(subset(values, ARM_PARAMS)), source))


def load_controller_values(
    values: Mapping[str, Any], source: str
) -> tuple[ControllerConfig, ModelError]:
    """The controller parameters (dotted names) through the lead's loader (raises
    ConfigError); other entries of ``values`` are ignored."""
    return load_controller(Section(nest(subset(values, CONTROLLER_PARAMS)), source))


def controller_update(values: Mapping[str, Any], changed: Iterable[str], source: str
                      ) -> ControllerConfig | None:
    """After an accepted parameter change: the controller configuration to swap in when one
    of the ``changed`` names is a controller parameter, else None (nothing to rebuild)."""
    if _CONTROLLER_NAMES.isdisjoint(changed):
        return None
    return load_controller_values(values, source)[0]

