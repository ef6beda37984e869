"""PNG figures of runs in the layout of the paper's Figs 5-7 (raw path) and 8-10 (parabolic),
plus contour error and torque over time. Matplotlib with the Agg backend: files only."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from contour_control.control.factory import LABELS
from contour_control.simulation import SimulationResult

MAP_SPAN = 100.0
"""The CCC map's colours run from 1 / MAP_SPAN to MAP_SPAN [-]."""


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


def plot_ccc_map(ratios: np.ndarray, rows: Sequence[str], columns: Sequence[str],
                 panels: Sequence[str], target: Path, title: str) -> Path:
    """The CCC map of ``contour-sim ccc-study``: one heatmap panel per joint controller
    (``panels``), a row per scenario and a column per CCC setting, coloured by the steady RMS
    contour error with CCC / without it on a log scale centred on 1 (blue: CCC helps, red: it
    hurts; saturated beyond :data:`MAP_SPAN` either way), each cell annotated with its
    ratio; ``ratios`` is (panel, row, column) [-], NaN where a run tripped (grey). Returns
    ``target``."""
    from matplotlib.colors import LogNorm

    norm = LogNorm(vmin=1.0 / MAP_SPAN, vmax=MAP_SPAN)
    cmap = plt.get_cmap("RdBu_r").with_extremes(bad="0.8")
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 + 2.9 * len(panels),
                                                      1.4 + 0.42 * len(rows)),
                             sharey=True, squeeze=False)
    image = None
    for k, ax in enumerate(axes[0]):
        image = ax.imshow(np.ma.masked_invalid(ratios[k]), cmap=cmap, norm=norm,
                          aspect="auto")
        for (i, j), r in np.ndenumerate(ratios[k]):
            text = ("trip" if not math.isfinite(r)
                    else f"{r:.0e}".replace("e-0", "e-") if r < 0.01 else f"{r:.2g}")
            dark = math.isfinite(r) and abs(math.log10(r)) > 0.6 * math.log10(MAP_SPAN)
            ax.text(j, i, text, ha="center", va="center", fontsize=7.5,
                    color="white" if dark else "black")
        ax.set_xticks(range(len(columns)), columns, rotation=35, ha="right", fontsize=8)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_title(panels[k], fontsize=10)
    bar = fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, pad=0.02)
    bar.set_label("steady RMS contour error, with CCC / without [-]")
    fig.suptitle(title, fontsize=10)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return target
