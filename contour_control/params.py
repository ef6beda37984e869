"""Load and validate the ROS 2 parameter files into frozen dataclasses.

The files have one section per node (``planner_node``, ``controller_node``, ``bridge_node``),
a ``/**`` section every node reads (the arm), and a ``contour_sim`` section for the ROS-free
simulation. Every mistake raises :class:`ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from contour_control.control.antsmc import ADAPTIVE_LAWS, SWITCHING_GAINS, ANTSMCGains
from contour_control.control.cross_coupling import CCC_SIGNS, CrossCouplingGains
from contour_control.control.factory import CONTROLLER_TYPES, ControllerConfig
from contour_control.control.ntsmc import NTSMCGains
from contour_control.control.pid import PIDGains
from contour_control.control.smc_terms import SWITCHING_NORMS, SurfaceGains
from contour_control.model.plant import Plant
from contour_control.model.two_link import CORIOLIS_VARIANTS, TwoLinkParams
from contour_control.model.uncertainty import ActuatorFault

SHARED = "/**"
NODE_SECTIONS = ("planner_node", "controller_node", "bridge_node", "contour_sim")
SIMULATION_MODES = ("continuous", "sampled")


class ConfigError(ValueError):
    """A parameter file is invalid; the message names the file and the dotted key."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        self.message = message
        super().__init__(f"{source}: {key}: {message}")

    def __reduce__(self) -> tuple:
        return ConfigError, (self.source, self.key, self.message)


class Section:
    """Typed, validated access to one nested mapping of a parameter file."""

    def __init__(self, data: Mapping[str, Any], source: str, prefix: str = "") -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(source, prefix or "<root>", f"expected a mapping, got {data!r}")
        self.data = data
        self.source = source
        self.prefix = prefix
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, message: str) -> ConfigError:
        return ConfigError(self.source, self.key(name), message)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str) -> Any:
        if name not in self.data:
            raise self.error(name, "missing")
        self._used.add(name)
        return self.data[name]

    def sub(self, name: str) -> Section:
        return Section(self.raw(name), self.source, self.key(name))

    def real(self, name: str, *, minimum: float | None = None, positive: bool = False) -> float:
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(name, f"expected a number, got {value!r}")
        return self._check_real(name, float(value), minimum, positive)

    def _check_real(
        self, name: str, value: float, minimum: float | None, positive: bool
    ) -> float:
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, got {value!r}")
        if positive and value <= 0.0:
            raise self.error(name, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value!r}")
        return value

    def vector(
        self, name: str, length: int = 2, *, minimum: float | None = None, positive: bool = False
    ) -> tuple[float, ...]:
        value = self.raw(name)
        if not isinstance(value, (list, tuple)):
            raise self.error(name, f"expected a list of {length} numbers, got {value!r}")
        if len(value) != length:
            raise self.error(name, f"expected {length} values, got {len(value)}")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.error(f"{name}[{i}]", f"expected a number, got {v!r}")
            out.append(self._check_real(f"{name}[{i}]", float(v), minimum, positive))
        return tuple(out)

    def vec2(self, name: str, **kw: Any) -> tuple[float, float]:
        a, b = self.vector(name, 2, **kw)
        return a, b

    def odd_int(self, name: str) -> int:
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {value!r}")
        if value <= 0 or value % 2 == 0:
            raise self.error(name, f"must be a positive odd integer (eq 11), got {value}")
        return value

    def choice(self, name: str, options: tuple[str, ...]) -> str:
        value = self.raw(name)
        if value not in options:
            raise self.error(name, f"must be one of {list(options)}, got {value!r}")
        return value

    def boolean(self, name: str) -> bool:
        value = self.raw(name)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def strings(self, name: str, length: int) -> tuple[str, ...]:
        value = self.raw(name)
        if (
            not isinstance(value, (list, tuple))
            or len(value) != length
            or not all(isinstance(v, str) and v for v in value)
        ):
            raise self.error(name, f"expected {length} non-empty names, got {value!r}")
        return tuple(value)

    def check_unknown(self) -> None:
        """Reject keys that nothing read: a typo must not silently fall back to a default."""
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            raise self.error(unknown[0], "unknown parameter")


@dataclass(frozen=True, slots=True)
class ArmConfig:
    """The ``/**: arm`` section: the nominal arm every node shares."""

    params: TwoLinkParams
    joint_names: tuple[str, str]


@dataclass(frozen=True, slots=True)
class PlantConfig:
    """The true plant of the simulated arm (``bridge_node: plant, uncertainty, fault``)."""

    coriolis: str
    torque_saturation: bool
    torque_limit_nm: tuple[float, float]
    uncertainty_scale: float
    fault: ActuatorFault

    @property
    def effective_torque_limit_nm(self) -> tuple[float, float]:
        """The actuator limit the plant applies [N m]: ``torque_limit_nm`` if
        ``torque_saturation``, else unlimited (inf, inf)."""
        return self.torque_limit_nm if self.torque_saturation else (math.inf, math.inf)

    def build(self, arm: TwoLinkParams) -> Plant:
        """The simulated plant on the true ``arm``."""
        return Plant(arm, self.coriolis, self.uncertainty_scale, self.fault,
                     self.effective_torque_limit_nm)  # fmt: skip


@dataclass(frozen=True, slots=True)
class ModelError:
    """Scales of the controller's model against the true arm (1 = exact model)."""

    mass_scale: tuple[float, float] = (1.0, 1.0)
    inertia_scale: tuple[float, float] = (1.0, 1.0)

    def apply(self, arm: TwoLinkParams) -> TwoLinkParams:
        return TwoLinkParams(
            m1=arm.m1 * self.mass_scale[0],
            m2=arm.m2 * self.mass_scale[1],
            l1=arm.l1,
            l2=arm.l2,
            r1=arm.r1,
            r2=arm.r2,
            i1=arm.i1 * self.inertia_scale[0],
            i2=arm.i2 * self.inertia_scale[1],
            g=arm.g,
        )


@dataclass(frozen=True, slots=True)
class SimulationConfig:
    """Fixed-step closed-loop simulation settings (``contour_sim: simulation``)."""

    mode: str
    duration_s: float
    integration_step_s: float
    control_period_s: float
    log_period_s: float
    initial_q_rad: tuple[float, float]
    initial_dq_rad_s: tuple[float, float]
    command_delay_s: float = 0.0
    """Sampled mode: time from a state's sample to its torque taking effect [s]."""


@dataclass(frozen=True, slots=True)
class MetricsConfig:
    transient_cut_s: float = 0.5


@dataclass(frozen=True, slots=True)
class Config:
    """A whole parameter file, validated."""

    source: str
    arm: ArmConfig
    controller: ControllerConfig
    model_error: ModelError
    plant: PlantConfig
    simulation: SimulationConfig
    metrics: MetricsConfig
    planner_section: Mapping[str, Any] = field(default_factory=dict)
    """The ``planner_node`` parameters, validated by :mod:`contour_control.planning`."""
    bridge_section: Mapping[str, Any] = field(default_factory=dict)
    """The ``bridge_node`` parameters, including the backend and safety settings."""

    @property
    def control_model(self) -> TwoLinkParams:
        """The arm as the controller believes it is."""
        return self.model_error.apply(self.arm.params)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a parameter file; a YAML syntax error becomes a ConfigError."""
    source = str(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(source, "<file>", f"cannot read: {exc.strerror}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(source, "<yaml>", f"invalid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(source, "<root>", "expected a mapping of node sections")
    return data


def node_parameters(data: Mapping[str, Any], node: str, source: str) -> Section:
    """The ``ros__parameters`` mapping of one node section."""
    if node not in data:
        raise ConfigError(source, node, "missing node section")
    body = data[node]
    if not isinstance(body, Mapping) or "ros__parameters" not in body:
        raise ConfigError(source, f"{node}.ros__parameters", "missing")
    return Section(body["ros__parameters"], source, "")


def load_arm(section: Section) -> ArmConfig:
    arm = section.sub("arm")
    m1, m2 = arm.vec2("masses_kg", positive=True)
    l1, l2 = arm.vec2("link_lengths_m", positive=True)
    r1, r2 = arm.vec2("com_distances_m", minimum=0.0)
    i1, i2 = arm.vec2("inertias_kgm2", minimum=0.0)
    g = arm.real("gravity_mps2", minimum=0.0)
    names = arm.strings("joint_names", 2)
    arm.check_unknown()
    return ArmConfig(TwoLinkParams(m1, m2, l1, l2, r1, r2, i1, i2, g), (names[0], names[1]))


def load_controller(section: Section) -> tuple[ControllerConfig, ModelError]:
    """The ``controller_node`` parameters; gains in the file are multiplied by
    ``controller.gain_scale_nm_per_unit`` where they produce torque (docs/model.md)."""
    ctrl = section.sub("controller")
    kind = ctrl.choice("type", CONTROLLER_TYPES)
    model_coriolis = ctrl.choice("model_coriolis", CORIOLIS_VARIANTS)
    scale = ctrl.real("gain_scale_nm_per_unit", positive=True)
    ctrl.check_unknown()

    pid_s = section.sub("pid")
    pid = PIDGains(
        kp=_scaled(pid_s.vec2("kp", minimum=0.0), scale),
        ki=_scaled(pid_s.vec2("ki", minimum=0.0), scale),
        kd=_scaled(pid_s.vec2("kd", minimum=0.0), scale),
        integral_limit=pid_s.vec2("integral_limit_rad_s", positive=True),
    )
    pid_s.check_unknown()

    surf = section.sub("surface")
    surface = SurfaceGains(
        c1=surf.vec2("c1", positive=True),
        c2=surf.vec2("c2", positive=True),
        eta=surf.vec2("eta", positive=True),
        alpha=surf.odd_int("alpha"),
        beta=surf.odd_int("beta"),
        singularity_threshold_rad=surf.real("singularity_threshold_rad", positive=True),
    )
    surf.check_unknown()

    sw = section.sub("switching")
    upsilon = _scaled(sw.vec2("upsilon", minimum=0.0), scale)
    norm = sw.choice("norm", SWITCHING_NORMS)
    sw.check_unknown()

    nt = section.sub("ntsmc")
    ntsmc = NTSMCGains(surface, upsilon, nt.real("uncertainty_bound_nm", minimum=0.0), norm)
    nt.check_unknown()

    ad = section.sub("antsmc")
    antsmc = ANTSMCGains(
        surface=surface,
        upsilon=upsilon,
        xi=ad.real("xi", positive=True) * scale,
        adaptive_law=ad.choice("adaptive_law", ADAPTIVE_LAWS),
        switching_gain=ad.choice("switching_gain", SWITCHING_GAINS),
        switching_norm=norm,
        estimate_limit_nm=ad.vec2("estimate_limit_nm", positive=True),
    )
    ad.check_unknown()

    cc = section.sub("ccc")
    ccc = CrossCouplingGains(
        kp=cc.real("kp", minimum=0.0) * scale,
        kd=cc.real("kd", minimum=0.0) * scale,
        sign=cc.choice("sign", CCC_SIGNS),
    )
    cc.check_unknown()

    me = section.sub("model_error")
    model_error = ModelError(
        mass_scale=me.vec2("mass_scale", positive=True),
        inertia_scale=me.vec2("inertia_scale", positive=True),
    )
    me.check_unknown()
    section.check_unknown()
    return ControllerConfig(kind, model_coriolis, pid, ntsmc, antsmc, ccc), model_error


def load_plant(section: Section) -> PlantConfig:
    """The ``plant``, ``uncertainty`` and ``fault`` keys of the ``bridge_node`` section."""
    pl = section.sub("plant")
    coriolis = pl.choice("coriolis", CORIOLIS_VARIANTS)
    saturation = pl.boolean("torque_saturation")
    limit = pl.vec2("torque_limit_nm", positive=True)
    pl.check_unknown()
    un = section.sub("uncertainty")
    scale = un.real("scale", minimum=0.0)
    un.check_unknown()
    fa = section.sub("fault")
    fault = ActuatorFault(
        onset_time_s=fa.vec2("onset_time_s", minimum=0.0),
        evolution_rate_per_s=fa.vec2("evolution_rate_per_s", positive=True),
        magnitude_scale=fa.vec2("magnitude_scale"),
    )
    fa.check_unknown()
    return PlantConfig(coriolis, saturation, limit, scale, fault)


def load_simulation(section: Section) -> tuple[SimulationConfig, MetricsConfig]:
    sim = section.sub("simulation")
    cfg = SimulationConfig(
        mode=sim.choice("mode", SIMULATION_MODES),
        duration_s=sim.real("duration_s", positive=True),
        integration_step_s=sim.real("integration_step_s", positive=True),
        control_period_s=sim.real("control_period_s", positive=True),
        log_period_s=sim.real("log_period_s", positive=True),
        initial_q_rad=sim.vec2("initial_q_rad"),
        initial_dq_rad_s=sim.vec2("initial_dq_rad_s"),
        command_delay_s=sim.real("command_delay_s", minimum=0.0),
    )
    ratio = cfg.control_period_s / cfg.integration_step_s
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise sim.error(
            "integration_step_s",
            f"must divide control_period_s ({cfg.control_period_s}) into a whole number of steps",
        )
    step = cfg.control_period_s if cfg.mode == "sampled" else cfg.integration_step_s
    ratio = cfg.log_period_s / step
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        step_key = "control_period_s" if cfg.mode == "sampled" else "integration_step_s"
        raise sim.error(
            "log_period_s",
            f"must be a whole multiple of {step_key} ({step}) in {cfg.mode} mode",
        )
    delay = cfg.command_delay_s / cfg.integration_step_s
    if abs(delay - round(delay)) > 1e-9 * max(delay, 1.0):
        raise sim.error("command_delay_s", "must be a whole multiple of integration_step_s "
                        f"({cfg.integration_step_s})")
    if cfg.mode == "continuous" and cfg.command_delay_s > 0.0:
        raise sim.error("command_delay_s", "must be 0 in continuous mode (the controller acts "
                        "at every RK4 stage); use mode: sampled")
    sim.check_unknown()
    met = section.sub("metrics")
    metrics = MetricsConfig(transient_cut_s=met.real("transient_cut_s", minimum=0.0))
    met.check_unknown()
    section.check_unknown()
    return cfg, metrics


def load_config(path: str | Path) -> Config:
    """Read and validate a whole parameter file (every node section)."""
    source = str(path)
    data = read_yaml(path)
    unknown = sorted(set(data) - {SHARED, *NODE_SECTIONS})
    if unknown:
        raise ConfigError(source, unknown[0], "unknown node section")
    shared = node_parameters(data, SHARED, source)
    arm = load_arm(shared)
    shared.check_unknown()
    controller, model_error = load_controller(node_parameters(data, "controller_node", source))
    bridge = node_parameters(data, "bridge_node", source)
    plant = load_plant(bridge)
    simulation, metrics = load_simulation(node_parameters(data, "contour_sim", source))
    planner = node_parameters(data, "planner_node", source).data
    return Config(
        source, arm, controller, model_error, plant, simulation, metrics, planner, bridge.data
    )


def _scaled(v: tuple[float, float], scale: float) -> tuple[float, float]:
    return v[0] * scale, v[1] * scale
