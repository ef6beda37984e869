"""Plot a planned trajectory against its raw polyline (Agg canvas, file output only)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from contour_control.planning.export import table_times
from contour_control.reference import Trajectory


def plot_planned_path(
    traj: Trajectory,
    raw_vertices: Sequence[tuple[float, float]] | np.ndarray,
    out_png: str | Path,
    dt: float = 1e-3,
) -> None:
    """Write a PNG: the planned path over the raw polyline (task plane, metres), and the
    planned speed |v| [m/s] and acceleration |a| [m/s^2] over time.

    Uses its own Agg canvas, so it never touches the global matplotlib backend.
    """
    times = table_times(traj.duration_s, dt)
    samples = [traj.sample(float(t)) for t in times]
    x = np.array([r.x for r in samples])
    y = np.array([r.y for r in samples])
    speed = np.array([np.hypot(r.dx, r.dy) for r in samples])
    accel = np.array([np.hypot(r.ddx, r.ddy) for r in samples])
    verts = np.asarray(raw_vertices, dtype=float).reshape(-1, 2)

    fig = Figure(figsize=(11.0, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    ax_path = fig.add_subplot(grid[:, 0])
    ax_path.plot(verts[:, 0], verts[:, 1], "k--", lw=1.0, label="raw path")
    if len(verts) <= 50:  # mark the vertices of a polyline, not of a finely sampled arc
        ax_path.plot(verts[:, 0], verts[:, 1], "ko", ms=3)
    ax_path.plot(x, y, "C0-", lw=1.5, label="planned")
    ax_path.plot(x[0], y[0], "C2>", ms=8, label="start")
    ax_path.set_xlabel("x [m]")
    ax_path.set_ylabel("y [m]")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.grid(True, lw=0.3)
    ax_path.legend(loc="best", fontsize=8)
    ax_v = fig.add_subplot(grid[0, 1])
    ax_v.plot(times, speed, "C0-")
    ax_v.set_ylabel("|v| [m/s]")
    ax_v.grid(True, lw=0.3)
    ax_a = fig.add_subplot(grid[1, 1], sharex=ax_v)
    ax_a.plot(times, accel, "C3-")
    ax_a.set_ylabel("|a| [m/s$^2$]")
    ax_a.set_xlabel("t [s]")
    ax_a.grid(True, lw=0.3)
    fig.savefig(out_png, dpi=110)
