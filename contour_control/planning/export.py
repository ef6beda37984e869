"""Tabulate a trajectory: the array behind ``--export-trajectory`` and the reference topic."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from contour_control.reference import Trajectory

TABLE_COLUMNS = ("t", "x", "y", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2")
"""Columns of :func:`sample_table`: s, m, m, rad, rad, rad/s, rad/s, rad/s^2, rad/s^2."""


def sample_table(traj: Trajectory, times: Iterable[float]) -> np.ndarray:
    """Sample ``traj`` at ``times`` [s] into an (N, 9) array with columns TABLE_COLUMNS."""
    rows = []
    for t in times:
        r = traj.sample(float(t))
        rows.append((r.t, r.x, r.y, r.q1, r.q2, r.dq1, r.dq2, r.ddq1, r.ddq2))
    return np.array(rows, dtype=float).reshape(-1, len(TABLE_COLUMNS))


def table_times(duration_s: float, dt: float) -> np.ndarray:
    """0, dt, 2 dt, ... up to and including the end (the last step may be shorter) [s]."""
    if not dt > 0.0 or not math.isfinite(dt):
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    n = math.floor(duration_s / dt + 1e-9)
    times = np.arange(n + 1, dtype=float) * dt
    if duration_s - times[-1] > 1e-9 * max(1.0, duration_s):
        times = np.append(times, duration_s)
    return times


def write_trajectory_csv(path: str | Path, traj: Trajectory, dt: float) -> None:
    """Write the table of ``traj`` every ``dt`` seconds from 0 to its end as CSV, with the
    header row ``t,x,y,q1,q2,dq1,dq2,ddq1,ddq2``."""
    table = sample_table(traj, table_times(traj.duration_s, dt))
    np.savetxt(path, table, delimiter=",", header=",".join(TABLE_COLUMNS), comments="",
               fmt="%.12g")
