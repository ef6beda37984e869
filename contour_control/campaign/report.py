"""Campaign statistics per (controller, path): distributions of the paper's RMS errors and the
fractions of runs that tripped a bound or diverged."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from contour_control.campaign.batch import BatchResult
from contour_control.campaign.runner import CampaignResult
from contour_control.campaign.spec import ScenarioSet
from contour_control.simulation import (
    JOINT_ERROR_BOUND,
    NON_FINITE,
    SPEED_BOUND,
    STATUS_NAMES,
)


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


def worst_index(result: BatchResult, figure: str = "rms_contour_error_m") -> int | None:
    """The stable scenario (position in the set) with the largest ``figure`` (a per-scenario
    contour-error field of :class:`BatchResult`); None if no run completed."""
    values = getattr(result, figure)
    eps = np.where(result.stable & np.isfinite(values), values, -np.inf)
    return int(np.argmax(eps)) if np.isfinite(eps).any() else None


def relative_change(base: BatchResult, compensated: BatchResult, figure: str) -> np.ndarray:
    """``compensated / base - 1`` of a per-scenario figure, over the scenarios where both runs
    completed with a finite, nonzero base figure (both results hold one ScenarioSet)."""
    b, c = getattr(base, figure), getattr(compensated, figure)
    ok = base.stable & compensated.stable & np.isfinite(b) & np.isfinite(c) & (b > 0.0)
    return c[ok] / b[ok] - 1.0


def paired_change(base: BatchResult, compensated: BatchResult) -> dict[str, Any]:
    """The CCC layer against its joint controller alone, scenario by scenario.

    Both results hold the same scenarios (one :class:`ScenarioSet`), so each scenario is its
    own control: the relative change ``compensated / base - 1`` of the steady RMS and steady
    maximum contour error over the scenarios where both runs completed, its median, 5-95 %
    range and worst (largest) value, and the shares of those scenarios in which the
    compensated run is better, and at least twice as good (change <= -50 %).
    """
    out: dict[str, Any] = {}
    for name in ("steady_rms_contour_error_m", "steady_max_contour_error_m"):
        change = relative_change(base, compensated, name)
        if change.size:
            p5, med, p95 = np.percentile(change, (5.0, 50.0, 95.0))
            out[name] = {"scenarios": int(change.size), "share_better": float((change < 0).mean()),
                         "share_halved": float((change <= -0.5).mean()),
                         "median_change": float(med), "p5_change": float(p5),
                         "p95_change": float(p95), "worst_change": float(change.max())}
        else:
            out[name] = {"scenarios": 0, "share_better": math.nan, "share_halved": math.nan,
                         "median_change": math.nan, "p5_change": math.nan,
                         "p95_change": math.nan, "worst_change": math.nan}
    return out


def summarise_pairs(campaign: CampaignResult) -> list[dict[str, Any]]:
    """:func:`paired_change` for every ``ccc_X`` run whose joint controller ``X`` also ran."""
    rows = []
    for (path, ctrl), r in campaign.results.items():
        base = ctrl.removeprefix("ccc_")
        if base != ctrl and (path, base) in campaign.results:
            rows.append({"controller": ctrl, "against": base, "path": path,
                         **paired_change(campaign.results[path, base], r)})
    return rows


def average_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 0 .. n-1 of ``values``, ties given the mean of the ranks they span."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(len(values), dtype=float)
    _, group, counts = np.unique(values, return_inverse=True, return_counts=True)
    return (np.bincount(group, weights=ranks) / counts)[group]


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation of a and b (Pearson's on average ranks); NaN if either is
    constant or there are fewer than 3 pairs."""
    if len(a) < 3:
        return math.nan
    ra, rb = average_ranks(a), average_ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    denominator = math.sqrt(float(np.dot(ra, ra) * np.dot(rb, rb)))
    return float(np.dot(ra, rb) / denominator) if denominator > 0.0 else math.nan


def sampled_factors(scenarios: ScenarioSet) -> dict[str, np.ndarray]:
    """The sampled quantities that vary across the set, one column each (per joint as
    ``name[j]``; a draw shared by both joints once, as ``name``)."""
    out: dict[str, np.ndarray] = {}
    for name, values in scenarios.__dict__.items():
        if name == "index":
            continue
        columns = [values] if values.ndim == 1 else [values[:, 0], values[:, 1]]
        if len(columns) == 2 and np.array_equal(columns[0], columns[1]):
            columns = columns[:1]
        for j, col in enumerate(columns):
            if np.ptp(col) > 0.0:
                out[name if len(columns) == 1 else f"{name}[{j}]"] = col
    return out


def drivers(result: BatchResult, scenarios: ScenarioSet,
            figure: str = "steady_rms_contour_error_m") -> list[dict[str, Any]]:
    """Spearman's correlation of ``figure`` with every varying sampled factor over the
    completed runs, strongest first: which draws make a controller's runs good or bad."""
    ok = result.stable & np.isfinite(getattr(result, figure))
    y = getattr(result, figure)[ok]
    rows = [{"factor": name, "spearman": spearman(col[ok], y)}
            for name, col in sampled_factors(scenarios).items()]
    return sorted(rows, key=lambda r: -abs(r["spearman"]) if math.isfinite(r["spearman"])
                  else 0.0)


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
                "steady_rms_contour_error_m": distribution(r.steady_rms_contour_error_m),
                "steady_max_contour_error_m": distribution(r.steady_max_contour_error_m),
                "steady_rms_joint_error_rad": [
                    distribution(r.steady_rms_joint_error_rad[:, j]) for j in (0, 1)
                ],
                "steady_rms_contour_error_drivers": drivers(r, campaign.scenarios),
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


def format_table(
    rows: list[dict[str, Any]], pairs: list[dict[str, Any]], transient_cut_s: float
) -> str:
    """The summary as fixed-width text tables: whole-run figures (mm, mrad), the figures after
    the transient (um, mrad), their strongest drivers, and the paired CCC changes of
    :func:`summarise_pairs`."""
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
    lines += ["", f"after the transient (t >= {transient_cut_s:g} s, metrics.transient_cut_s)",
              f"{'controller':<12}{'path':<11}{'runs':>6}  {'steady RMS contour [um]':^26}"
              f"{'steady max |contour| [um]':^26}{'steady RMS e1 [mrad]':^26}"
              f"{'steady RMS e2 [mrad]':^26}",
              f"{'':<29}" + f"{'median':>8}{'p95':>9}{'worst':>9}" * 4]
    for row in rows:
        cells = [row["steady_rms_contour_error_m"], row["steady_max_contour_error_m"]]
        figs = "".join(
            f"{1e6 * c['median']:8.1f}{1e6 * c['p95']:9.1f}{1e6 * c['worst']:9.1f}" for c in cells
        ) + "".join(
            f"{1e3 * c['median']:8.3f}{1e3 * c['p95']:9.3f}{1e3 * c['worst']:9.3f}"
            for c in row["steady_rms_joint_error_rad"]
        )
        lines.append(f"{row['controller']:<12}{row['path']:<11}{row['scenarios']:>6}  {figs}")
    lines += ["", "what drives the steady RMS contour error (Spearman rank correlation with the "
              "sampled factors, strongest three)"]
    for row in rows:
        top = "  ".join(f"{d['factor']} {d['spearman']:+.2f}"
                        for d in row["steady_rms_contour_error_drivers"][:3])
        lines.append(f"{row['controller']:<12}{row['path']:<11}  {top}")
    if pairs:
        lines += ["", "contour compensation, scenario by scenario (CCC run / joint controller "
                  "alone - 1, where both completed)",
                  f"{'controller':<12}{'against':<9}{'path':<11}{'runs':>6}"
                  f"{'steady RMS contour':^51}{'steady max |contour|':^51}",
                  f"{'':<38}" + 2 * (f"{'better':>8}{'halved':>8}{'median':>9}{'p5':>8}"
                                     f"{'p95':>9}{'worst':>9}")]
        for p in pairs:
            figs = "".join(
                f"{100 * c['share_better']:7.0f}%{100 * c['share_halved']:7.0f}%"
                f"{100 * c['median_change']:+8.1f}%"
                f"{100 * c['p5_change']:+7.1f}%{100 * c['p95_change']:+8.1f}%"
                f"{100 * c['worst_change']:+8.1f}%"
                for c in (p["steady_rms_contour_error_m"], p["steady_max_contour_error_m"])
            )
            n = p["steady_rms_contour_error_m"]["scenarios"]
            lines.append(f"{p['controller']:<12}{p['against']:<9}{p['path']:<11}{n:>6}{figs}")
    for row in rows:
        for u in row["unstable_runs"][:3]:
            lines.append(
                f"  {row['controller']}/{row['path']} scenario {u['scenario']}: {u['message']}"
            )
    return "\n".join(lines)
