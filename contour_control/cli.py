"""``contour-sim``: the paper's Section 5.1 study from a parameter file, without ROS.

    contour-sim --config config/simulation.yaml [--controller NAME|all] [--path raw|parabolic|both]
                [--plots DIR] [--json] [--export-trajectory FILE.csv] [--workers N]
    contour-sim stability --config config/simulation.yaml [--controller NAME|all]
    contour-sim ccc-study --config config/simulation_1khz.yaml [--plots DIR] [--json]
    contour-sim ccc-gains --config config/simulation_1khz.yaml [--path raw|parabolic]
                [--controller pid|ntsmc|antsmc] [--damping Z] [--bandwidth W] [--delay S]
    contour-sim delay-study --config config/experiment.yaml [--delays 0,0.001,0.002]
    contour-sim campaign --config ... --scenarios N   (see docs/campaign.md)

A bad parameter file exits with status 2 and the loader's message.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from contour_control.control.factory import CONTROLLER_TYPES, PAPER_CONTROLLERS
from contour_control.jit import process_pool
from contour_control.paper_tables import PAPER_TABLES
from contour_control.params import Config, ConfigError, load_config
from contour_control.planning.errors import PlanningError
from contour_control.runs import Run, run_many, run_one, trajectory_for, with_step

PATHS = ("raw", "parabolic")
STABILITY_PERIODS_S = (5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5)
"""Candidate control periods / integration steps, scanned from the largest down."""


def _controllers(choice: str) -> list[str]:
    return list(PAPER_CONTROLLERS) if choice == "all" else [choice]


def _paths(choice: str) -> list[str]:
    return list(PATHS) if choice == "both" else [choice]


def _fmt(v: float, width: int = 9) -> str:
    return f"{v:{width}.4f}" if math.isfinite(v) else f"{'diverged':>{width}}"


def _fmt_e(v: float) -> str:
    return f"{v:10.3e}" if math.isfinite(v) else f"{'-':>10}"


def format_table(runs: list[Run], path: str, config: Config, compare: str = "simulation") -> str:
    """The paper's table layout, our figures beside the paper's, then the steady-part figures."""
    title, paper = PAPER_TABLES[compare][path]
    sim = config.simulation
    step = sim.integration_step_s if sim.mode == "continuous" else sim.control_period_s
    lines = [
        f"{title} ({path} path, {sim.mode} control, "
        f"{'integration step' if sim.mode == 'continuous' else 'control period'} {step:g} s)",
        f"{'controller':<12} {'RMS e1 [rad]':>21} {'RMS e2 [rad]':>21} {'RMS contour [m]':>21}",
        f"{'':<12} {'ours':>10} {'paper':>10} {'ours':>10} {'paper':>10} "
        f"{'ours':>10} {'paper':>10}",
    ]
    for r in runs:
        m = r.metrics
        p = paper.get(r.controller, (math.nan,) * 3)
        lines.append(
            f"{r.controller:<12} {_fmt(m.rms_joint_error_rad[0], 10)} {_fmt(p[0], 10)} "
            f"{_fmt(m.rms_joint_error_rad[1], 10)} {_fmt(p[1], 10)} "
            f"{_fmt(m.rms_contour_error_m, 10)} {_fmt(p[2], 10)}"
        )
    cut = config.metrics.transient_cut_s
    lines += [
        "",
        f"Steady part (t >= {cut:g} s) and what the paper does not report:",
        f"{'controller':<12} {'RMS e1':>10} {'RMS e2':>10} {'RMS eps':>10} {'max|eps|':>10} "
        f"{'peak tau1':>10} {'peak tau2':>10} {'TV [Nm/s]':>10}",
    ]
    for r in runs:
        m = r.metrics
        lines.append(
            f"{r.controller:<12} {_fmt_e(m.steady_rms_joint_error_rad[0])} "
            f"{_fmt_e(m.steady_rms_joint_error_rad[1])} {_fmt_e(m.steady_rms_contour_error_m)} "
            f"{_fmt_e(m.steady_max_contour_error_m)} {_fmt_e(m.peak_torque_nm[0])} "
            f"{_fmt_e(m.peak_torque_nm[1])} {_fmt_e(m.torque_variation)}"
            + ("" if r.result.stable else f"  ({r.result.message})")
        )
    return "\n".join(lines)


def run_json(run: Run) -> dict:
    """One run's figures and outcome as a JSON record (``--json``)."""
    m = run.metrics
    return {
        "path": run.path,
        "controller": run.controller,
        "rms_joint_error_rad": list(m.rms_joint_error_rad),
        "rms_contour_error_m": m.rms_contour_error_m,
        "steady_rms_joint_error_rad": list(m.steady_rms_joint_error_rad),
        "steady_rms_contour_error_m": m.steady_rms_contour_error_m,
        "max_contour_error_m": m.max_contour_error_m,
        "peak_torque_nm": list(m.peak_torque_nm),
        "torque_variation": m.torque_variation,
        "stable": m.stable,
        "message": run.result.message,
    }


def json_safe(obj: object) -> object:
    """``obj`` with every non-finite float (in nested dicts, lists and tuples) as None: NaN is
    not JSON, so diverged figures become null. Shared by every ``contour-sim`` command."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, type=Path, help="ROS 2 parameter file (YAML)")
    p.add_argument("--controller", default="all", choices=["all", *CONTROLLER_TYPES])
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="worker processes (default: up to 2)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The parser of the single-run comparison (``contour-sim`` without a sub-command)."""
    p = argparse.ArgumentParser(prog="contour-sim", description=__doc__.split("\n\n")[0])
    _add_common(p)
    p.add_argument("--path", default="both", choices=["raw", "parabolic", "both"])
    p.add_argument("--plots", type=Path, metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--json", action="store_true", help="print JSON records instead of tables")
    p.add_argument("--compare", default="simulation", choices=list(PAPER_TABLES),
                   help="which of the paper's tables to print beside ours (default: "
                        "simulation, Tables 1-2; experiment: Tables 3-4)")  # fmt: skip
    p.add_argument("--export-trajectory", type=Path, metavar="FILE.csv",
                   help="write the planned reference (t,x,y,q1,q2,dq1,dq2,ddq1,ddq2)")  # fmt: skip
    return p


def build_stability_parser() -> argparse.ArgumentParser:
    """The parser of ``contour-sim stability``."""
    p = argparse.ArgumentParser(
        prog="contour-sim stability",
        description="Largest sampling period and integration step at which each loop is stable.",
    )
    _add_common(p)
    p.add_argument("--path", default="raw", choices=list(PATHS))
    p.add_argument("--json", action="store_true")
    return p


def cmd_run(args: argparse.Namespace) -> int:
    """Every chosen controller on every chosen path: tables or JSON, optional CSV and plots."""
    config = load_config(args.config)
    paths = _paths(args.path)
    for path in paths:
        trajectory_for(config, path)  # a bad path fails here, before any worker starts
    runs = run_many(config, paths, _controllers(args.controller), args.workers)
    if args.export_trajectory:
        from contour_control.planning import write_trajectory_csv

        write_trajectory_csv(args.export_trajectory, trajectory_for(config, paths[-1]),
                             config.simulation.log_period_s)  # fmt: skip
    if args.json:
        print(json.dumps({"results": json_safe([run_json(r) for r in runs])}, indent=2))
    else:
        for path in paths:
            selected = [r for r in runs if r.path == path]
            print(format_table(selected, path, config, args.compare))
            print()
    if args.plots:
        _write_plots(config, runs, paths, args.plots, args.compare)
    return 0


def _write_plots(
    config: Config, runs: list[Run], paths: list[str], out_dir: Path, compare: str
) -> None:
    from contour_control.planning.plot import plot_planned_path
    from contour_control.plots import plot_runs

    written = []
    for path in paths:
        selected = {r.controller: r.result for r in runs if r.path == path and len(r.result.t)}
        if selected:
            title = f"{PAPER_TABLES[compare][path][0]} scenario, {path} path"
            written += plot_runs(selected, out_dir, path, title)
    if "parabolic" in paths:
        target = out_dir / "parabolic_planned_path.png"
        polyline = config.planner.path.build(config.arm.params).polyline()
        plot_planned_path(trajectory_for(config, "parabolic"), polyline, target)
        written.append(target)
    print("plots: " + ", ".join(str(w) for w in written), file=sys.stderr)


def stability_scan(config: Config, path: str, controller: str, mode: str) -> tuple[float, Run]:
    """Largest candidate period (scanning down) at which the run completes, and that run."""
    last = None
    for period in STABILITY_PERIODS_S:
        sim = with_step(config.simulation, mode, period, 1e-4)
        last = run_one(config, path, controller, sim)
        if last.result.stable:
            return period, last
    return math.nan, last


def _stability_job(args: tuple[Config, str, str, str]) -> tuple[str, str, float, Run]:
    config, path, controller, mode = args
    period, run = stability_scan(config, path, controller, mode)
    return controller, mode, period, run


def cmd_stability(args: argparse.Namespace) -> int:
    """Per controller and mode, the largest candidate step at which the run completes."""
    config = load_config(args.config)
    trajectory_for(config, args.path)
    jobs = [(config, args.path, c, m) for c in _controllers(args.controller)
            for m in ("sampled", "continuous")]  # fmt: skip
    if args.workers > 1:
        with process_pool(args.workers) as pool:
            found = list(pool.map(_stability_job, jobs))
    else:
        found = [_stability_job(j) for j in jobs]
    if args.json:
        records = [
            {"controller": c, "mode": m, "largest_stable_step_s": p,
             "steady_rms_contour_error_m": r.metrics.steady_rms_contour_error_m}
            for c, m, p, r in found
        ]  # fmt: skip
        print(json.dumps({"config": str(args.config), "path": args.path,
                          "stability": json_safe(records)}, indent=2))  # fmt: skip
        return 0
    print(f"Stability map of {args.config} ({args.path} path); candidates "
          + ", ".join(f"{p:g}" for p in STABILITY_PERIODS_S) + " s")  # fmt: skip
    print(f"{'controller':<12} {'mode':<11} {'largest stable step [s]':>24} "
          f"{'steady RMS eps there [m]':>26}")  # fmt: skip
    for c, m, p, r in found:
        step = f"{p:g}" if math.isfinite(p) else "none"
        print(f"{c:<12} {m:<11} {step:>24} {_fmt_e(r.metrics.steady_rms_contour_error_m):>26}")
    print("sampled: control period with zero-order hold (plant sub-stepped <= 1e-4 s); "
          "continuous: RK4 integration step with the controller at every stage.")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``contour-sim``: dispatch the sub-commands; exit status 2 on a bad parameter file."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] == "stability":
            return cmd_stability(build_stability_parser().parse_args(argv[1:]))
        if argv and argv[0] == "ccc-study":
            from contour_control.ccc_study import main as study_main

            return study_main(argv[1:])
        if argv and argv[0] == "ccc-gains":
            from contour_control.ccc_design import main as gains_main

            return gains_main(argv[1:])
        if argv and argv[0] == "delay-study":
            from contour_control.delay_study import main as delay_main

            return delay_main(argv[1:])
        if argv and argv[0] == "campaign":
            from contour_control.campaign.cli import main as campaign_main

            return campaign_main(argv[1:])
        return cmd_run(build_parser().parse_args(argv))
    except (ConfigError, PlanningError) as exc:
        print(f"contour-sim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
