"""All scenarios of a chunk: every scenario's single run, in parallel over scenarios.

A campaign scenario is the single run of ``scenarios.scenario(i).apply(config)``: its gains
vector, plant vector and initial state are built by the same code as the single run's, and
:func:`contour_control.simulation.run_batch` runs the same loop kernel and the same metrics
kernel for every scenario (a ``prange`` loop over scenarios, on every core numba uses), so a
batch equals its single runs by construction. The reference is shared: one precomputed
:class:`ReferenceGrid`. A scenario that leaves the admissible region (non-finite state, a
joint speed or joint error bound of :mod:`contour_control.simulation`) stops where it
tripped and is reported unstable with the reason and time; the others go on. Only the
figures of :func:`contour_control.metrics.compute_metrics` are kept unless ``record=True``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace

import numpy as np

from contour_control.campaign.spec import ScenarioSet
from contour_control.control.factory import gains_vector
from contour_control.jit import JIT_ENABLED
from contour_control.metrics import FIGURES, LOG_WIDTH
from contour_control.metrics import LOG_FIELDS as RUN_LOG_FIELDS
from contour_control.params import Config
from contour_control.reference import Trajectory
from contour_control.simulation import (
    ARITHMETIC_FAILURES,
    COMPLETED,
    NON_FINITE,
    REASONS,
    STATUS_NAMES,
    grid_spacing,
    loop_steps,
    reference_grid,
    run_batch,
    run_scenario,
)

__all__ = ["LOG_FIELDS", "STATUS_NAMES", "BatchResult", "ReferenceGrid", "simulate_batch",
           "simulate_runs"]

LOG_FIELDS = (
    "t",
    "q1",
    "q2",
    "dq1",
    "dq2",
    "x",
    "y",
    "tau1",
    "tau2",
    "contour_error",
    "khat1",
    "khat2",
)
"""Columns of :attr:`BatchResult.log` (``record=True``), a subset of a run's log row."""
_LOG_COLUMNS = [RUN_LOG_FIELDS.index(name) for name in LOG_FIELDS]
PROGRESS_PARTS = 20
"""Parts a batch is run in when progress is reported (once per part)."""

Progress = Callable[[float], None]
"""Called with the number of scenario-runs completed since the last call."""


@dataclass(frozen=True)
class ReferenceGrid:
    """The shared reference at the spacing a mode needs, as reference rows."""

    spacing_s: float
    table: np.ndarray
    """(n, reference.WIDTH) array of reference rows."""

    @classmethod
    def build(cls, trajectory: Trajectory, config: Config) -> ReferenceGrid:
        """Sample ``trajectory`` once with ``simulation.grid_spacing`` of the base config."""
        spacing, count = grid_spacing(config.simulation)
        return cls(spacing, reference_grid(trajectory, spacing, count))


@dataclass
class BatchResult:
    """Per-scenario outcome of a batch, in the order of its :class:`ScenarioSet`.

    The figures are those of :class:`contour_control.metrics.Metrics` (NaN for unstable
    runs); ``status`` is a code of :data:`STATUS_NAMES`, ``trip_time_s`` the control time at
    which the run tripped (NaN if it completed). ``log`` is (S, n_log, len(LOG_FIELDS)) with
    NaN after a trip, or None unless recorded.
    """

    index: np.ndarray
    rms_joint_error_rad: np.ndarray
    rms_contour_error_m: np.ndarray
    steady_rms_joint_error_rad: np.ndarray
    steady_rms_contour_error_m: np.ndarray
    max_contour_error_m: np.ndarray
    steady_max_contour_error_m: np.ndarray
    peak_torque_nm: np.ndarray
    torque_variation: np.ndarray
    status: np.ndarray
    trip_time_s: np.ndarray
    log: np.ndarray | None = None

    @property
    def stable(self) -> np.ndarray:
        return self.status == COMPLETED

    def message(self, i: int) -> str:
        """Scenario i's outcome, as ``SimulationResult.message`` words it."""
        if self.status[i] == COMPLETED:
            return "completed"
        return f"t = {self.trip_time_s[i]:.4f} s: {REASONS[self.status[i]]}"

    @classmethod
    def concatenate(cls, parts: list[BatchResult]) -> BatchResult:
        out = {}
        for f in fields(cls):
            vals = [getattr(p, f.name) for p in parts]
            if f.name == "log":
                out[f.name] = None if any(v is None for v in vals) else np.concatenate(vals)
            else:
                out[f.name] = np.concatenate(vals)
        return cls(**out)


def chunk_slices(n: int, n_chunks: int) -> list[slice]:
    """n scenarios cut into n_chunks nearly equal consecutive slices."""
    n_chunks = max(1, min(n, n_chunks))
    bounds = np.linspace(0, n, n_chunks + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds) if b > a]


def run_vectors(runs: Sequence[tuple[Config, str]]) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray]:
    """(gains, plants, initial states): row i is the gains vector, the plant vector and the
    initial (q, dq) of the single run of ``runs[i]`` (a configuration and a controller type),
    built as that run builds them."""
    gains, plants, x0 = [], [], []
    for cfg, controller_type in runs:
        gains.append(gains_vector(cfg.controller, cfg.control_model, controller_type))
        plants.append(cfg.build_plant().vector)
        x0.append([*cfg.simulation.initial_q_rad, *cfg.simulation.initial_dq_rad_s])
    return np.array(gains), np.array(plants), np.array(x0, dtype=float)


def simulate_batch(
    config: Config,
    scenarios: ScenarioSet,
    controller_type: str,
    grid: ReferenceGrid,
    *,
    record: bool = False,
    progress: Progress | None = None,
) -> BatchResult:
    """Run every scenario of ``scenarios`` under ``controller_type`` on the shared ``grid``.

    The base scenario (arm, gains, plant, simulation settings) is ``config``; each scenario
    replaces the fault, uncertainty scale, model error and initial state. Scenario i of the
    result is ``simulate`` of ``scenarios.scenario(i).apply(config)``: the same kernels on
    the same vectors.
    """
    runs = [(scenarios.scenario(i).apply(config), controller_type)
            for i in range(len(scenarios))]
    return simulate_runs(config, runs, grid, scenarios.index, record=record,
                         progress=progress)


def simulate_runs(
    config: Config,
    runs: Sequence[tuple[Config, str]],
    grid: ReferenceGrid,
    index: np.ndarray | None = None,
    *,
    record: bool = False,
    progress: Progress | None = None,
) -> BatchResult:
    """Run every (configuration, controller type) of ``runs`` on the shared ``grid``, in
    parallel: run i of the result is ``simulate`` of ``runs[i]``. Each configuration may
    differ from ``config`` in its gains, plant, model error and initial state, not in its
    simulation or metrics settings (``config``'s); ``index`` labels the runs (default
    0 .. n - 1)."""
    sim = config.simulation
    for cfg, _ in runs:
        start = replace(cfg.simulation, initial_q_rad=sim.initial_q_rad,
                        initial_dq_rad_s=sim.initial_dq_rad_s)
        if start != sim or cfg.metrics != config.metrics:
            raise ValueError(f"{cfg.source}: a batch runs one loop: the simulation and "
                             "metrics settings of every run must be the base's")
    s = loop_steps(sim)
    spacing, count = grid_spacing(sim)
    if abs(grid.spacing_s - spacing) > 1e-12 * spacing or len(grid.table) < count:
        raise ValueError(
            f"reference grid (spacing {grid.spacing_s} s, {len(grid.table)} "
            f"samples) does not fit the simulation ({spacing} s, {count} samples)"
        )
    table = np.ascontiguousarray(grid.table, dtype=float)
    gains, plants, x0 = run_vectors(runs)
    n = len(runs)
    out = np.full((n, len(FIGURES)), math.nan)
    rows = np.zeros(n, dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    stops = np.zeros(n, dtype=np.int64)
    logs = np.full((n if record else 1, s.n_log, LOG_WIDTH), math.nan)
    cut = float(config.metrics.transient_cut_s)
    loop = (s.continuous, s.period_s, s.h, s.n_sub, s.steps, s.log_every, s.n_delay, cut)
    if JIT_ENABLED:
        for part in chunk_slices(n, PROGRESS_PARTS if progress else 1):
            run_batch(gains[part], plants[part], x0[part], table, *loop,
                      logs[part] if record else logs, record, out[part], rows[part],
                      status[part], stops[part])
            if progress is not None:
                progress(part.stop - part.start)
    else:
        for i in range(n):
            log = logs[i] if record else logs[0]
            where = np.zeros(2, dtype=np.int64)
            try:
                rows[i], status[i], stops[i] = run_scenario(
                    gains[i], plants[i], table, x0[i], *loop, log, out[i], where)
            except ARITHMETIC_FAILURES:  # plain Python raises where compiled code gives NaN
                rows[i], status[i], stops[i] = where[1], NON_FINITE, where[0]
                out[i] = math.nan
            if progress is not None:
                progress(1)
    tripped = status != COMPLETED
    log = logs[:, : int(rows.max()), _LOG_COLUMNS] if record else None
    return BatchResult(
        index=np.arange(n) if index is None else index,
        **figure_columns(out),
        status=status.astype(np.int8),
        trip_time_s=np.where(tripped, stops * s.period_s, math.nan),
        log=log,
    )


def figure_columns(out: np.ndarray) -> dict[str, np.ndarray]:
    """The figures of rows of :data:`metrics.FIGURES` slots, by name: (S,) or (S, 2)."""
    columns: dict[str, list[int]] = {}
    for i, name in enumerate(FIGURES):
        columns.setdefault(name, []).append(i)
    return {name: out[:, c[0]].copy() if len(c) == 1 else out[:, c]
            for name, c in columns.items()}
