"""Campaign figures (matplotlib, Agg): error distributions and each controller's worst run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from contour_control.campaign.report import relative_change, worst_index
from contour_control.campaign.runner import CampaignResult


def _paths_and_controllers(campaign: CampaignResult) -> tuple[list[str], list[str]]:
    paths = list(dict.fromkeys(p for p, _ in campaign.results))
    ctrls = list(dict.fromkeys(c for _, c in campaign.results))
    return paths, ctrls


def _save(fig: plt.Figure, out_dir: str | Path, name: str) -> Path:
    """Lay ``fig`` out, write it to ``out_dir/name`` (PNG, 110 dpi), close it; the path."""
    fig.tight_layout()
    out = Path(out_dir) / name
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


_PANELS = (
    ("RMS contour error [mm]", lambda r: 1e3 * r.rms_contour_error_m),
    ("steady RMS contour error [um]", lambda r: 1e6 * r.steady_rms_contour_error_m),
    ("RMS joint 1 error [mrad]", lambda r: 1e3 * r.rms_joint_error_rad[:, 0]),
    ("RMS joint 2 error [mrad]", lambda r: 1e3 * r.rms_joint_error_rad[:, 1]),
)
"""(title, figure of a BatchResult in the title's unit) per column of the distribution plot."""


def plot_distributions(campaign: CampaignResult, out_dir: str | Path) -> Path:
    """Box plots of the whole-run RMS contour error, the steady RMS contour error (after
    ``metrics.transient_cut_s``) and the RMS joint errors of the completed runs, one row per
    path; each tick label gives the controller and the share of runs that did not complete."""
    paths, ctrls = _paths_and_controllers(campaign)
    fig, axes = plt.subplots(len(paths), len(_PANELS), figsize=(16, 3.8 * len(paths)),
                             squeeze=False)
    for row, path in enumerate(paths):
        for col, (title, figure) in enumerate(_PANELS):
            ax = axes[row, col]
            data, labels = [], []
            for ctrl in ctrls:
                r = campaign.results[path, ctrl]
                v = figure(r)[r.stable]
                data.append(v if v.size else np.array([np.nan]))
                labels.append(f"{ctrl}\n{100 * (~r.stable).mean():.0f}% unstable")
            ax.boxplot(data, showfliers=True, whis=(5, 95))
            ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7, rotation=35,
                          ha="right")
            finite = np.concatenate(data)
            finite = finite[np.isfinite(finite) & (finite > 0)]
            if finite.size and finite.max() > 10.0 * finite.min():
                ax.set_yscale("log")  # spreads over a decade or more: log, else linear
            ax.set_title(f"{title}, path {path}", fontsize=9)
            ax.grid(True, which="both", axis="y", alpha=0.3)
    fig.suptitle(f"Campaign: {len(campaign.scenarios)} scenarios (whiskers 5-95 %)")
    return _save(fig, out_dir, "campaign_distributions.png")


def plot_worst_runs(campaign: CampaignResult, out_dir: str | Path) -> list[Path]:
    """Per path: each controller's worst completed run (largest steady RMS contour error: the
    whole-run figure is set by the initial offset), re-run by the scalar core: end-effector path
    against the reference, and the contour error after ``metrics.transient_cut_s``."""
    paths, ctrls = _paths_and_controllers(campaign)
    cut = campaign.config.metrics.transient_cut_s
    outs = []
    for path in paths:
        fig, (ax_xy, ax_e) = plt.subplots(1, 2, figsize=(12, 4.6))
        ref_drawn = False
        for ctrl in ctrls:
            i = worst_index(campaign.results[path, ctrl], "steady_rms_contour_error_m")
            if i is None:
                continue
            run = campaign.single_run(path, ctrl, i)
            if not ref_drawn:
                ax_xy.plot(run.xy_ref[:, 0], run.xy_ref[:, 1], "k--", lw=1, label="reference")
                ref_drawn = True
            label = f"{ctrl} (scenario {int(campaign.scenarios.index[i])})"
            ax_xy.plot(run.xy[:, 0], run.xy[:, 1], lw=1, label=label)
            after = run.t >= cut
            ax_e.plot(run.t[after], 1e3 * run.contour_error[after], lw=1, label=label)
        ax_xy.set_aspect("equal", adjustable="datalim")
        ax_xy.set_xlabel("x [m]")
        ax_xy.set_ylabel("y [m]")
        ax_xy.set_title(f"Worst steady run per controller, path {path}")
        ax_xy.legend(fontsize=7)
        ax_e.set_xlabel("t [s]")
        ax_e.set_ylabel("contour error [mm]")
        ax_e.set_title(f"Contour error of the worst runs (eq 40), t >= {cut:g} s")
        ax_e.grid(True, alpha=0.3)
        ax_e.legend(fontsize=7)
        outs.append(_save(fig, out_dir, f"campaign_worst_{path}.png"))
    return outs


def plot_ccc_change(campaign: CampaignResult, out_dir: str | Path) -> Path | None:
    """Histograms, per path, of the per-scenario change the CCC layer makes to the steady RMS
    and steady maximum contour error (``ccc_X`` run / ``X`` run - 1, both completed); None if
    the campaign holds no such pair."""
    pairs = [(path, ctrl) for path, ctrl in campaign.results
             if ctrl.startswith("ccc_") and (path, ctrl.removeprefix("ccc_")) in campaign.results]
    if not pairs:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    names = (("steady_rms_contour_error_m", "steady RMS contour error"),
             ("steady_max_contour_error_m", "steady max |contour error|"))
    for ax, (name, title) in zip(axes, names, strict=True):
        changes = [
            100.0 * relative_change(campaign.results[path, ctrl.removeprefix("ccc_")],
                                    campaign.results[path, ctrl], name)
            for path, ctrl in pairs
        ]
        bins = np.histogram_bin_edges(np.concatenate([*changes, [0.0]]), bins=60)
        for (path, ctrl), change in zip(pairs, changes, strict=True):
            ax.hist(change, bins=bins, histtype="step", lw=1.2,
                    label=f"{ctrl} vs {ctrl.removeprefix('ccc_')}, {path} "
                          f"({100 * (change < 0).mean():.0f}% better, "
                          f"{100 * (change <= -50.0).mean():.0f}% halved)")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.axvline(-50.0, color="k", lw=0.8, ls="--")  # CCC halves the error left of it
        ax.set_xlabel("change with CCC [%] (negative = CCC better)")
        ax.set_ylabel("scenarios")
        ax.set_title(f"{title}, scenario by scenario", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Contour compensation across {len(campaign.scenarios)} scenarios")
    return _save(fig, out_dir, "campaign_ccc_change.png")
