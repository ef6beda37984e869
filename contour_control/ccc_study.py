"""``contour-sim ccc-study``: a map of where cross-coupled contour compensation (CCC) helps.

Each joint controller (PID, NTSMC, ANTSMC) runs with and without the CCC layer (eqs 41-46)
on the steady part of the run (t >= ``metrics.transient_cut_s``), over the factors that
decide whether the layer pays:

* how unlike the two joint loops are: joint 2's loop made slower than the file's by a
  factor (:func:`slow_joint2`), or an unmodelled payload on link 2 (:func:`with_payload`);
* the path (:data:`PATHS`): the file's path with the raw and the parabolic profile (for the
  paper's files the triangle of eq 47, corners and all), a straight line and the rounded
  rectangle of config/rounded_rectangle.yaml (lines and arcs);
* the fault of the file, on or off;
* the CCC gains and form (:data:`SETTINGS`): the paper's in SI, the file's, or designed by
  :func:`contour_control.ccc_design.design_gains` for the scenario's controller, path and
  loop timing, in each of the three forms of ``ccc.form``.

Each factor is varied alone from a base (the file's path, parabolic profile, the arm starting
at rest on the path, as the file is otherwise) and a few together (:data:`SCENARIOS`); one
row is the file exactly as it is (its own start). The figure of a cell is the ratio of the
steady RMS contour error with CCC to that without it (below 1: CCC helps). All runs of one
path go through one compiled batch (:func:`contour_control.campaign.batch.simulate_runs`),
which equals the single runs by construction.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from contour_control.campaign.batch import ReferenceGrid, simulate_runs
from contour_control.ccc_design import GainDesign, design_gains, joint_loop, schema_bound
from contour_control.control.factory import JOINT_CONTROLLERS, LABELS, ControllerConfig
from contour_control.jit import process_pool
from contour_control.model.two_link import ModelError, inertia
from contour_control.params import Config, load_config
from contour_control.planning.config import PathConfig, PlannerSection, PlannerSettings
from contour_control.runs import trajectory_for

LINE_PATH = PathConfig(x=(0.3, 0.1), y=(0.1, 0.3), unit_m=1.0)
"""The straight line: the hypotenuse of the paper's triangle (eq 47 with 0.1 m per unit),
from (0.3, 0.1) m to (0.1, 0.3) m."""
RECTANGLE_PATH = PathConfig(
    x=(22.0, 26.0, 28.0, 28.0, 26.0, 18.0, 16.0, 16.0, 18.0, 22.0),
    y=(8.0, 8.0, 10.0, 14.0, 16.0, 16.0, 14.0, 10.0, 8.0, 8.0),
    unit_m=0.01,
    segment_types=("line", "arc_ccw", "line", "arc_ccw", "line", "arc_ccw", "line",
                   "arc_ccw", "line"),
    arc_centre_x=(0.0, 26.0, 0.0, 26.0, 0.0, 18.0, 0.0, 18.0, 0.0),
    arc_centre_y=(0.0, 10.0, 0.0, 14.0, 0.0, 14.0, 0.0, 10.0, 0.0),
)
"""The rounded rectangle of config/rounded_rectangle.yaml (0.12 m x 0.08 m, 0.02 m radii)."""
LINE_SPEED_MPS = 0.1
"""Path speed on the line (0.283 m in 2.9 s)."""
RECTANGLE_SPEED_MPS = 0.125
"""Path speed on the rounded rectangle, as config/rounded_rectangle.yaml (0.366 m in 2.9 s)."""
PATHS = ("raw", "parabolic", "line", "rectangle")
"""The study's paths: the file's path with the raw or the parabolic profile, the line, the
rounded rectangle. The line and the rectangle are planned with the parabolic profile from
rest to rest at :data:`LINE_SPEED_MPS` / :data:`RECTANGLE_SPEED_MPS` (2 m/s^2 blends)."""
PATH_LABELS = {"raw": "file path, raw", "parabolic": "file path, parabolic",
               "line": "line", "rectangle": "rounded rectangle"}


@dataclass(frozen=True)
class Scenario:
    """One row of the map: the levels of the plant and path factors."""

    path: str = "parabolic"
    """One of :data:`PATHS`."""
    slow_factor: float = 1.0
    """Joint 2's loop this many times slower than the file's (:func:`slow_joint2`) [-]."""
    payload: float = 0.0
    """Unmodelled payload on link 2, as a fraction of link 2's mass and inertia
    (:func:`with_payload`) [-]."""
    fault: bool = True
    """The file's actuator fault on (True) or off."""
    file_start: bool = False
    """Start where the file says (for the paper's files 9 cm off the path) instead of at
    rest on the path's start: the approach is not what CCC is for, and with a slow joint it
    outlasts the transient cut."""

    @property
    def label(self) -> str:
        """The row label: the path and every factor not at its base level."""
        parts = [PATH_LABELS[self.path]]
        if self.slow_factor != 1.0:
            parts.append(f"joint 2 {self.slow_factor:g}x slower")
        if self.payload:
            parts.append(f"payload +{100 * self.payload:.0f} %")
        if not self.fault:
            parts.append("no fault")
        if self.file_start:
            parts.append("file's start")
        return ", ".join(parts)


SCENARIOS = (
    Scenario(file_start=True),
    Scenario(),
    Scenario(path="raw"),
    Scenario(path="line"),
    Scenario(path="rectangle"),
    Scenario(fault=False),
    Scenario(slow_factor=2.0),
    Scenario(slow_factor=4.0),
    Scenario(payload=1.0),
    Scenario(payload=3.0),
    Scenario(slow_factor=4.0, payload=1.0),
    Scenario(path="line", slow_factor=4.0),
    Scenario(path="line", slow_factor=4.0, fault=False),
    Scenario(path="rectangle", slow_factor=4.0, payload=1.0),
    Scenario(path="raw", slow_factor=4.0, payload=1.0),
)
"""The base, each factor alone, then a few together."""


@dataclass(frozen=True)
class CCCSetting:
    """One column of the map: where the CCC gains come from and the form they act in."""

    label: str
    designed: bool
    """Designed by :func:`design_gains` (True) or the file's ``ccc`` group as it is."""
    form: str = "torque"
    """``ccc.form`` of designed gains (the file's setting keeps the file's form)."""
    multiple: float = 1.0
    """Designed gains times this (Kp, Kd or the reference gain k; not the bounds) [-]."""
    fixed: tuple[float, float] | None = None
    """(Kp [N/m], Kd [N s/m]) in eq (42)'s torque form without a force bound, instead of the
    file's or designed gains."""


PAPER_GAINS_SI = (5000.0, 1000.0)
"""The paper's Kp = 500, Kd = 100 per path unit (eq 47's unit 0.1 m) in SI (docs/model.md
section 5)."""
SETTINGS = (
    CCCSetting("paper SI", False, fixed=PAPER_GAINS_SI),
    CCCSetting("file", False),
    CCCSetting("torque", True, "torque"),
    CCCSetting("unintegr.", True, "torque_unintegrated"),
    CCCSetting("reference", True, "reference"),
    CCCSetting("unintegr./10", True, "torque_unintegrated", 0.1),
)
"""The CCC settings compared with the joint controller alone: the paper's gains in SI in
eq (42)'s form, the file's ``ccc`` group, and gains designed for the scenario in each form
(the last at a tenth of the designed Kp, Kd)."""


# ----------------------------------------------------------------------------- factors
def slow_joint2(controller: ControllerConfig, factor: float) -> ControllerConfig:
    """The joint controllers with joint 2's loop ``factor`` times slower, its damping kept:
    every pole of joint 2's linearised loop (:func:`joint_bandwidth_rad_s`) divided by
    ``factor``.

    PID (eq 10): Kp / f^2, Ki / f^3, Kd / f (the characteristic polynomial
    M s^3 + Kd s^2 + Kp s + Ki with s -> s / f). Sliding modes (eqs 11, 20, 26): the surface
    gains c1, c2 / f (its slope lam at e = 0 / f) and the switching gain upsilon / f (the
    reaching pole k / M / f). Left as they are, being one number for both joints: NTSMC's
    a-priori bound ||K||_max (it only moves joint 2's fast reaching pole: the slow pole, lam,
    still falls by f) and ANTSMC's adaptation rate xi.
    """
    f = float(factor)

    def second(values: tuple[float, float], power: int) -> tuple[float, float]:
        return values[0], values[1] / f**power

    pid = controller.pid
    surface = controller.surface
    switching = controller.switching
    return replace(
        controller,
        pid=replace(pid, kp=second(pid.kp, 2), ki=second(pid.ki, 3), kd=second(pid.kd, 1)),
        surface=replace(surface, c1=second(surface.c1, 1), c2=second(surface.c2, 1)),
        switching=replace(switching, upsilon=second(switching.upsilon, 1)),
    )


def with_payload(config: Config, fraction: float) -> Config:
    """``config`` with a payload on link 2 that the controller does not know about: the
    plant's link-2 mass and inertia times (1 + ``fraction``) (a payload spread like the link,
    its centre of mass kept), and ``model_error`` divided by the same, so that the
    controller's model (``Config.control_model``) and the gains designed on it are those of
    the file."""
    scale = 1.0 + float(fraction)
    arm = config.arm
    heavier = replace(arm, masses_kg=(arm.masses_kg[0], arm.masses_kg[1] * scale),
                      inertias_kgm2=(arm.inertias_kgm2[0], arm.inertias_kgm2[1] * scale))
    me = config.model_error
    lighter = ModelError(mass_scale=(me.mass_scale[0], me.mass_scale[1] / scale),
                         inertia_scale=(me.inertia_scale[0], me.inertia_scale[1] / scale))
    return replace(config, arm=heavier, model_error=lighter)


def without_fault(config: Config) -> Config:
    """``config`` with the actuator fault switched off (``fault.magnitude_scale`` = 0)."""
    plant = config.plant
    fault = replace(plant.fault, magnitude_scale=(0.0, 0.0))
    return replace(config, bridge=replace(config.bridge, plant=replace(plant, fault=fault)))


def on_path(config: Config, path: str) -> tuple[Config, str]:
    """``config`` on study path ``path`` (:data:`PATHS`) and the profile to plan it with:
    the file's own path, or the line / rectangle (the file's start is kept)."""
    if path in ("raw", "parabolic"):
        return config, path
    shape, speed = (LINE_PATH, LINE_SPEED_MPS) if path == "line" else (RECTANGLE_PATH,
                                                                        RECTANGLE_SPEED_MPS)
    settings = PlannerSettings(
        profile="parabolic", elbow=config.planner.planner.elbow, timing="speed",
        segment_speeds_mps=(speed,), blend="acceleration", max_acceleration_mps2=2.0,
        start="rest", end="rest", table_period_s=config.planner.planner.table_period_s)
    return replace(config, planner=PlannerSection(shape, settings)), "parabolic"


def at_path_start(config: Config, profile: str) -> Config:
    """``config`` with the arm at rest where its reference starts (the planner's inverse
    kinematics, on the file's elbow branch)."""
    start = trajectory_for(config, profile).sample(0.0)
    sim = replace(config.simulation, initial_q_rad=(start.q1, start.q2),
                  initial_dq_rad_s=(0.0, 0.0))
    return replace(config, simulation=sim)


def scenario_config(base: Config, scenario: Scenario) -> tuple[Config, str]:
    """The configuration of ``scenario`` built from ``base``, and its planning profile."""
    config, profile = on_path(base, scenario.path)
    if not scenario.file_start:
        config = at_path_start(config, profile)
    if scenario.slow_factor != 1.0:
        config = replace(config, controller=slow_joint2(config.controller,
                                                        scenario.slow_factor))
    if scenario.payload:
        config = with_payload(config, scenario.payload)
    if not scenario.fault:
        config = without_fault(config)
    return config, profile


def joint_bandwidth_rad_s(config: Config, law: str, profile: str) -> tuple[float, float]:
    """Per joint, the slowest pole of joint controller ``law``'s loop linearised at e = 0
    (:func:`contour_control.ccc_design.joint_loop`) on the true plant, at the start of the
    reference: the smallest |s| with m_ii s^2 + (m'_ii lam_i + dd_i) s + kk_i = 0, m the
    plant's and m' the controller model's inertia [rad/s]. PID's integral is left out."""
    lam, dd, kk = joint_loop(config.controller, law)
    start = trajectory_for(config, profile).sample(0.0)
    plant = inertia(config.arm.params, start.q2)[::2]  # (M11, M22) [kg m^2], eq (43)
    model = inertia(config.control_model, start.q2)[::2]
    return tuple(float(np.abs(np.roots([plant[i], model[i] * lam[i] + dd[i], kk[i]])).min())
                 for i in range(2))


# ----------------------------------------------------------------------------- the map
@dataclass(frozen=True)
class Cell:
    """One (scenario, joint controller, CCC setting): the steady RMS contour error without
    and with the CCC layer [m] (NaN where the run tripped a bound)."""

    scenario: Scenario
    law: str
    setting: CCCSetting
    without_m: float
    with_m: float
    gains: dict[str, float | str]
    """The ``ccc`` group the run with CCC used (kp [N/m], kd [N s/m], form, ...)."""

    @property
    def ratio(self) -> float:
        """Steady RMS contour error with CCC / without it [-] (below 1: CCC helps)."""
        if self.without_m > 0.0 and math.isfinite(self.without_m + self.with_m):
            return self.with_m / self.without_m
        return math.nan


@dataclass(frozen=True)
class StudyResult:
    """The whole map, and each scenario's joint bandwidths."""

    cells: list[Cell]
    bandwidth_rad_s: dict[tuple[Scenario, str], tuple[float, float]]
    """(scenario, law) -> the joint loops' slowest poles (:func:`joint_bandwidth_rad_s`)."""

    def cell(self, scenario: Scenario, law: str, setting: CCCSetting) -> Cell:
        return next(c for c in self.cells
                    if (c.scenario, c.law, c.setting) == (scenario, law, setting))

    def ratios(self, scenarios: Sequence[Scenario], laws: Sequence[str],
               settings: Sequence[CCCSetting]) -> np.ndarray:
        """(law, scenario, setting) array of :attr:`Cell.ratio`."""
        return np.array([[[self.cell(s, law, c).ratio for c in settings] for s in scenarios]
                         for law in laws])


def ccc_config(config: Config, setting: CCCSetting, design: GainDesign | None) -> Config:
    """``config`` with the ``ccc`` group of ``setting``: the file's, or ``design``'s gains
    for the setting's form (negative-feedback sign, the design's bounds)."""
    if setting.fixed is not None:
        ccc = replace(config.controller.ccc, sign="negative_feedback", form="torque",
                      kp=setting.fixed[0], kd=setting.fixed[1], force_limit_n=1e7)
        return replace(config, controller=replace(config.controller, ccc=ccc))
    if not setting.designed:
        return config
    ccc = replace(
        config.controller.ccc, sign="negative_feedback", form=setting.form,
        kp=setting.multiple * design.kp, kd=setting.multiple * design.kd,
        force_limit_n=max(design.force_limit_n, 1e-6),
        reference_gain=min(schema_bound("reference_gain"),
                           setting.multiple * design.reference_gain),
        correction_limit_m=max(design.correction_limit_m, 1e-9))
    return replace(config, controller=replace(config.controller, ccc=ccc))


def _ccc_record(config: Config) -> dict[str, float | str]:
    ccc = config.controller.ccc
    return {"form": ccc.form, "sign": ccc.sign, "kp_n_per_m": ccc.kp, "kd_ns_per_m": ccc.kd,
            "force_limit_n": ccc.force_limit_n, "reference_gain": ccc.reference_gain,
            "correction_limit_m": ccc.correction_limit_m}


def _design_job(args: tuple[Config, str, str]) -> GainDesign:
    config, profile, law = args
    return design_gains(config, path=profile, law=law)


def designs_for(jobs: Iterable[tuple[Config, str, str]], workers: int) -> list[GainDesign]:
    """:func:`design_gains` of every (configuration, profile, law), each distinct design
    computed once (on ``workers`` processes)."""
    jobs = list(jobs)
    keys = [_design_key(*j) for j in jobs]
    unique = {k: j for k, j in zip(keys, jobs, strict=True)}
    todo = list(unique.values())
    if workers > 1 and len(todo) > 1:
        with process_pool(workers) as pool:
            done = list(pool.map(_design_job, todo))
    else:
        done = [_design_job(j) for j in todo]
    found = dict(zip(unique, done, strict=True))
    return [found[k] for k in keys]


def _design_key(config: Config, profile: str, law: str) -> tuple:
    """What :func:`design_gains` reads of a configuration (the plant is not among it)."""
    return (config.controller, config.control_model, config.planner, profile,
            config.simulation, config.torque_limit_nm, law)


def run_study(base: Config, scenarios: Sequence[Scenario] = SCENARIOS,
              laws: Sequence[str] = JOINT_CONTROLLERS,
              settings: Sequence[CCCSetting] = SETTINGS, workers: int = 1) -> StudyResult:
    """Every (scenario, law, setting) of the map from parameter file ``base``: the runs of
    one path in one batch on that path's reference grid."""
    built = {s: scenario_config(base, s) for s in scenarios}
    pairs = [(s, law) for s in scenarios for law in laws]
    designs = dict(zip(pairs, designs_for(((*built[s], law) for s, law in pairs), workers),
                       strict=True))
    runs: list[tuple[Scenario, str, CCCSetting | None, Config]] = []
    for s, law in pairs:
        config = built[s][0]
        runs.append((s, law, None, config))
        runs += [(s, law, c, ccc_config(config, c, designs[s, law])) for c in settings]
    steady = _steady_errors(runs, built)
    cells = [Cell(s, law, c, steady[s, law, None], steady[s, law, c], _ccc_record(cfg))
             for s, law, c, cfg in runs if c is not None]
    bandwidth = {(s, law): joint_bandwidth_rad_s(built[s][0], law, built[s][1])
                 for s, law in pairs}
    return StudyResult(cells, bandwidth)


def _steady_errors(runs: Sequence[tuple[Scenario, str, CCCSetting | None, Config]],
                   built: dict[Scenario, tuple[Config, str]]) -> dict[tuple, float]:
    """Steady RMS contour error [m] of every run, keyed (scenario, law, setting), the runs
    of each path batched on its grid (``None`` setting: without CCC)."""
    out: dict[tuple, float] = {}
    for path in dict.fromkeys(s.path for s, *_ in runs):
        group = [r for r in runs if r[0].path == path]
        config, profile = built[group[0][0]]
        grid = ReferenceGrid.build(trajectory_for(config, profile), config)
        jobs = [(cfg, law if c is None else f"ccc_{law}") for _, law, c, cfg in group]
        batch = simulate_runs(config, jobs, grid)
        for (s, law, c, _), value in zip(group, batch.steady_rms_contour_error_m, strict=True):
            out[s, law, c] = float(value)
    return out


# ----------------------------------------------------------------------------- output
def _ratio_text(r: float) -> str:
    return f"x{r:.3g}" if math.isfinite(r) else "tripped"


def format_study(result: StudyResult, base: Config, scenarios: Sequence[Scenario],
                 laws: Sequence[str], settings: Sequence[CCCSetting]) -> str:
    """The map as fixed-width tables, one per joint controller: the joint loops' slowest
    poles, the steady RMS contour error without CCC, and with CCC / without per setting."""
    cut = base.metrics.transient_cut_s
    width = max(len(s.label) for s in scenarios)
    head = "".join(f" {c.label:>12}" for c in settings)
    lines = [f"CCC map of {base.source}: steady RMS contour error (t >= {cut:g} s), with CCC "
             "/ without (below 1: CCC helps)"]
    for law in laws:
        lines += ["", f"{LABELS.get(law, law)}",
                  f"{'scenario':<{width}} {'w1, w2 [rad/s]':>15} {'without [m]':>11}{head}"]
        for s in scenarios:
            w = result.bandwidth_rad_s[s, law]
            without = result.cell(s, law, settings[0]).without_m
            cells = "".join(f" {_ratio_text(result.cell(s, law, c).ratio):>12}"
                            for c in settings)
            lines.append(f"{s.label:<{width}} {w[0]:7.0f},{w[1]:7.0f} {without:11.3e}{cells}")
    lines += ["", "w1, w2: slowest pole of each joint's loop linearised at e = 0 on the true "
              "plant.",
              f"paper SI: Kp {PAPER_GAINS_SI[0]:g} N/m, Kd {PAPER_GAINS_SI[1]:g} N s/m in "
              "eq (42)'s form; file: the file's ccc group; torque, unintegr., reference: "
              "gains designed",
              "for the scenario's controller and path by contour-sim ccc-gains' rule "
              "(docs/model.md 5.2), in that ccc.form; unintegr./10: a tenth of those Kp, Kd.",
              "NTSMC has no integrator (unintegr. = torque)."]
    return "\n".join(lines)


def study_json(result: StudyResult, base: Config) -> dict:
    """The map as a JSON-ready record (``--json``): every cell with its gains."""
    return {
        "config": base.source,
        "transient_cut_s": base.metrics.transient_cut_s,
        "cells": [{
            "scenario": c.scenario.label, "path": c.scenario.path,
            "slow_factor": c.scenario.slow_factor, "payload": c.scenario.payload,
            "fault": c.scenario.fault, "joint_controller": c.law, "setting": c.setting.label,
            "joint_bandwidth_rad_s": list(result.bandwidth_rad_s[c.scenario, c.law]),
            "steady_rms_contour_error_without_m": c.without_m,
            "steady_rms_contour_error_with_m": c.with_m, "ratio": c.ratio, "ccc": c.gains,
        } for c in result.cells],
    }


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``contour-sim ccc-study``."""
    p = argparse.ArgumentParser(prog="contour-sim ccc-study",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, type=Path, help="ROS 2 parameter file (YAML)")
    p.add_argument("--workers", type=_positive_int, default=2,
                   help="worker processes for the gain designs (default 2)")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write ccc_map.png into DIR")
    p.add_argument("--json", action="store_true", help="print JSON instead of the tables")
    return p


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def main(argv: list[str]) -> int:
    """``contour-sim ccc-study ARGS``: print the map (tables or JSON), optionally plot it;
    exit status 0, 2 on an unwritable plot directory (a bad file: ``cli.main``)."""
    from contour_control.cli import json_safe

    args = build_parser().parse_args(argv)
    base = load_config(args.config)
    laws = JOINT_CONTROLLERS
    result = run_study(base, SCENARIOS, laws, SETTINGS, args.workers)
    if args.json:
        print(json.dumps(json_safe(study_json(result, base)), indent=2))
    else:
        print(format_study(result, base, SCENARIOS, laws, SETTINGS))
    if args.plots:
        from contour_control.plots import plot_ccc_map

        target = args.plots / "ccc_map.png"
        try:
            plot_ccc_map(result.ratios(SCENARIOS, laws, SETTINGS),
                         [s.label for s in SCENARIOS], [c.label for c in SETTINGS],
                         [LABELS[law] for law in laws], target,
                         f"Where CCC helps: {base.source}")
        except OSError as exc:
            print(f"contour-sim ccc-study: error: cannot write {target}: {exc}",
                  file=sys.stderr)
            return 2
        print(f"plots: {target}", file=sys.stderr)
    return 0
