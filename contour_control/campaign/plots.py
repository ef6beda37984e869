"""Campaign figures (matplotlib, Agg): error distributions and each controller's worst run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from contour_control.campaign.report import worst_index
from contour_control.campaign.runner import CampaignResult


def _paths_and_controllers(campaign: CampaignResult) -> tuple[list[str], list[str]]:
    paths = list(dict.fromkeys(p for p, _ in campaign.results))
    ctrls = list(dict.fromkeys(c for _, c in campaign.results))
    return paths, ctrls


def plot_distributions(campaign: CampaignResult, out_dir: str | Path) -> Path:
    """Box plots of the RMS contour and joint errors of the completed runs, one row per path;
    each tick label gives the controller and the share of runs that did not complete."""
    paths, ctrls = _paths_and_controllers(campaign)
    fig, axes = plt.subplots(len(paths), 3, figsize=(13, 3.6 * len(paths)), squeeze=False)
    titles = ("RMS contour error [mm]", "RMS joint 1 error [mrad]", "RMS joint 2 error [mrad]")
    for row, path in enumerate(paths):
        for col, title in enumerate(titles):
            ax = axes[row, col]
            data, labels = [], []
            for ctrl in ctrls:
                r = campaign.results[path, ctrl]
                v = r.rms_contour_error_m if col == 0 else r.rms_joint_error_rad[:, col - 1]
                v = 1e3 * v[r.stable]
                data.append(v if v.size else np.array([np.nan]))
                labels.append(f"{ctrl}\n{100 * (~r.stable).mean():.0f}% unstable")
            ax.boxplot(data, showfliers=True, whis=(5, 95))
            ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
            ax.set_yscale("log")
            ax.set_title(f"{title}, path {path}", fontsize=9)
            ax.grid(True, which="both", axis="y", alpha=0.3)
    fig.suptitle(f"Campaign: {len(campaign.scenarios)} scenarios (whiskers 5-95 %)")
    fig.tight_layout()
    out = Path(out_dir) / "campaign_distributions.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_worst_runs(campaign: CampaignResult, out_dir: str | Path) -> list[Path]:
    """Per path: each controller's worst completed run (largest RMS contour error), re-run by
    the scalar core: end-effector path against the reference, and contour error over time."""
    paths, ctrls = _paths_and_controllers(campaign)
    outs = []
    for path in paths:
        fig, (ax_xy, ax_e) = plt.subplots(1, 2, figsize=(12, 4.6))
        ref_drawn = False
        for ctrl in ctrls:
            i = worst_index(campaign.results[path, ctrl])
            if i is None:
                continue
            run = campaign.single_run(path, ctrl, i)
            if not ref_drawn:
                ax_xy.plot(run.xy_ref[:, 0], run.xy_ref[:, 1], "k--", lw=1, label="reference")
                ref_drawn = True
            label = f"{ctrl} (scenario {int(campaign.scenarios.index[i])})"
            ax_xy.plot(run.xy[:, 0], run.xy[:, 1], lw=1, label=label)
            ax_e.plot(run.t, 1e3 * run.contour_error, lw=1, label=label)
        ax_xy.set_aspect("equal", adjustable="datalim")
        ax_xy.set_xlabel("x [m]")
        ax_xy.set_ylabel("y [m]")
        ax_xy.set_title(f"Worst run per controller, path {path}")
        ax_xy.legend(fontsize=7)
        ax_e.set_xlabel("t [s]")
        ax_e.set_ylabel("contour error [mm]")
        ax_e.set_title("Contour error of the worst runs (eq 40)")
        ax_e.grid(True, alpha=0.3)
        ax_e.legend(fontsize=7)
        fig.tight_layout()
        out = Path(out_dir) / f"campaign_worst_{path}.png"
        fig.savefig(out, dpi=110)
        plt.close(fig)
        outs.append(out)
    return outs
