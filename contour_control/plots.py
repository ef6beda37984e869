"""PNG figures of runs in the layout of the paper's Figs 5-7 (raw path) and 8-10 (parabolic),
plus contour error and torque over time. Matplotlib with the Agg backend: files only."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from contour_control.simulation import SimulationResult

LABELS = {
    "pid": "PID",
    "ntsmc": "NTSMC",
    "antsmc": "ANTSMC",
    "ccc_antsmc": "CCC-ANTSMC",
    "ccc_pid": "CCC-PID",
    "ccc_ntsmc": "CCC-NTSMC",
}


def _label(name: str) -> str:
    return LABELS.get(name, name)


def plot_runs(
    runs: Mapping[str, SimulationResult], out_dir: Path, path_name: str, title: str
) -> list[Path]:
    """Write joint tracking, joint errors, contour, contour error and torque figures.

    Returns the files written: ``<path_name>_<figure>.png`` in ``out_dir``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    any_run = next(iter(runs.values()))

    def save(fig: plt.Figure, name: str) -> None:
        fig.suptitle(f"{title}: {name.replace('_', ' ')}")
        fig.tight_layout()
        target = out_dir / f"{path_name}_{name}.png"
        fig.savefig(target, dpi=110)
        plt.close(fig)
        written.append(target)

    fig = _joint_panels(runs, "q", "q{j} [rad]", "joint {j}", reference="q_ref")
    save(fig, "joint_tracking")
    fig = _joint_panels(runs, "joint_error", "e{j} [rad]", "joint {j} error", linthresh=1e-4)
    save(fig, "joint_errors")

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(any_run.xy_ref[:, 0], any_run.xy_ref[:, 1], "k--", lw=1.5, label="reference")
    for name, r in runs.items():
        ax.plot(r.xy[:, 0], r.xy[:, 1], lw=1, label=_label(name))
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "contour")

    fig, ax = plt.subplots(figsize=(10, 4))
    for name, r in runs.items():
        ax.plot(r.t, r.contour_error, lw=1, label=_label(name))
    ax.set(xlabel="t [s]", ylabel="contour error eps [m] (eq 40)")
    ax.set_yscale("symlog", linthresh=1e-5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "contour_error")

    fig = _joint_panels(runs, "torque", "tau{j} [N m]", "joint {j} torque", linthresh=10.0, lw=0.8)
    save(fig, "torque")
    return written


def _joint_panels(
    runs: Mapping[str, SimulationResult],
    series: str,
    ylabel: str,
    title: str,
    *,
    reference: str | None = None,
    linthresh: float | None = None,
    lw: float = 1.0,
) -> plt.Figure:
    """One panel per joint of the (n, 2) field ``series`` of every run over time, the first
    run's ``reference`` field dashed behind them; ``{j}`` in the labels is the joint number.
    A symlog y axis linear within ``linthresh`` of 0, if given."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for j, ax in enumerate(axes):
        if reference is not None:
            first = next(iter(runs.values()))
            ax.plot(first.t, getattr(first, reference)[:, j], "k--", lw=1.5, label="reference")
        for name, r in runs.items():
            ax.plot(r.t, getattr(r, series)[:, j], lw=lw, label=_label(name))
        ax.set(xlabel="t [s]", ylabel=ylabel.format(j=j + 1), title=title.format(j=j + 1))
        if linthresh is not None:
            ax.set_yscale("symlog", linthresh=linthresh)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    return fig
