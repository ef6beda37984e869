"""The ``planner_node`` parameters (``path.*`` and ``planner.*``) and the trajectory builder.

ROS parameters are flat arrays, so a path is given as ``path.x`` / ``path.y`` (waypoints in
path units), ``path.unit_m`` and, for arcs, ``path.segment_types`` with one entry per segment
plus ``path.arc_centre_x`` / ``path.arc_centre_y`` (ignored for lines). Key reference:
docs/planning.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from contour_control.model.two_link import TwoLinkParams
from contour_control.params import ConfigError, Section
from contour_control.planning.errors import PathError
from contour_control.planning.path import LINE_SEGMENT, SEGMENT_TYPES, Path, build_path
from contour_control.planning.precompensation import PRECOMPENSATION_MODES, JointLeadReference
from contour_control.planning.trajectory import (
    BLEND_MODES,
    END_MODES,
    PROFILES,
    PlannedTrajectory,
    parabolic_trajectory,
    raw_trajectory,
    segment_durations,
)
from contour_control.reference import Trajectory

TIMINGS = ("duration", "speed")


@dataclass(frozen=True, slots=True)
class PathConfig:
    """``path.*``: waypoints in path units, ``unit_m`` metres per unit, optional arcs."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    unit_m: float = 1.0
    segment_types: tuple[str, ...] | None = None
    arc_centre_x: tuple[float, ...] | None = None
    arc_centre_y: tuple[float, ...] | None = None

    def build(self, arm: TwoLinkParams) -> Path:
        """Validate against the arm's reach (raises PathError naming the waypoint)."""
        return build_path(self.x, self.y, self.unit_m, arm, self.segment_types,
                          self.arc_centre_x, self.arc_centre_y)


@dataclass(frozen=True, slots=True)
class PlannerSettings:
    """``planner.*``: profile, timing, blends, joint-space options (docs/planning.md)."""

    profile: str = "raw"
    elbow: int = 1
    timing: str = "duration"
    segment_durations_s: tuple[float, ...] = (1.0,)
    segment_speeds_mps: tuple[float, ...] = (0.2,)
    blend: str = "acceleration"
    max_acceleration_mps2: float = 2.0
    blend_time_s: float = 0.2
    start: str = "rest"
    end: str = "rest"
    singularity_margin: float = 0.05
    table_period_s: float = 0.001
    precompensation: str = "none"
    lead_time_s: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True, slots=True)
class PlannerSection:
    """The validated ``planner_node`` section."""

    path: PathConfig
    planner: PlannerSettings


def load_planner_section(
    section: Mapping[str, Any], source: str, arm: TwoLinkParams | None = None
) -> PlannerSection:
    """Validate the ``planner_node: ros__parameters`` mapping.

    Accepts nested maps (as in the YAML file) or dotted names (as rclpy lists them,
    ``path.x``). With ``arm`` the path geometry is validated too (reach, arcs).

    Raises
    ------
    contour_control.params.ConfigError
        Naming ``source`` and the dotted key; a geometric error also names the waypoint.
    """
    root = Section(_nest(section, source), source)
    ps = root.sub("path")
    x = _floats(ps, "x")
    y = _floats(ps, "y")
    if len(x) != len(y):
        raise ps.error("y", f"has {len(y)} values but path.x has {len(x)}")
    unit_m = ps.real("unit_m", positive=True)
    n_seg = max(0, len(x) - 1)
    types = centre_x = centre_y = None
    if ps.has("segment_types"):
        types = tuple(_strings(ps, "segment_types", SEGMENT_TYPES))
        if len(types) != n_seg:
            raise ps.error("segment_types", f"needs {n_seg} entries (one per segment), "
                           f"got {len(types)}")
    needs_centres = types is not None and any(t != LINE_SEGMENT for t in types)
    for name in ("arc_centre_x", "arc_centre_y"):
        if ps.has(name):
            values = _floats(ps, name)
            if needs_centres and len(values) != n_seg:
                raise ps.error(name, f"needs {n_seg} entries (one per segment, ignored for "
                               f"lines), got {len(values)}")
            if name == "arc_centre_x":
                centre_x = values
            else:
                centre_y = values
        elif needs_centres:
            raise ps.error(name, "missing (the path has arcs)")
    ps.check_unknown()
    path = PathConfig(x, y, unit_m, types, centre_x, centre_y)

    pl = root.sub("planner") if root.has("planner") else Section({}, source, "planner")
    d = PlannerSettings()
    timing = _choice(pl, "timing", TIMINGS, d.timing)
    planner = PlannerSettings(
        profile=_choice(pl, "profile", PROFILES, d.profile),
        elbow=_elbow(pl, d.elbow),
        timing=timing,
        segment_durations_s=_positive_list(pl, "segment_durations_s", d.segment_durations_s,
                                           n_seg, timing == "duration"),
        segment_speeds_mps=_positive_list(pl, "segment_speeds_mps", d.segment_speeds_mps,
                                          n_seg, timing == "speed"),
        blend=_choice(pl, "blend", BLEND_MODES, d.blend),
        max_acceleration_mps2=_real(pl, "max_acceleration_mps2", d.max_acceleration_mps2),
        blend_time_s=_real(pl, "blend_time_s", d.blend_time_s),
        start=_choice(pl, "start", END_MODES, d.start),
        end=_choice(pl, "end", END_MODES, d.end),
        singularity_margin=_real(pl, "singularity_margin", d.singularity_margin, strict=False),
        table_period_s=_real(pl, "table_period_s", d.table_period_s),
        precompensation=d.precompensation,
        lead_time_s=d.lead_time_s,
    )
    if planner.singularity_margin >= 1.0:
        raise pl.error("singularity_margin", f"must be < 1 (it bounds |sin q2|), got "
                       f"{planner.singularity_margin!r}")
    if pl.has("precompensation"):
        pc = pl.sub("precompensation")
        mode = _choice(pc, "mode", PRECOMPENSATION_MODES, d.precompensation)
        lead = pc.vec2("lead_time_s", minimum=0.0) if pc.has("lead_time_s") else d.lead_time_s
        pc.check_unknown()
        planner = replace(planner, precompensation=mode, lead_time_s=lead)
    pl.check_unknown()
    root.check_unknown()
    if arm is not None:
        try:
            path.build(arm)
        except PathError as exc:
            raise ConfigError(source, f"path.x[{exc.index}], path.y[{exc.index}]",
                              str(exc)) from exc
        except ValueError as exc:
            raise ConfigError(source, "path", str(exc)) from exc
    return PlannerSection(path, planner)


def build_trajectory(
    path_cfg: PathConfig,
    planner_cfg: PlannerSettings,
    arm: TwoLinkParams,
    elbow: int | None = None,
) -> Trajectory:
    """The planned reference of a configuration (Trajectory protocol).

    ``elbow`` overrides ``planner.elbow``. With ``planner.precompensation.mode = joint_lead``
    the result is a :class:`JointLeadReference` around the planned trajectory.

    Raises
    ------
    PathError, InfeasibleTimingError, SingularityError (all ValueError).
    """
    traj = build_planned(path_cfg, planner_cfg, arm, elbow)
    if planner_cfg.precompensation == "joint_lead":
        return JointLeadReference(traj, planner_cfg.lead_time_s)
    return traj


def build_planned(
    path_cfg: PathConfig,
    planner_cfg: PlannerSettings,
    arm: TwoLinkParams,
    elbow: int | None = None,
) -> PlannedTrajectory:
    """The planned trajectory without pre-compensation."""
    path = path_cfg.build(arm)
    durations = segment_durations(path, planner_cfg.timing, planner_cfg.segment_durations_s,
                                  planner_cfg.segment_speeds_mps)
    branch = planner_cfg.elbow if elbow is None else elbow
    if planner_cfg.profile == "raw":
        return raw_trajectory(path, durations, arm, branch, planner_cfg.singularity_margin)
    return parabolic_trajectory(
        path, durations, arm, branch,
        blend=planner_cfg.blend,
        max_acceleration_mps2=planner_cfg.max_acceleration_mps2,
        blend_time_s=planner_cfg.blend_time_s,
        start=planner_cfg.start,
        end=planner_cfg.end,
        singularity_margin=planner_cfg.singularity_margin,
    )


# ------------------------------------------------------------------ helpers
def _nest(section: Mapping[str, Any], source: str) -> dict[str, Any]:
    """Turn dotted names (``path.x``) into nested maps; nested input passes through."""
    if not isinstance(section, Mapping):
        raise ConfigError(source, "planner_node.ros__parameters", "expected a mapping")
    out: dict[str, Any] = {}
    for key, value in section.items():
        parts = str(key).split(".")
        node = out
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(source, key, "conflicts with a scalar of the same name")
            node = child
        if isinstance(value, Mapping):
            value = _nest(value, source)
            if isinstance(node.get(parts[-1]), dict):
                node[parts[-1]].update(value)
                continue
        node[parts[-1]] = value
    return out


def _floats(sec: Section, name: str) -> tuple[float, ...]:
    value = sec.raw(name)
    if not isinstance(value, (list, tuple)):
        raise sec.error(name, f"expected a list of numbers, got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise sec.error(f"{name}[{i}]", f"expected a finite number, got {v!r}")
        out.append(float(v))
    return tuple(out)


def _strings(sec: Section, name: str, options: tuple[str, ...]) -> list[str]:
    value = sec.raw(name)
    if not isinstance(value, (list, tuple)):
        raise sec.error(name, f"expected a list of names, got {value!r}")
    for i, v in enumerate(value):
        if v not in options:
            raise sec.error(f"{name}[{i}]", f"must be one of {list(options)}, got {v!r}")
    return list(value)


def _choice(sec: Section, name: str, options: tuple[str, ...], default: str) -> str:
    return sec.choice(name, options) if sec.has(name) else default


def _real(sec: Section, name: str, default: float, strict: bool = True) -> float:
    if not sec.has(name):
        return default
    return sec.real(name, positive=strict, minimum=None if strict else 0.0)


def _elbow(sec: Section, default: int) -> int:
    if not sec.has("elbow"):
        return default
    value = sec.raw("elbow")
    if value not in (1, -1) or isinstance(value, bool):
        raise sec.error("elbow", f"must be 1 or -1, got {value!r}")
    return int(value)


def _positive_list(
    sec: Section, name: str, default: tuple[float, ...], n_seg: int, required: bool
) -> tuple[float, ...]:
    if not sec.has(name):
        if required and len(default) not in (1, n_seg):
            raise sec.error(name, "missing")
        return default
    values = _floats(sec, name)
    if len(values) not in (1, n_seg):
        raise sec.error(name, f"needs 1 value (every segment) or {n_seg} (one per segment), "
                        f"got {len(values)}")
    for i, v in enumerate(values):
        if v <= 0.0:
            raise sec.error(f"{name}[{i}]", f"must be > 0, got {v!r}")
    return values

