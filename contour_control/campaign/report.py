"""Campaign statistics per (controller, path): distributions of the paper's RMS errors and the
fractions of runs that tripped a bound or diverged."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from contour_control.campaign.batch import (
    JOINT_ERROR_BOUND,
    NON_FINITE,
    SPEED_BOUND,
    STATUS_NAMES,
    BatchResult,
)
from contour_control.campaign.runner import CampaignResult


def distribution(values: np.ndarray) -> dict[str, float]:
    """Median, 95th percentile and worst (max) of the finite values; NaN if there are none."""
    v = values[np.isfinite(values)]
    if not v.size:
        return {"median": math.nan, "p95": math.nan, "worst": math.nan}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95.0)),
        "worst": float(v.max()),
    }


def worst_index(result: BatchResult) -> int | None:
    """The stable scenario (position in the set) with the largest RMS contour error."""
    eps = np.where(result.stable, result.rms_contour_error_m, -np.inf)
    return int(np.argmax(eps)) if result.stable.any() else None


def summarise(campaign: CampaignResult, max_unstable: int = 20) -> list[dict[str, Any]]:
    """One row per (controller, path): figures, fractions and the first unstable runs."""
    rows = []
    for (path, ctrl), r in campaign.results.items():
        n = len(r.status)
        worst = worst_index(r)
        unstable = np.flatnonzero(~r.stable)
        rows.append(
            {
                "controller": ctrl,
                "path": path,
                "scenarios": n,
                "completed": int(r.stable.sum()),
                "fraction_unstable": float((~r.stable).mean()),
                "fraction_diverged": float((r.status == NON_FINITE).mean()),
                "fraction_bound_tripped": float(
                    np.isin(r.status, (SPEED_BOUND, JOINT_ERROR_BOUND)).mean()
                ),
                "rms_contour_error_m": distribution(r.rms_contour_error_m),
                "rms_joint_error_rad": [distribution(r.rms_joint_error_rad[:, j]) for j in (0, 1)],
                "worst_scenario": None if worst is None else campaign.scenarios.as_dict(worst),
                "unstable_runs": [
                    {
                        "scenario": int(r.index[i]),
                        "status": STATUS_NAMES[r.status[i]],
                        "message": r.message(i),
                    }
                    for i in unstable[:max_unstable]
                ],
            }
        )
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The summary as a fixed-width text table (errors in mm and mrad)."""
    head = (
        f"{'controller':<12}{'path':<11}{'runs':>6}  {'RMS contour error [mm]':^26}"
        f"{'RMS e1 [mrad]':^26}{'RMS e2 [mrad]':^26}{'unstable':>9}{'bound':>7}"
        f"{'diverged':>9}"
    )
    sub = f"{'':<29}" + f"{'median':>8}{'p95':>9}{'worst':>9}" * 3
    lines = [head, sub]
    for row in rows:
        cells = [row["rms_contour_error_m"], *row["rms_joint_error_rad"]]
        figs = "".join(
            f"{1e3 * c['median']:8.3f}{1e3 * c['p95']:9.3f}{1e3 * c['worst']:9.3f}" for c in cells
        )
        lines.append(
            f"{row['controller']:<12}{row['path']:<11}{row['scenarios']:>6}  {figs}"
            f"{100 * row['fraction_unstable']:8.1f}%{100 * row['fraction_bound_tripped']:6.1f}%"
            f"{100 * row['fraction_diverged']:8.1f}%"
        )
    for row in rows:
        for u in row["unstable_runs"][:3]:
            lines.append(
                f"  {row['controller']}/{row['path']} scenario {u['scenario']}: {u['message']}"
            )
    return "\n".join(lines)
