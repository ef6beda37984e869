"""The ``bridge_node`` parameters: backend, drive units, simulated rig, links, safety.

Each group is a frozen dataclass whose fields are the parameters (:mod:`contour_control.schema`);
:data:`BRIDGE_SCHEMA` lists them with the shared ``/**`` groups and the checks across groups,
and :func:`bridge_config` turns the parsed groups into the :class:`BridgeConfig` the backends
take. :func:`load_bridge_config` validates a section given as a mapping (nested or dotted);
a whole parameter file goes through :func:`contour_control.params.load_bridge_file`.
Every mistake raises :class:`~contour_control.schema.ConfigError` naming the dotted key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from contour_control.model.plant import Plant, PlantConfig, PlantSettings
from contour_control.model.two_link import TwoLinkParams
from contour_control.model.uncertainty import ActuatorFault, UncertaintyConfig
from contour_control.schema import (
    ConfigError,
    Group,
    Invalid,
    NodeSchema,
    Parsed,
    flatten,
    param,
)
from contour_control.shared import SHARED_GROUPS

BACKEND_TYPES = ("sim", "can", "serial")
MODES = ("lockstep", "free_run")
LOCKSTEP_ENDS = RUN_ON, PAUSE, REPEAT = ("run_on", "pause", "repeat")
"""What a lockstep simulation does when its reference is over (``backend.sim.at_end``)."""
CAN_OP_MODES = ("cst", "pt")
#: CiA 402 modes of operation (0x6060) for the ``backend.can.op_mode`` names.
CAN_OP_MODE_CODES = {"cst": 10, "pt": 4}
#: CiA 402 abort connection option codes (0x6007) for ``backend.can.comm_loss_action``.
COMM_LOSS_ACTION_CODES = {"fault": 1, "disable_voltage": 2, "quick_stop": 3}
COMM_LOSS_ACTIONS = tuple(COMM_LOSS_ACTION_CODES)
CAN_INTERFACES = ("socketcan", "virtual", "pcan", "kvaser", "ixxat", "vector", "slcan",
                  "gs_usb")
"""python-can interfaces accepted for ``backend.can.interface``: local adapters and the
in-process ``virtual`` bus (tests). Network interfaces (socketcand and the IP ones) are
refused: they would carry the arm's torques beyond this machine."""
#: A device-side timeout (card watchdog, drive heartbeat consumer) spans at least this many
#: control periods, so that a healthy cycle never trips it.
MIN_DEVICE_TIMEOUT_PERIODS = 10
#: The free-run watchdog spans at least this many periods (one late tick must not trip it).
MIN_WATCHDOG_PERIODS = 2
INT32_MAX = 2**31 - 1


@dataclass(frozen=True, slots=True)
class BackendSettings:
    """``backend``: which backend, and how its cycle is clocked."""

    type: str = param("sim", doc="sim (simulated plant), can (CiA 402 drives) or serial "
                      "(motion card); rig.launch.py bridge:= sets it", choices=BACKEND_TYPES)
    mode: str = param("lockstep", doc="lockstep: one plant step per command, /clock = "
                      "sample time (sim only); free_run: the wall clock at loop.rate_hz",
                      choices=MODES)


@dataclass(frozen=True, slots=True)
class DriveConfig:
    """``backend.drive``: transmission, encoder and drive units of each joint."""

    gear_ratio: tuple[float, float] = param(
        (1.0, 1.0), doc="motor revolutions per joint revolution (CiA 402 0x6091)",
        gt=0.0, le=1e4)
    encoder_counts_per_rev: tuple[int, int] = param(
        (10000, 10000), doc="encoder counts per motor revolution (0x608F; 2500 lines in "
        "quadrature: 10000)", ge=1, le=INT32_MAX)
    rated_torque_nm: tuple[float, float] = param(
        (10.0, 10.0), doc="motor rated torque, the base of the per-mille torque units "
        "(0x6076)", unit="N m", gt=0.0, le=1e4)
    max_torque_permille: tuple[int, int] = param(
        (3000, 3000), doc="the drive's torque limit in per-mille of rated torque (0x6072)",
        ge=1, le=32767)
    velocity_units_per_rev_s: tuple[float, float] | None = param(
        None, doc="drive velocity units per motor rev/s (unset: counts/s, = "
        "encoder_counts_per_rev)", gt=0.0, le=1e9)
    polarity: tuple[int, int] = param((1, 1), doc="+1 or -1: joint direction against the "
                                      "motor's", ge=-1, le=1, odd=True)
    position_offset_rad: tuple[float, float] = param(
        (0.0, 0.0), doc="joint angle at motor count 0", unit="rad", ge=-100.0, le=100.0)

    @property
    def velocity_units(self) -> tuple[float, float]:
        """Drive velocity units per motor rev/s of each joint."""
        if self.velocity_units_per_rev_s is not None:
            return self.velocity_units_per_rev_s
        return float(self.encoder_counts_per_rev[0]), float(self.encoder_counts_per_rev[1])

    @property
    def max_joint_torque_nm(self) -> tuple[float, float]:
        """The drives' torque limit at the joints [N m]."""
        return (
            self.gear_ratio[0] * self.rated_torque_nm[0] * self.max_torque_permille[0] / 1000.0,
            self.gear_ratio[1] * self.rated_torque_nm[1] * self.max_torque_permille[1] / 1000.0,
        )


@dataclass(frozen=True, slots=True)
class SimConfig:
    """``backend.sim``: the simulated rig, used by the sim backend, the device simulators
    and contour-sim (initial state, sub-steps). With every realism switch off the rig is
    exactly :meth:`Plant.rk4_step`."""

    substeps: int = param(1, doc="RK4 sub-steps of the plant per loop period", ge=1,
                          le=1000)
    initial_position_rad: tuple[float, float] = param(
        (0.0, 0.0), doc="joint angles at the start", unit="rad", ge=-100.0, le=100.0)
    initial_velocity_rad_s: tuple[float, float] = param(
        (0.0, 0.0), doc="joint speeds at the start", unit="rad/s", ge=-100.0, le=100.0)
    quantize_encoder: bool = param(False, doc="report positions in whole encoder counts and "
                                   "speeds as count differences (not in contour-sim)")
    saturate_torque: bool = param(False, doc="saturate at the drives' limit (backend.drive; "
                                  "not in contour-sim)")
    friction_coulomb_nm: tuple[float, float] = param(
        (0.0, 0.0), doc="Coulomb friction per joint (not in contour-sim)", unit="N m",
        ge=0.0, le=1e3)
    friction_viscous_nm_s_per_rad: tuple[float, float] = param(
        (0.0, 0.0), doc="viscous friction per joint (not in contour-sim)", unit="N m s/rad",
        ge=0.0, le=1e3)
    actuation_delay_cycles: int = param(0, doc="cycles from a command to its torque (not in "
                                        "contour-sim)", ge=0, le=1000)
    brake_when_disabled: bool = param(True, doc="hold the arm still while disabled (a "
                                      "brake); false: it falls under gravity")
    lockstep_timeout_s: float = param(
        1.0, doc="lockstep: wall time without a command before the bridge trips (sim time "
        "stops while it waits; a state is offered again after half of it)", unit="s",
        ge=0.01, le=60.0)
    real_time_factor: float = param(
        0.0, doc="lockstep: simulated seconds per wall second at most (1: watchable in real "
        "time; 0: as fast as the controller answers)", ge=0.0, le=100.0)
    at_end: str = param(
        "run_on", doc="lockstep, when the reference is over (after hold_s): run_on (keep "
        "stepping), pause (stop stepping: no CPU; activate again to rerun) or repeat (the "
        "arm back to its initial state, the run again)", choices=LOCKSTEP_ENDS)
    hold_s: float = param(0.5, doc="lockstep: simulated time held at the end of the reference "
                          "before at_end", unit="s", ge=0.0, le=60.0)


@dataclass(frozen=True, slots=True)
class CanConfig:
    """``backend.can``: CANopen CiA 402 drives, one entry per joint where it is a list.

    ``master_node_id``, ``heartbeat_timeout_s`` and ``comm_loss_action`` set up the drives'
    reaction to a lost master: the backend produces a heartbeat (COB-ID 0x700 +
    ``master_node_id``) from its cycle and writes each drive's consumer heartbeat time
    (0x1016 sub 1) and abort connection option code (0x6007, see
    :data:`COMM_LOSS_ACTION_CODES`).

    Attributes
    ----------
    write_scaling : False (default): read each drive's motor rated torque (0x6076), position
        encoder resolution (0x608F) and gear ratio (0x6091) and refuse to start if one
        differs from ``backend.drive``; True: write ``backend.drive``'s values to them first
        (a read-only object is then only checked), then check.
    vendor_ids, product_codes : per joint, the identity (0x1018 sub 1 vendor id, sub 2
        product code, UNSIGNED32) the drive at ``node_ids[j]`` must report; 0: not checked.
        Catches swapped node ids or a drive of another type.
    """

    interface: str = param("socketcan", doc="python-can interface (local buses only: the "
                           "network interfaces would carry the torques off this machine)",
                           choices=CAN_INTERFACES)
    channels: tuple[str, str] = param(("can0", "can0"), doc="bus of each joint's drive")
    bitrate: int = param(1_000_000, doc="bus bit rate (must match the drives and `ip link`)",
                         unit="bit/s", ge=10_000, le=1_000_000)
    node_ids: tuple[int, int] = param((1, 2), doc="CANopen node id of each joint's drive",
                                      ge=1, le=127)
    op_mode: str = param("cst", doc="cyclic synchronous torque (cst, 10) or profile torque "
                         "(pt, 4)", choices=CAN_OP_MODES)
    configure_pdos: bool = param(True, doc="map the PDOs by SDO at start (false: use and "
                                 "check the drives' own mapping)")
    response_timeout_s: float = param(0.01, doc="wait for the TPDOs after each SYNC",
                                      unit="s", gt=0.0, le=1.0)
    missed_feedback_limit: int = param(3, doc="SYNC periods without feedback before the "
                                       "fault latches", ge=1, le=1000)
    enable_max_cycles: int = param(200, doc="CiA 402 state-machine steps allowed to enable",
                                   ge=1, le=100_000)
    sdo_timeout_s: float = param(0.5, doc="SDO response timeout", unit="s", gt=0.0, le=10.0)
    master_node_id: int = param(127, doc="node id of the master's heartbeat (0x700 + id), "
                                "sent from the cycle", ge=1, le=127)
    heartbeat_timeout_s: float = param(
        0.1, doc="each drive's consumer heartbeat time (0x1016 sub 1), whole ms, >= 10 "
        "periods", unit="s", ge=0.001, le=65.535)
    comm_loss_action: str = param("quick_stop", doc="0x6007 on each drive: quick_stop (3), "
                                  "disable_voltage (2) or fault (1)", choices=COMM_LOSS_ACTIONS)
    write_scaling: bool = param(False, doc="write backend.drive's rated torque (0x6076), "
                                "encoder resolution (0x608F) and gear ratio (0x6091) to the "
                                "drives before checking them (false: read and refuse a "
                                "mismatch)")
    vendor_ids: tuple[int, int] = param((0, 0), doc="vendor id (0x1018 sub 1) each joint's "
                                        "drive must report (0: not checked)", ge=0,
                                        le=0xFFFFFFFF)
    product_codes: tuple[int, int] = param((0, 0), doc="product code (0x1018 sub 2) each "
                                           "joint's drive must report (0: not checked)",
                                           ge=0, le=0xFFFFFFFF)

    @property
    def heartbeat_timeout_ms(self) -> int:
        """The drives' consumer heartbeat time as written to 0x1016 [ms]."""
        return round(self.heartbeat_timeout_s * 1000.0)

    def check(self) -> None:
        for i, ch in enumerate(self.channels):
            if not ch.strip():
                raise Invalid(f"channels[{i}]", "must not be empty")
        if self.channels[0] == self.channels[1] and self.node_ids[0] == self.node_ids[1]:
            raise Invalid("node_ids", "two joints on one bus need different node ids")
        if self.master_node_id in self.node_ids:
            raise Invalid("master_node_id", f"{self.master_node_id} is a drive's node id; the "
                          "master's heartbeat (0x700 + id) needs an id of its own")
        ms = self.heartbeat_timeout_s * 1000.0
        if abs(ms - round(ms)) > 1e-6:
            raise Invalid("heartbeat_timeout_s", "must be a whole number of milliseconds "
                          f"(0x1016 holds u16 ms), got {self.heartbeat_timeout_s}")


@dataclass(frozen=True, slots=True)
class SerialConfig:
    """``backend.serial``: motion card behind a serial link.

    ``card_watchdog_ms`` is sent in ENABLE: the card removes torque by itself when no TORQUE
    frame has arrived for that long on its own clock, whether SYNCs arrive or not.
    """

    port: str = param("/dev/ttyACM0", doc="serial port or pyserial URL")
    baudrate: int = param(1_000_000, doc="baud rate (>= 1 Mbaud for 1 kHz, docs/hardware.md)",
                          unit="bit/s", ge=1200, le=100_000_000)
    response_timeout_s: float = param(0.01, doc="wait for STATE after each SYNC", unit="s",
                                      gt=0.0, le=1.0)
    missed_feedback_limit: int = param(3, doc="cycles without STATE before the fault latches",
                                       ge=1, le=1000)
    card_watchdog_ms: int = param(100, doc="sent in ENABLE: the card's own-clock TORQUE "
                                  "timeout, >= 10 periods", unit="ms", ge=1, le=65535)
    enable_timeout_s: float = param(0.5, doc="wait for the card to enable", unit="s", gt=0.0,
                                    le=10.0)

    def check(self) -> None:
        if not self.port.strip():
            raise Invalid("port", "must not be empty")


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    """``safety``: the backend-independent safety layer (hardware_bridge.safety)."""

    command_timeout_s: float = param(
        0.05, doc="free-run watchdog: longest time without an accepted command (lockstep "
        "uses backend.sim.lockstep_timeout_s)", unit="s", ge=1e-3, le=0.5)
    torque_limit_nm: tuple[float, float] = param(
        (20.0, 20.0), doc="clamp of every commanded torque per joint (at most the actuators' "
        "limit)", unit="N m", gt=0.0, le=1e6)
    position_min_rad: tuple[float, float] = param((-3.15, -3.15), doc="lowest joint angle "
                                                  "before a trip", unit="rad", ge=-100.0,
                                                  le=100.0)
    position_max_rad: tuple[float, float] = param((3.15, 3.15), doc="highest joint angle "
                                                  "before a trip", unit="rad", ge=-100.0,
                                                  le=100.0)
    following_error_rad: tuple[float, float] = param(
        (0.3, 0.3), doc="largest |q - q_d| per joint before a trip (against the planner's "
        "reference)", unit="rad", gt=0.0, le=100.0, eq="10")
    contour_error_m: float = param(0.02, doc="largest |contour error| before a trip",
                                   unit="m", gt=0.0, le=10.0, eq="40")

    def check(self) -> None:
        for i in range(2):
            if self.position_min_rad[i] >= self.position_max_rad[i]:
                raise Invalid(f"position_max_rad[{i}]", f"must be greater than "
                              f"position_min_rad[{i}] ({self.position_min_rad[i]})")


@dataclass(frozen=True, slots=True)
class BridgeNodeSettings:
    """``node``: the bridge node shell."""

    publish_clock: bool = param(True, doc="lockstep: publish /clock = sample time (for nodes "
                                "with use_sim_time)")
    diagnostics_period_s: float = param(1.0, doc="period of /diagnostics", unit="s",
                                        ge=0.01, le=60.0)


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    """The whole validated ``bridge_node`` section, as the backends take it."""

    source: str
    arm: TwoLinkParams
    plant: PlantConfig
    backend_type: str = "sim"
    rate_hz: float = 1000.0
    mode: str = "lockstep"
    drive: DriveConfig = field(default_factory=DriveConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    can: CanConfig = field(default_factory=CanConfig)
    serial: SerialConfig = field(default_factory=SerialConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    def build_plant(self) -> Plant:
        """The true arm with the configured uncertainty, fault and saturation."""
        return self.plant.build(self.arm)


# ------------------------------------------------------------------------ the node schema
def whole_period_us(rate_hz: float) -> int | None:
    """The loop period in whole microseconds (what CiA 301 0x1006 holds), or None if it is
    not a whole number of them."""
    us = 1e6 / rate_hz
    return round(us) if abs(us - round(us)) <= 1e-6 and round(us) >= 1 else None


def sync_period_problem(rate_hz: float) -> str:
    """Why ``rate_hz`` cannot be the SYNC rate of CiA 402 drives."""
    return (f"loop.rate_hz {rate_hz:g} gives a SYNC period of {1e6 / rate_hz:.3f} us; the "
            "drives' 0x1006 (communication cycle period) holds whole microseconds: choose a "
            "rate that divides 1e6 us")



def actuator_limit(parsed: Parsed) -> tuple[tuple[float, float], str] | None:
    """The selected backend's actuator torque limit per joint [N m] and the key(s) that set
    it, or None when the actuators have no limit (the sim backend without saturation)."""
    backend = parsed["backend"].type
    drive = parsed["backend.drive"]
    plant = parsed["plant"]
    drive_key = "backend.drive (rated_torque_nm x max_torque_permille x gear_ratio)"
    if backend != "sim":
        return drive.max_joint_torque_nm, drive_key
    limits = []
    if plant.torque_saturation:
        limits.append((plant.torque_limit_nm, "plant.torque_limit_nm"))
    if parsed["backend.sim"].saturate_torque:
        limits.append((drive.max_joint_torque_nm, drive_key))
    if not limits:
        return None
    lowest = tuple(min(lim[0][i] for lim in limits) for i in range(2))
    return (lowest[0], lowest[1]), " and ".join(key for _, key in limits)


def _check_torque_limits(parsed: Parsed) -> None:
    """The safety clamp lies within the actuators' range (above it, it never acts)."""
    found = actuator_limit(parsed)
    if found is None:
        return
    limit, key = found
    clamp = parsed["safety"].torque_limit_nm
    for i in range(2):
        if clamp[i] > limit[i] * (1.0 + 1e-12):
            raise Invalid(f"safety.torque_limit_nm[{i}]",
                          f"{clamp[i]:g} N m exceeds the actuator limit {limit[i]:g} N m of "
                          f"{key}: the actuators would saturate first and the clamp never "
                          "act; lower it, or raise the actuator limit")


def _check_timeouts(parsed: Parsed) -> None:
    """Device timeouts span 10 periods, the free-run watchdog 2; lockstep is sim only."""
    period = parsed["loop"].period_s
    backend = parsed["backend"]
    if backend.type == "serial":
        key = "backend.serial.card_watchdog_ms"
        timeout_s = parsed["backend.serial"].card_watchdog_ms * 1e-3
    elif backend.type == "can":
        key = "backend.can.heartbeat_timeout_s"
        timeout_s = parsed["backend.can"].heartbeat_timeout_s
    else:
        key, timeout_s = "", math.inf
    floor_s = MIN_DEVICE_TIMEOUT_PERIODS * period
    if timeout_s < floor_s - 1e-12:
        raise Invalid(key, f"must span at least {MIN_DEVICE_TIMEOUT_PERIODS} loop periods "
                           f"({floor_s * 1e3:g} ms at loop.rate_hz {1.0 / period:g}), got "
                           f"{timeout_s * 1e3:g} ms")
    watchdog = parsed["safety"].command_timeout_s
    if backend.mode == "free_run" and watchdog < MIN_WATCHDOG_PERIODS * period - 1e-12:
        raise Invalid("safety.command_timeout_s",
                      f"{watchdog:g} s is shorter than {MIN_WATCHDOG_PERIODS} loop periods "
                      f"({MIN_WATCHDOG_PERIODS * period:g} s at loop.rate_hz "
                      f"{1.0 / period:g}): every late cycle would trip it")
    if backend.type == "can" and whole_period_us(1.0 / period) is None:
        raise Invalid("loop.rate_hz", sync_period_problem(1.0 / period))
    if backend.mode == "lockstep" and backend.type != "sim":
        raise Invalid("backend.mode", f"lockstep needs the sim backend (backend.type "
                                      f"{backend.type!r} runs on the wall clock: free_run)")


BRIDGE_GROUPS = (
    Group("plant", PlantSettings),
    Group("uncertainty", UncertaintyConfig),
    Group("fault", ActuatorFault),
    Group("backend", BackendSettings),
    Group("backend.drive", DriveConfig),
    Group("backend.sim", SimConfig),
    Group("backend.can", CanConfig),
    Group("backend.serial", SerialConfig),
    Group("safety", SafetyConfig),
)
"""The bridge's own groups (contour-sim reads the simulated rig from them too)."""
BRIDGE_CHECKS = (_check_torque_limits, _check_timeouts)
BRIDGE_SCHEMA = NodeSchema("bridge_node",
                           (*SHARED_GROUPS, *BRIDGE_GROUPS, Group("node", BridgeNodeSettings)),
                           BRIDGE_CHECKS, ros_names=("use_sim_time",))
"""Every parameter bridge_node declares."""


def default_section() -> dict[str, Any]:
    """A ``bridge_node`` section (nested) with every bridge key at its default."""
    return BRIDGE_SCHEMA.defaults(g.prefix for g in BRIDGE_GROUPS)


def bridge_config(parsed: Parsed) -> BridgeConfig:
    """The :class:`BridgeConfig` of parsed bridge parameters (of :data:`BRIDGE_SCHEMA`, or
    a file's bridge section merged with its ``/**`` section)."""
    plant = PlantConfig.from_groups(parsed["plant"], parsed["uncertainty"], parsed["fault"])
    return BridgeConfig(
        parsed.source, parsed["arm"].params, plant, parsed["backend"].type,
        parsed["loop"].rate_hz, parsed["backend"].mode, parsed["backend.drive"],
        parsed["backend.sim"], parsed["backend.can"], parsed["backend.serial"],
        parsed["safety"],
    )


def load_bridge_config(section: Mapping[str, Any], source: str) -> BridgeConfig:
    """Validate a ``bridge_node`` ``ros__parameters`` mapping (nested or dotted keys; the
    shared ``arm`` and ``loop`` may be included, else their defaults apply).

    Raises
    ------
    ConfigError
        On a malformed or unknown key, or a failed check; the message names the dotted key.
    """
    if not isinstance(section, Mapping):
        raise ConfigError(source, "bridge_node.ros__parameters", "expected a mapping")
    return bridge_config(BRIDGE_SCHEMA.parse(flatten(section), source))
