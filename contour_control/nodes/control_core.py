"""One control step of the controller node, with its monitoring values, ROS-free.

:class:`ControlCore` holds the controller built by the factory, the reference tables and the
run it follows. The reference time of a state is ``stamp - t0``:

* **Our bridge** names the run of every state (:class:`~contour_control.nodes.joint_input.
  RunTag`: its number, ``t0`` and the plan it follows). The core follows it: a new run resets
  the controller and anchors the reference time at the run's ``t0``; the plan must be a
  table the core has received (else no torque, counted). The bridge checks the arm against
  the same plan at the same time base, so the two never disagree about where the arm should
  be.
* **Another bridge** (no run tag): ``t0`` is the stamp of the first accepted state after a
  new reference arrived, as contour-sim's sampled run starts at 0.

In both cases a state stamped earlier than the last one stepped is stale (an old sample, a
replay) and refused, counted; a state stamped as the last one stepped is a lockstep resend,
answered again with the previous output. The controller's internal state (the PID integral,
K-hat) is integrated over the measured time between successive states (forward Euler, the
rate of the previous step over the interval that followed it, then projected), so the
adaptation keeps its speed whatever the bridge's rate; an interval outside
(0, :data:`MAX_DT_PERIODS` nominal periods] is clamped to that bound and counted. At a
constant rate this is exactly contour-sim's sampled loop. A law that fails (arithmetic
overflow on absurd input) or gives a non-finite torque gives zero torque, counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from contour_control.contour import monitor
from contour_control.control.factory import (
    Controller,
    ControllerConfig,
    make_controller,
    table_step,
)
from contour_control.jit import warm_up
from contour_control.model.two_link import TwoLinkParams
from contour_control.nodes.joint_input import HOLD_PLAN, NO_PLAN, RunTag
from contour_control.nodes.reference_table import ReferenceTable, hold_table

CONTOUR_FIELDS = ("contour_error_m", "contour_error_rate_mps", "error_x_m", "error_y_m")
"""Monitoring fields of ``~/contour_error``: eps (eq 40), d eps/dt, task errors P - P_d."""
TRACKING_FIELDS = ("e1_rad", "e2_rad", "de1_rad_s", "de2_rad_s")
"""Monitoring fields of ``~/tracking_error``: e = q - q_d and its rate (eq 10)."""
ADAPTIVE_FIELDS = ("khat1_nm", "khat2_nm")
"""Monitoring fields of ``~/adaptive_estimate``: K-hat (eq 26), NaN for non-adaptive laws."""
TIME_FIELDS = ("stamp_s", "step")
"""First fields of every monitoring message: the state's stamp [s] and the run's step count
(a gap in ``step`` shows a recorder which samples it lost)."""
MAX_DT_PERIODS = 10.0
"""Longest integration interval, in nominal periods: a longer gap (a stalled bridge, lost
states) integrates as this long."""
KEPT_TABLES = 3
"""Reference tables kept by plan id (the bridge may still follow the previous one)."""
ZERO_TORQUE = ZERO_RATE = (0.0, 0.0)
NO_ESTIMATE = (math.nan, math.nan)
"""The ``~/adaptive_estimate`` values of a non-adaptive law."""
LAW_FAILURES = (ArithmeticError, ValueError)
"""What a law raises on absurd input when it runs as plain Python (OverflowError in x**p)."""


@dataclass(slots=True)
class StepOutput:
    """What one control step produced: torques and the monitoring values."""

    stamp_ns: int
    step: int
    t_ref: float
    tau: tuple[float, float]
    values: tuple[float, ...]
    """The monitoring values (``contour.monitor``): the :data:`CONTOUR_FIELDS` then the
    :data:`TRACKING_FIELDS`."""
    adaptive: tuple[float, float]
    reference: np.ndarray
    """The reference row the step followed (contour_control.reference layout): the
    table's lookup buffer, valid until the next step looks up the same table."""

    @property
    def contour(self) -> tuple[float, ...]:
        """The :data:`CONTOUR_FIELDS` of this step."""
        return self.values[:4]

    @property
    def tracking(self) -> tuple[float, ...]:
        """The :data:`TRACKING_FIELDS` of this step."""
        return self.values[4:]

    @property
    def time_values(self) -> tuple[float, float]:
        """The :data:`TIME_FIELDS` of this step."""
        return self.stamp_ns * 1e-9, float(self.step)


@dataclass(slots=True)
class CoreCounters:
    steps: int = 0
    no_reference: int = 0
    """States without a reference to follow (none yet, or not the bridge's plan)."""
    non_finite_torque: int = 0
    law_failures: int = 0
    gain_updates: int = 0
    reference_updates: int = 0
    repeated_states: int = 0
    stale_states: int = 0
    """States stamped before the last one stepped, or before their run's t0 (dropped)."""
    runs: int = 0
    """Runs followed (our bridge's run tags)."""
    dt_clamped: int = 0
    """Integration intervals outside (0, MAX_DT_PERIODS periods], clamped."""
    reasons: dict[str, int] = field(default_factory=dict)

    def count(self, reason: str) -> None:
        self.reasons[reason] = self.reasons.get(reason, 0) + 1


class ControlCore:
    """Controller + reference tables + the run it follows.

    Parameters
    ----------
    config : the validated controller configuration.
    model : the arm as the controller believes it is.
    arm : the nominal arm (forward kinematics of the monitoring values).
    period_s : the nominal loop period (``loop.rate_hz``): the first step's interval bound.
    """

    def __init__(
        self, config: ControllerConfig, model: TwoLinkParams, arm: TwoLinkParams,
        period_s: float,
    ) -> None:
        self.config = config
        self.model = model
        self.arm = arm
        self.period_s = period_s
        self.max_dt_s = MAX_DT_PERIODS * period_s
        self.controller: Controller = make_controller(config, model)
        self._arm = np.array(arm, dtype=float)
        warm_up()  # compile or load the kernels now, not in the first step
        self.tables: dict[str, ReferenceTable] = {}
        self.reference: ReferenceTable | None = None
        """The newest table received."""
        self.run: RunTag | None = None
        self.t0_ns: int | None = None
        self.counters = CoreCounters()
        self._last_ns: int | None = None
        self._last_out: StepOutput | None = None
        self._rate: tuple[float, float] | None = None
        """The last step's state rate, integrated over the next interval (None: nothing to
        integrate: no state, a failed law, a new run)."""
        self._step = 0
        self._hold: ReferenceTable | None = None
        self._table: ReferenceTable | None = None
        """The table the current run follows, once found (:meth:`table_for`)."""

    # ------------------------------------------------------------------ inputs
    def set_reference(self, table: ReferenceTable) -> None:
        """A new table from the planner. Without run tags its time 0 is the next state (the
        controller restarts); with them it is used once the bridge's run follows it."""
        self.tables[table.plan_id] = table
        while len(self.tables) > KEPT_TABLES:
            del self.tables[next(iter(self.tables))]
        self.reference = table
        self._table = None  # the run's plan may be this one
        self.counters.reference_updates += 1
        if self.run is None:
            self._restart(None)

    def set_gains(self, config: ControllerConfig) -> None:
        """New gains; a controller of the same kind keeps its internal state (K-hat, integral)."""
        if config.type == self.controller.name:
            self.controller.set_gains(config)
        else:
            self.controller = make_controller(config, self.model)
        self.config = config
        self.counters.gain_updates += 1

    def restart(self) -> None:
        """A new run without run tags (the composed loop's simulated arm back at time 0):
        the controller reset, the reference time 0 at the next state."""
        self._restart(None)
        self.counters.runs += 1

    def _restart(self, run: RunTag | None) -> None:
        self.controller.reset()
        self.run = run
        self.t0_ns = None if run is None else run.t0_ns
        self._last_ns = None
        self._last_out = None
        self._rate = None
        self._step = 0
        self._hold = None
        self._table = None

    # ------------------------------------------------------------------ the step
    def table_for(self, run: RunTag | None, q: tuple[float, float]) -> ReferenceTable | None:
        """The table a state (at joint position ``q``) of ``run`` follows: the run's plan,
        the hold at the run's first position (plan ``hold``), or the newest table (no run
        tag)."""
        if run is None:
            return self.reference
        if run.plan == HOLD_PLAN:
            if self._hold is None:
                self._hold = hold_table(self.arm, q)
            return self._hold
        return self.tables.get(run.plan) if run.plan != NO_PLAN else None

    def step(self, stamp_ns: int, q: tuple[float, float], dq: tuple[float, float],
             run: RunTag | None = None) -> StepOutput | None:
        """Torque for the state sampled at ``stamp_ns`` of ``run``; None when there is no
        reference to follow or the state is stale (both counted)."""
        if run is not self.run and run is not None and run != self.run:
            self._restart(run)
            self.counters.runs += 1
        table = self._table
        if table is None:
            table = self._table = self.table_for(run, q)
            if table is None:
                self.counters.no_reference += 1
                self.counters.count("no reference" if run is None or run.plan == NO_PLAN
                                    else "reference of the bridge's run not received")
                return None
        last_ns = self._last_ns
        if self._last_out is not None and stamp_ns == last_ns:  # a lockstep resend
            self.counters.repeated_states += 1
            return self._last_out
        t0_ns = self.t0_ns
        if (last_ns is not None and stamp_ns < last_ns) or \
                (t0_ns is not None and stamp_ns < t0_ns):
            self.counters.stale_states += 1
            return None
        if t0_ns is None:
            t0_ns = self.t0_ns = stamp_ns
        rate = self._rate
        integrate = rate is not None
        dt = self._interval(stamp_ns, last_ns) if integrate else 0.0
        dz1, dz2 = rate if integrate else ZERO_RATE
        t = (stamp_ns - t0_ns) * 1e-9
        c = self.controller
        q1, q2 = q
        w1, w2 = dq
        try:  # the interval integrated, the reference looked up, the law, the monitoring
            out = table_step(c.gains, c.z, self._arm, table.table, table.buffer, t, q1, q2,
                             w1, w2, integrate, dz1, dz2, dt)
            tau = out[0], out[1]
            self._rate = (out[2], out[3]) if c.state_size else None
            khat = (out[4], out[5]) if c.adaptive else NO_ESTIMATE
            values = out[6:]
        except LAW_FAILURES:
            self.counters.law_failures += 1
            tau = ZERO_TORQUE
            values = monitor(self._arm, q1, q2, w1, w2, table.row(t))
            self._rate = None
            khat = c.adaptive_estimate() or NO_ESTIMATE
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            self.counters.non_finite_torque += 1
            tau = ZERO_TORQUE
            self._rate = None
        self._last_ns = stamp_ns
        self.counters.steps += 1
        self._step += 1
        self._last_out = StepOutput(stamp_ns, self._step, t, tau, values, khat, table.buffer)
        return self._last_out

    def _interval(self, stamp_ns: int, last_ns: int) -> float:
        """The interval [s] since the last step (stamped ``last_ns``), over which its rate
        is integrated (forward Euler, then the controller's projection), clamped to
        (0, ``max_dt_s``] (counted)."""
        dt = (stamp_ns - last_ns) / 1e9
        if not 0.0 < dt <= self.max_dt_s:
            self.counters.dt_clamped += 1
            dt = min(max(dt, 0.0), self.max_dt_s)
        return dt
