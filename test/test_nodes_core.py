"""ROS-free helpers of the nodes: reference table, JointState checks, control core,
lockstep sequencing, the composed loop. No rclpy here."""

from __future__ import annotations

import math
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from contour_control.control.factory import make_controller
from contour_control.nodes.bridge_core import FreeRunSequencer, LockstepSequencer, Runs
from contour_control.nodes.control_core import ControlCore
from contour_control.nodes.joint_input import HOLD_PLAN, JointStateMapper, RunTag
from contour_control.nodes.loop import ControlLoop
from contour_control.nodes.reference_table import (
    FIELDS,
    ReferenceTableError,
    decode,
    encode,
    sample_trajectory,
)
from contour_control.params import load_bridge_file, load_config
from contour_control.reference import Q1, as_row
from contour_control.runs import run_one, trajectory_for
from hardware_bridge.backends import make_backend
from hardware_bridge.bridge import Bridge
from hardware_bridge.safety import SafetyLayer

SIM_1KHZ = Path(__file__).resolve().parents[1] / "config" / "simulation_1khz.yaml"


@pytest.fixture(scope="module")
def config():
    return load_config(SIM_1KHZ)


@pytest.fixture(scope="module")
def table(config):
    samples = sample_trajectory(trajectory_for(config, "raw"), 0.001)
    enc = encode(samples)
    return samples, decode(enc.labels, enc.sizes, enc.data)


def test_reference_table_round_trip_on_grid(table) -> None:
    samples, decoded = table
    assert len(decoded) == len(samples) == 3001
    for k in (0, 1, 1234, 3000):
        assert decoded.sample(k * 0.001) == samples[k]


@pytest.mark.parametrize("profile", ["raw", "parabolic"])
def test_reference_table_holds_the_end_at_rest_as_the_trajectory_does(config, profile) -> None:
    trajectory = trajectory_for(config, profile)
    samples = sample_trajectory(trajectory, 0.001)
    enc = encode(samples)
    decoded = decode(enc.labels, enc.sizes, enc.data)
    end = trajectory.duration_s
    assert samples[-1].t == pytest.approx(end)
    assert abs(samples[-1].dx) + abs(samples[-1].dq1) > 0.0  # the path ends moving (abrupt)
    for t in (end + 0.001, end + 0.0004, 10.0):
        assert decoded.sample(t) == trajectory.sample(t)


def test_reference_table_interpolates_between_rows(table) -> None:
    samples, decoded = table
    mid = decoded.sample(0.0105)
    a, b = samples[10], samples[11]
    assert mid.q1 == pytest.approx(0.5 * (a.q1 + b.q1))
    assert mid.kind == a.kind and mid.turn == a.turn


@pytest.mark.parametrize(
    ("labels", "sizes", "n_data", "message"),
    [
        (["samples"], [1], 20, "2 layout dims"),
        (["rows", ",".join(FIELDS)], [1, 20], 20, r"dim\[0\]"),
        (["samples", "t,x"], [1, 20], 20, "fields"),
        (["samples", ",".join(FIELDS)], [2, 20], 20, "layout says"),
    ],
)
def test_reference_table_rejects_bad_layouts(labels, sizes, n_data, message) -> None:
    with pytest.raises(ReferenceTableError, match=message):
        decode(labels, sizes, [0.0] * n_data)


def test_reference_table_rejects_nan_and_bad_grid(table) -> None:
    samples, _ = table
    enc = encode(samples[:3])
    data = list(enc.data)
    data[5] = math.nan
    with pytest.raises(ReferenceTableError, match="NaN"):
        decode(enc.labels, enc.sizes, data)
    data = list(enc.data)
    data[2 * len(FIELDS)] = 0.0025  # third sample time off the grid
    with pytest.raises(ReferenceTableError, match="grid"):
        decode(enc.labels, enc.sizes, data)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda rows: rows[1].__setitem__(0, 1e-310), "sample period 1e-310 s outside"),
        (lambda rows: rows[1].__setitem__(0, 60.0), "sample period 60 s outside"),
        (lambda rows: rows[0].__setitem__(1, 2e6), "beyond 1e"),
        (lambda rows: rows[0].__setitem__(FIELDS.index("radius"), -1.0), "radius >= 0"),
    ],
)
def test_reference_table_rejects_what_would_overflow_the_controller(table, change, message
                                                                    ) -> None:
    """Tables that decode() once accepted and that made controller_node die of an
    OverflowError (2 rows at t = [0, 1e-310], issue 11.11), and their neighbours."""
    samples, _ = table
    enc = encode(samples[:2])
    m = len(FIELDS)
    rows = [list(enc.data[i * m:(i + 1) * m]) for i in range(2)]
    change(rows)
    with pytest.raises(ReferenceTableError, match=message):
        decode(enc.labels, enc.sizes, rows[0] + rows[1])


def test_joint_state_mapper() -> None:
    m = JointStateMapper(("joint1", "joint2"))
    assert m.convert(["joint1", "joint2"], [0.1, 0.2], [1.0, 2.0], 3, 5) == (
        3_000_000_005, (0.1, 0.2), (1.0, 2.0))
    assert m.convert(["joint2", "extra", "joint1"], [0.2, 9.0, 0.1], [2.0, 9.0, 1.0]) == (
        0, (0.1, 0.2), (1.0, 2.0))
    assert m.convert(["joint1"], [0.1], [1.0]) is None
    assert m.convert(["joint1", "joint1"], [0.1, 0.1], [1.0, 1.0]) is None
    assert m.convert(["joint1", "joint2"], [0.1], [1.0, 2.0]) is None
    assert m.convert(["joint1", "joint2"], [0.1, math.nan], [1.0, 2.0]) is None
    assert m.convert(["joint1", "joint2"], [0.1, 0.2], [math.inf, 2.0]) is None
    assert m.convert(["joint1", "joint2"], [0.1, 2e3], [1.0, 2.0]) is None
    assert m.convert(["joint1", "joint2"], [0.1, 0.2], [1.0, 2.0], -1, 0) is None
    assert m.convert(["joint1", "joint2"], [0.1, 0.2], [1.0, 2.0], 1, 1_000_000_000) is None
    assert m.counters.accepted == 2
    assert m.counters.rejected_total == 8
    assert set(m.counters.rejected) == {
        "missing or duplicate joint names",
        "position/velocity length differs from name length",
        "non-finite position or velocity",
        "implausible position or velocity",
        "malformed stamp",
    }


def test_run_tags_round_trip_and_refuse_what_is_not_one() -> None:
    tag = RunTag(3, 1_797_353_043_880_009_960, "0123456789ab")
    assert RunTag.parse(tag.label()) == tag
    assert RunTag.parse("run=1 t0=0 plan=none") == RunTag(1, 0, "none")
    assert RunTag.parse("run=2 t0=5 plan=hold") == RunTag(2, 5, HOLD_PLAN)
    for label in ("", "base_link", "run=1 t0=-5 plan=none", "run=1 t0=0 plan=xyz",
                  "run=1 t0=0 plan=none trailing", "run=1e3 t0=0 plan=none"):
        assert RunTag.parse(label) is None, label


def ns(t: float) -> int:
    return round(t * 1e9)


def test_control_core_after_the_path_ends_is_contour_sims_controller(config) -> None:
    """Fed contour-sim's states, the node's core (planner table, anchor, reference lookup,
    the integration over the measured interval) commands contour-sim's torques, also for
    0.5 s after the path's end, where the arm must come to rest on the final point."""
    from dataclasses import replace

    sim = replace(config.simulation, duration_s=3.5)
    run = run_one(config, "raw", config.controller.type, sim).result
    trajectory = trajectory_for(config, "raw")
    enc = encode(sample_trajectory(trajectory, sim.control_period_s))
    core = ControlCore(config.controller, config.control_model, config.arm.params,
                       sim.control_period_s)
    core.set_reference(decode(enc.labels, enc.sizes, enc.data))
    limit = config.torque_limit_nm
    checked_after_end = 0
    for k, t in enumerate(run.t):
        out = core.step(ns(t), tuple(run.q[k]), tuple(run.dq[k]))
        if all(abs(run.torque[k, j]) < limit[j] for j in (0, 1)):  # logged torque unsaturated
            assert out.tau == pytest.approx(tuple(run.torque[k]), rel=1e-12, abs=1e-12), t
            checked_after_end += t > trajectory.duration_s
    assert checked_after_end >= 400
    # settling on the end point (holding the moving last row instead left 1.9 mm for good)
    assert abs(out.contour[0]) < 1e-5


@pytest.mark.parametrize("rate_hz", [500.0, 250.0])
def test_control_core_integrates_over_the_measured_interval(config, rate_hz: float) -> None:
    """States every 2 ms (or 4) to a core whose nominal rate is 1 kHz: its commands are
    contour-sim's at that period (K-hat integrates at its real speed, not half of it)."""
    from dataclasses import replace

    period = 1.0 / rate_hz
    sim = replace(config.simulation, duration_s=2.0, control_period_s=period,
                  integration_step_s=period / 10, log_period_s=period)
    run = run_one(config, "raw", "antsmc", sim).result
    enc = encode(sample_trajectory(trajectory_for(config, "raw"), 0.001))
    core = ControlCore(replace(config.controller, type="antsmc"), config.control_model,
                       config.arm.params, period_s=0.001)
    core.set_reference(decode(enc.labels, enc.sizes, enc.data))
    limit = config.torque_limit_nm
    compared = 0
    for k, t in enumerate(run.t):
        out = core.step(ns(t), tuple(run.q[k]), tuple(run.dq[k]))
        assert out.adaptive == pytest.approx(tuple(run.adaptive_estimate[k]), rel=1e-9,
                                             abs=1e-12), t
        if all(abs(run.torque[k, j]) < limit[j] for j in (0, 1)):
            assert out.tau == pytest.approx(tuple(run.torque[k]), rel=1e-9, abs=1e-9), t
            compared += 1
    assert compared > 0.5 * len(run.t) and core.counters.dt_clamped == 0


def test_control_core_waits_for_reference_and_anchors_time(config, table) -> None:
    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    assert core.step(ns(5.0), (0.3, 0.3), (0.0, 0.0)) is None
    core.set_reference(decoded)
    out = core.step(ns(5.0), (0.3, 0.3), (0.0, 0.0))
    assert out is not None and out.t_ref == 0.0 and out.step == 1
    again = core.step(ns(5.0), (0.3, 0.3), (0.0, 0.0))
    assert again is out and core.counters.repeated_states == 1
    nxt = core.step(ns(5.001), (0.3, 0.3), (0.0, 0.0))
    assert nxt.t_ref == pytest.approx(0.001) and nxt.step == 2
    assert nxt.time_values == (pytest.approx(5.001), 2.0)


def _moved(core: ControlCore, decoded, steps: int = 1000, run=None) -> None:
    for k in range(steps):
        core.step(ns(k * 0.001), (0.3 + 0.0005 * k, 0.3), (0.5, 0.0), run)


def test_a_stale_state_is_dropped_and_the_reference_stays_on_time(config, table) -> None:
    """The fuzz's case: a state stamped 0.5 s, injected at t = 1 s, used to re-anchor the
    reference (0.5 s behind for good); negative or overflowing stamps never reach the core
    (the mapper refuses them). Now it is dropped, counted, and the next state is on time."""
    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    _moved(core, decoded)
    state = core.controller.state
    assert core.step(ns(0.5), (0.3, 0.3), (0.0, 0.0)) is None
    assert core.counters.stale_states == 1 and core.controller.state == state
    out = core.step(ns(1.0), (0.8, 0.3), (0.5, 0.0))
    assert out.t_ref == pytest.approx(1.0)


def test_a_new_run_of_the_bridge_restarts_the_controller(config, table) -> None:
    """Only the bridge's explicit signal restarts: a new run number (its t0 the new time
    origin). The states of a plan the core has not received give no torque."""
    _, decoded = table
    plan = decoded.plan_id
    fresh = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    fresh.set_reference(decoded)
    first = fresh.step(ns(7.0), (0.3, 0.3), (0.0, 0.0), RunTag(1, ns(7.0), plan))
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    _moved(core, decoded, run=RunTag(1, 0, plan))
    assert core.controller.state != fresh.controller.state
    restarted = core.step(ns(7.0), (0.3, 0.3), (0.0, 0.0), RunTag(2, ns(7.0), plan))
    assert core.counters.runs == 2 and restarted.t_ref == 0.0 and restarted.step == 1
    assert restarted.tau == first.tau and restarted.adaptive == first.adaptive
    assert core.step(ns(7.1), (0.3, 0.3), (0.0, 0.0), RunTag(3, ns(7.1), "0" * 12)) is None
    assert core.step(ns(7.2), (0.3, 0.3), (0.0, 0.0), RunTag(4, ns(7.2), "none")) is None
    assert core.counters.reasons == {"reference of the bridge's run not received": 1,
                                     "no reference": 1}


@pytest.mark.parametrize("failure", [OverflowError("math range error"), math.inf])
def test_a_failing_law_gives_zero_torque_not_an_exception(config, table, failure,
                                                          monkeypatch) -> None:
    """The inputs the fuzz found overflowing the law are refused before it now (bounds of
    the schema, the table and the states); if a law still raised (plain Python: x**p
    overflows) or gave a non-finite torque, the node answers zero torque, counts it, still
    reports the contour error and integrates nothing over the next interval."""
    from contour_control.nodes import control_core

    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    step = control_core.table_step
    integrated: list[bool] = []

    def second_fails(g, z, arm, table, row, t, q1, q2, w1, w2, integrate, dz1, dz2, dt):
        args = (g, z, arm, table, row, t, q1, q2, w1, w2, integrate, dz1, dz2, dt)
        integrated.append(integrate)
        if len(integrated) == 2:
            if isinstance(failure, Exception):
                raise failure
            return (failure, *step(*args)[1:])
        return step(*args)

    monkeypatch.setattr(control_core, "table_step", second_fails)
    core.step(0, (0.3, 0.3), (0.0, 0.0))
    out = core.step(ns(0.001), (0.3, 0.3), (0.0, 0.0))
    assert out.tau == (0.0, 0.0)
    assert core.counters.law_failures + core.counters.non_finite_torque == 1
    assert all(math.isfinite(v) for v in out.contour) and out.contour[0] != 0.0
    core.step(ns(0.002), (0.3, 0.3), (0.0, 0.0))
    # the step before the failure left a rate to integrate; the failed one leaves none
    assert integrated == [False, True, False]


def test_control_core_matches_the_controller_and_keeps_state_on_new_gains(config, table
                                                                         ) -> None:
    samples, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    ctrl = make_controller(config.controller, config.control_model)
    for k in range(5):
        q, dq = (0.3 + 0.01 * k, 0.3), (0.1, 0.0)
        out = core.step(ns(k * 0.001), q, dq)
        assert out.tau == ctrl.step(k * 0.001, q, dq, as_row(samples[k]), 0.001)
    state = core.controller.state
    core.set_gains(config.controller)
    assert core.controller.state == state and core.counters.gain_updates == 1


def _bridge(overrides: dict | None = None) -> Bridge:
    cfg = load_bridge_file(SIM_1KHZ)
    from dataclasses import replace

    cfg = replace(cfg, mode="lockstep", **(overrides or {}))
    backend = make_backend(cfg)
    backend.open()
    return Bridge(backend, SafetyLayer(cfg.safety, cfg.arm))


def test_lockstep_sequencer_steps_per_command_resends_and_trips() -> None:
    seq = LockstepSequencer(_bridge(), timeout_s=0.01, runs=Runs())
    first = seq.start(now_s=0.0)
    assert first.t == 0.0 and seq.runs.tag == RunTag(1, 0, "none")
    nxt = seq.on_command(0.001, (1.0, 0.5))
    assert nxt is not None and nxt.t == pytest.approx(0.001)
    assert seq.on_command(0.002, (math.nan, 0.0)) is None  # rejected: no step
    assert seq.on_tick(0.003) == (None, False)
    sample, resent = seq.on_tick(0.0075)
    assert resent and sample is seq.sample
    sample, _ = seq.on_tick(0.015)  # 14 ms without an answer, ticks 7.5 ms apart
    assert seq.tripped and seq.counters.watchdog_trips == 1
    assert seq.bridge.last_applied == (0.0, 0.0)
    assert not seq.bridge.backend.enabled
    assert seq.on_command(0.07, (1.0, 1.0)) is None


def test_lockstep_ticks_at_the_loop_rate_only_while_pacing_or_tripped() -> None:
    """Unpaced, a lockstep bridge's ticks only watch the silence: 1/20 of the timeout apart
    (a tick every period cost the bridge 12-34 % of a vCPU), so the trip comes within 1.05
    timeouts; paced, a held state is released by a tick, and tripped, the plant advances on
    the wall clock: one tick per period."""
    period = 0.001
    unpaced = LockstepSequencer(_bridge(), timeout_s=1.0, runs=Runs())
    unpaced.start(0.0)
    assert unpaced.tick_period_s(period) == pytest.approx(0.05)
    unpaced.on_command(0.001, (0.0, 0.0))
    ticks = [0.05 * k for k in range(1, 22)]
    for now in ticks:  # silent from 0.001 s, watched every 0.05 s
        unpaced.on_tick(now)
        if unpaced.tripped:
            break
    assert unpaced.tripped and 1.0 < now - 0.001 <= 1.05
    assert unpaced.tick_period_s(period) == period
    assert LockstepSequencer(_bridge(), timeout_s=0.01, runs=Runs()).tick_period_s(
        period) == period  # a short timeout: ticks no faster than the loop
    paced = LockstepSequencer(_bridge(), timeout_s=1.0, runs=Runs(), real_time_factor=1.0)
    assert paced.tick_period_s(period) == period


def _lockstep_with_reference(table, limits: bool = True, **kw) -> LockstepSequencer:
    """A lockstep sequencer on the 1 kHz file's rig, following ``table``; without
    ``limits`` the safety layer lets the arm go anywhere (for tests of the sequencing)."""
    from dataclasses import replace

    runs = Runs()
    runs.receive(table)
    bridge = _bridge()
    if not limits:
        bridge.safety.config = replace(
            bridge.safety.config, following_error_rad=(100.0, 100.0), contour_error_m=10.0,
            position_min_rad=(-100.0, -100.0), position_max_rad=(100.0, 100.0))
    seq = LockstepSequencer(bridge, timeout_s=1.0, runs=runs, **kw)
    seq.start(now_s=0.0)
    return seq


def test_lockstep_runs_at_the_pace_asked_and_pauses_at_the_end(table) -> None:
    """real_time_factor 1: state k + 1 is published no earlier than its simulated time
    (held, then given by a tick); at_end pause: hold_s after the reference, nothing more."""
    _, decoded = table
    seq = _lockstep_with_reference(decoded, limits=False, real_time_factor=1.0,
                                   at_end="pause", hold_s=0.1)
    assert seq.runs.tag.plan == decoded.plan_id
    assert seq.on_command(0.0, (0.0, 0.0)) is None  # state 1 is due at wall 0.001
    assert seq.on_tick(0.0005) == (None, False)
    sample, _ = seq.on_tick(0.001)
    assert sample is seq.sample and sample.t == pytest.approx(0.001)
    for k in range(2, 4000):  # a command every simulated ms, ticks between them
        if seq.paused:
            break
        seq.on_command(k * 0.001 - 0.0005, (0.0, 0.0))
        seq.on_tick(k * 0.001)
    assert seq.paused and seq.counters.steps == round((decoded.duration_s + 0.1) / 0.001)
    assert seq.on_command(9.0, (0.0, 0.0)) is None and seq.on_tick(9.0) == (None, False)
    assert seq.bridge.fault is None  # paused, not tripped


def test_each_lockstep_activation_starts_the_scenario_from_its_initial_state(table) -> None:
    """deactivate + activate in lockstep: the next run is the configured scenario again
    (initial state, time 0), not a run from wherever the arm was left."""
    _, decoded = table
    seq = _lockstep_with_reference(decoded, limits=False)
    start = seq.sample
    for _ in range(500):
        seq.on_command(0.0, (5.0, -2.0))
    assert seq.sample.t == pytest.approx(0.5) and seq.sample.position_rad != start.position_rad
    seq.bridge.backend.disable()  # deactivate
    again = LockstepSequencer(seq.bridge, timeout_s=1.0, runs=seq.runs)
    sample = again.start(now_s=10.0)
    assert sample.t == 0.0 and sample.position_rad == start.position_rad
    assert seq.runs.tag == RunTag(2, 0, decoded.plan_id)


def test_lockstep_repeat_restarts_the_arm_as_a_new_run(table) -> None:
    _, decoded = table
    seq = _lockstep_with_reference(decoded, limits=False, at_end="repeat", hold_s=0.0)
    start = seq.sample
    for _ in range(4000):
        if seq.runs.number > 1:
            break
        seq.on_command(0.0, (1.0, 1.0))
    assert seq.runs.tag == RunTag(2, 0, decoded.plan_id)
    assert seq.sample.t == 0.0 and seq.sample.position_rad == start.position_rad


def _free_run() -> tuple:
    """The 1 kHz file's simulated rig in free run on a fake clock: (bridge config, the clock
    as a one-element list [s], the bridge, its free-run sequencer)."""
    from dataclasses import replace

    cfg = replace(load_bridge_file(SIM_1KHZ), mode="free_run")
    now = [0.0]
    backend = make_backend(cfg, clock=lambda: now[0])
    backend.open()
    bridge = Bridge(backend, SafetyLayer(cfg.safety, cfg.arm))
    return cfg, now, bridge, FreeRunSequencer(bridge, Runs(),
                                              clock_ns=lambda: round(now[0] * 1e9))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_free_run_watchdog_trips_within_the_timeout_plus_the_longest_tick_gap(seed
                                                                                 ) -> None:
    """Free run on a clock whose ticks come late (0.5 to 4 periods apart): the trip comes
    after the timeout, and within it plus the longest gap between ticks (the figure the
    bridge reports as max_tick_gap_s); the tick that finds it applies zero torque."""

    rng = np.random.default_rng(seed)
    cfg, now, bridge, seq = _free_run()
    backend = bridge.backend
    seq.start(0.0)
    timeout, period = cfg.safety.command_timeout_s, cfg.period_s
    t_last_command, max_gap, t_trip = 0.0, 0.0, None
    while now[0] < 1.0 and t_trip is None:
        gap = period * rng.uniform(0.5, 4.0)
        now[0] += gap
        max_gap = max(max_gap, gap)
        if now[0] < 0.3:
            seq.on_command(now[0] - 0.2 * gap, (1.0, 0.5))
            t_last_command = now[0] - 0.2 * gap
        seq.on_tick(now[0])
        if bridge.fault is not None:
            t_trip = now[0]
            assert bridge.last_applied == (0.0, 0.0) and not backend.enabled
    assert t_trip is not None and bridge.fault.startswith("watchdog: no command for ")
    assert timeout < t_trip - t_last_command <= timeout + max_gap


def test_a_free_run_bridge_without_its_reference_yet_has_the_arm_held_where_it_started(
        config, table) -> None:
    """DDS discovery can hand the bridge the planner's table seconds after activation (3.5 s
    seen by hand) while the controller has it. In free run the plant does not wait: the run
    without a table is a hold (plan ``hold``), and the controller holds the arm at the
    position the run started from, as a ros2_control controller holds on activation. Before,
    it sent nothing and the arm fell under gravity at zero torque; when the table came, the
    new run started from the fallen arm and tripped the following-error bound."""

    _, decoded = table
    cfg, now, bridge, seq = _free_run()
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)  # the controller has the plan, the bridge not yet
    start = seq.start(0.0).position_rad
    assert seq.runs.tag.plan == HOLD_PLAN
    drift = 0.0
    for k in range(1, 4000):
        now[0] = k * cfg.period_s
        if k == 1000 and seq.runs.receive(decoded):  # the table reaches the bridge at 1 s
            seq.new_reference(now[0])
        sample = seq.on_tick(now[0])
        if k < 1000:
            drift = max(drift, *np.abs(np.subtract(sample.position_rad, start)))
        out = core.step(seq.stamp_ns, sample.position_rad, sample.velocity_rad_s,
                        seq.runs.tag)
        if out is not None:
            seq.on_command(now[0], out.tau)
    assert drift < 2e-3  # held (the fall at zero torque exceeds 0.5 rad in 1 s)
    assert bridge.fault is None and seq.runs.tag.plan == decoded.plan_id
    # the path followed from the held start: at its end the arm is where the plan ends
    end = decoded.sample(decoded.duration_s)
    assert sample.position_rad == pytest.approx((end.q1, end.q2), abs=5e-3)


def test_the_position_limits_hold_before_the_controller_has_spoken() -> None:
    """Free run before the first command (the watchdog not started: DDS discovery may take
    seconds): zero torque, and the arm falls under gravity. The position limits still apply:
    the first state outside them latches the fault and disables the backend (before, only a
    command's cycle checked them, so the arm fell through them)."""
    from dataclasses import replace

    cfg, now, bridge, seq = _free_run()
    start = seq.start(0.0).position_rad
    low, high = (start[0] - 0.2, start[1] - 0.2), (start[0] + 0.2, start[1] + 0.2)
    bridge.safety.config = replace(bridge.safety.config, position_min_rad=low,
                                   position_max_rad=high)
    for k in range(1, 2000):
        now[0] = k * cfg.period_s
        sample = seq.on_tick(now[0])
        if bridge.fault is not None:
            break
    beyond = [i for i in range(2) if not low[i] <= sample.position_rad[i] <= high[i]]
    assert beyond and bridge.fault.startswith(f"position limit: joint {beyond[0] + 1} at")
    assert bridge.safety.counters.position_limit_trips == 1
    assert not bridge.backend.enabled and bridge.last_applied == (0.0, 0.0)
    assert not seq.commanded  # no controller ever spoke


def test_a_stall_of_the_bridge_itself_is_not_the_controllers_silence() -> None:
    """The bridge's process stalls for 0.3 s (six command timeouts; 0.34 s was seen by hand
    while it decoded a late reference table) while the controller keeps sending: the first
    tick after the stall comes before the waiting command is read. That tick must not trip
    (before, it did: "watchdog: no command for 0.34 s"); the next one does if the controller
    really is silent."""

    def free_run(command_after_stall: bool) -> tuple[Bridge, FreeRunSequencer]:
        cfg, now, bridge, seq = _free_run()
        seq.start(0.0)
        for k in range(1, 100):
            now[0] = k * cfg.period_s
            seq.on_tick(now[0])
            seq.on_command(now[0], (1.0, 0.5))
        now[0] += 6 * cfg.safety.command_timeout_s  # the bridge did not run
        seq.on_tick(now[0])  # the tick is served before the command that waited
        assert bridge.fault is None, bridge.fault
        if command_after_stall:
            seq.on_command(now[0], (1.0, 0.5))
        now[0] += cfg.period_s
        seq.on_tick(now[0])
        return bridge, seq

    bridge, _ = free_run(command_after_stall=True)
    assert bridge.fault is None and bridge.safety.counters.own_stalls == 1
    bridge, _ = free_run(command_after_stall=False)
    assert bridge.fault is not None and bridge.fault.startswith("watchdog: no command for")

    seq = LockstepSequencer(_bridge(), timeout_s=0.05, runs=Runs())
    seq.start(0.0)
    seq.on_command(0.001, (0.0, 0.0))  # commanded, step 1 offered at 0.001 s
    seq.on_tick(0.002)
    seq.on_tick(0.5)  # the first tick after the bridge's own stall
    assert not seq.tripped and seq.counters.own_stalls == 1
    seq.on_tick(0.501)  # still no command: the controller's silence
    assert seq.tripped and seq.bridge.fault.startswith("watchdog: no command for")


def test_a_bridge_ticking_ever_slower_than_the_timeout_still_trips() -> None:
    """The own-stall rule forgives one stall, not a series: with every tick more than a
    command timeout after the last and the controller silent, the second tick trips (before,
    each tick counted as the bridge's own stall and the watchdog never fired)."""
    cfg, now, bridge, seq = _free_run()
    seq.start(0.0)
    seq.on_command(0.0, (1.0, 0.5))
    gap = 1.2 * cfg.safety.command_timeout_s
    for k in range(1, 10):
        now[0] = k * gap
        seq.on_tick(now[0])
        if bridge.fault is not None:
            break
    assert k == 2 and bridge.fault.startswith("watchdog: no command for")
    assert bridge.safety.counters.own_stalls == 1

    lockstep = LockstepSequencer(_bridge(), timeout_s=0.05, runs=Runs())
    lockstep.start(0.0)
    lockstep.on_command(0.0, (0.0, 0.0))
    for k in range(1, 10):
        lockstep.on_tick(k * 0.06)
        if lockstep.tripped:
            break
    assert k == 2 and lockstep.counters.own_stalls == 1
    assert lockstep.bridge.safety.counters.own_stalls == 1  # /diagnostics safety.own_stalls


def test_the_bridge_trips_on_the_first_state_beyond_the_following_bound(table) -> None:
    """Defence in depth: the bridge checks each state against the run's reference itself.
    An arm held far off the path: the first state beyond safety.following_error_rad trips
    it, and the torque applied after that state is zero, with the figure in the fault."""
    from dataclasses import replace

    _, decoded = table
    seq = _lockstep_with_reference(decoded)
    safety = seq.bridge.safety
    safety.config = replace(safety.config, following_error_rad=(0.7, 1.5))  # start: 0.64
    bound = 0.7
    seq.on_command(0.0, (0.0, 0.0))
    for _ in range(2000):
        ref = seq.runs.reference(seq.stamp_ns)
        error = abs(ref[Q1] - seq.sample.position_rad[0])
        seq.on_command(0.0, (-80.0, 0.0))  # drives joint 1 away from the path
        if seq.tripped:
            break
        assert error <= bound
    assert error > bound
    assert seq.bridge.last_applied == (0.0, 0.0) and not seq.bridge.backend.enabled
    assert seq.bridge.fault.startswith("following error: joint 1")
    assert f"(bound {bound})" in seq.bridge.fault


def test_a_lockstep_state_is_checked_once_when_offered_before_its_answer(table) -> None:
    """The node checks each state just after publishing it (check_offered): a state beyond
    the following bound trips there, before its answer comes, and no state is checked
    twice (the answer's apply does not check it again)."""
    from dataclasses import replace

    _, decoded = table
    seq = _lockstep_with_reference(decoded)
    safety = seq.bridge.safety
    safety.config = replace(safety.config, following_error_rad=(0.7, 1.5))  # start: 0.64
    checked: list[float] = []
    check_state = safety.check_state
    safety.check_state = lambda sample, ref: checked.append(sample.t) or check_state(sample,
                                                                                     ref)
    seq.check_offered()
    seq.on_command(0.0, (0.0, 0.0))
    for _ in range(2000):
        assert not seq.tripped  # the state answered was checked when it was offered
        seq.check_offered()
        if seq.tripped:
            break
        seq.on_command(0.0, (-80.0, 0.0))  # drives joint 1 away from the path
    assert seq.bridge.fault.startswith("following error: joint 1")
    assert not seq.bridge.backend.enabled and seq.bridge.last_applied == (0.0, 0.0)
    assert checked == sorted(set(checked)) and len(checked) == seq.counters.steps + 1
    assert seq.on_command(0.0, (-80.0, 0.0)) is None  # its answer finds the bridge tripped


def test_control_loop_runs_to_deadlines_with_a_fake_clock(config, table) -> None:
    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    now = [100.0]

    def clock() -> float:
        return now[0]

    def sleep(dt: float) -> None:
        now[0] += dt

    loop = ControlLoop(_bridge(), core, 0.001, decimation=10, clock=clock, sleep=sleep)
    loop.open()
    loop.run(max_cycles=200)
    assert loop.stats.cycles == 200 and loop.stats.overruns == 0
    assert core.counters.steps == 200
    assert len(loop.monitor) == 20
    assert not loop.bridge.backend.enabled  # ended with zero torque, disabled


@pytest.mark.parametrize("at_end", ["pause", "repeat"])
def test_the_composed_loop_ends_or_repeats_its_run_as_the_bridge_does(config, table, at_end
                                                                     ) -> None:
    """at_end pause: the loop ends at the first sample at the end stamp, zero torque,
    disabled; repeat: the arm is back at its initial state and time 0 and the controller
    starts a new run, stepping exactly as in the first one."""
    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    now = [0.0]

    def sleep(dt: float) -> None:
        now[0] += dt

    end_ns = round(0.2 * 1e9)
    loop = ControlLoop(_bridge(), core, 0.001, decimation=1, at_end=at_end, end_ns=end_ns,
                       clock=lambda: now[0], sleep=sleep)
    loop.monitor = deque(maxlen=10_000)
    loop.open()
    loop.run(max_cycles=450)
    samples = [s for s, _ in loop.monitor]
    if at_end == "pause":
        assert loop.completed and loop.stats.cycles == 200 and loop.runs == 1
        assert round(samples[-1].t * 1e9) == end_ns - 1_000_000
    else:
        assert not loop.completed and loop.stats.cycles == 450 and loop.runs == 3
        assert core.counters.runs == 2 and core.counters.stale_states == 0
        first, second = samples[:200], samples[200:400]
        assert [s.t for s in second] == [s.t for s in first]
        assert [s.position_rad for s in second] == [s.position_rad for s in first]
    assert not loop.bridge.backend.enabled


def test_nodes_helpers_do_not_import_rclpy() -> None:
    import subprocess

    code = (
        "import sys\n"
        "import contour_control.nodes.reference_table, contour_control.nodes.joint_input\n"
        "import contour_control.nodes.control_core, contour_control.nodes.param_files\n"
        "import contour_control.nodes.bridge_core, contour_control.nodes.loop\n"
        "assert 'rclpy' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_command_tags_name_the_answered_state() -> None:
    from contour_control.nodes.joint_input import answered_stamp_ns, stamp_ns, stamp_tag

    ns = stamp_ns(3, 250_000_000)
    assert ns == 3_250_000_000
    assert answered_stamp_ns(["joint1,joint2", stamp_tag(ns)]) == ns
    assert answered_stamp_ns([stamp_tag(ns), "joint1,joint2"]) == ns  # in any dim
    assert answered_stamp_ns(["joint1,joint2"]) is None  # untagged (ros2_control style)
    assert answered_stamp_ns(["joint1,joint2", "stamp_ns=soon"]) is None


def test_answer_tags_give_what_parsing_gives_with_an_answer_expected() -> None:
    from contour_control.nodes.joint_input import AnswerTags, answered_stamp_ns, stamp_tag

    tags = AnswerTags()
    cases = [["joint1,joint2", stamp_tag(5_000_000)],  # the expected answer
             ["joint1,joint2", stamp_tag(4_000_000)],  # a late answer
             [stamp_tag(5_000_000), "joint1,joint2"],  # the tag in another dim
             ["joint1,joint2"], ["joint1,joint2", "stamp_ns=soon"], []]
    for expected in (None, 5_000_000, 4_000_000):
        if expected is not None:
            tags.expect(expected)
        assert [tags.answered_ns(d) for d in cases] == [answered_stamp_ns(d) for d in cases]
        assert [tags.answered_ns(d) for d in cases] == [5_000_000, 4_000_000, 5_000_000,
                                                        None, None, None]


def test_lockstep_sequencer_matches_tagged_answers_to_their_step() -> None:
    from contour_control.nodes.bridge_core import time_ns

    seq = LockstepSequencer(_bridge(), timeout_s=1.0, runs=Runs())
    s0 = seq.start(now_s=0.0)
    s1 = seq.on_command(0.001, (1.0, 0.5), time_ns(s0.t))  # the answer to step 0
    assert s1 is not None and seq.counters.steps == 1
    # a second answer to step 0 (to a resent state) arriving after the step: dropped
    assert seq.on_command(0.002, (1.0, 0.5), time_ns(s0.t)) is None
    assert seq.counters.stale_commands == 1 and seq.counters.steps == 1
    assert seq.bridge.fault is None
    s2 = seq.on_command(0.003, (0.0, 0.0), time_ns(s1.t))
    assert s2 is not None and s2.t == pytest.approx(0.002)
    assert seq.on_command(0.004, (0.0, 0.0)) is not None  # untagged: answers the current
    assert seq.counters.steps == 3


def test_control_core_answers_a_repeated_state_with_its_output_without_stepping(
        config, table) -> None:
    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    first = core.step(0, (0.3, 0.3), (0.0, 0.0))
    assert core.step(0, (0.3, 0.3), (0.0, 0.0)) is first  # a lockstep resend
    assert core.counters.steps == 1 and core.counters.repeated_states == 1
    nxt = core.step(ns(0.001), (0.3, 0.3), (0.0, 0.0))
    assert nxt is not first and nxt.step == 2 and core.counters.steps == 2
    core.set_reference(decoded)  # a new reference: nothing is a repeat
    again = core.step(0, (0.3, 0.3), (0.0, 0.0))
    assert again is not first and again.step == 1 and core.counters.repeated_states == 1


def test_control_loop_applies_requested_gains_in_the_loop(config, table) -> None:
    from dataclasses import replace

    _, decoded = table
    core = ControlCore(config.controller, config.control_model, config.arm.params, 0.001)
    core.set_reference(decoded)
    loop = ControlLoop(_bridge(), core, 0.001, decimation=1, clock=lambda: 0.0,
                       sleep=lambda dt: None)
    loop.open()
    new = replace(config.controller, antsmc=replace(config.controller.antsmc, xi=1000.0))
    loop.request_gains(new)
    assert core.config is config.controller  # not applied outside the loop
    loop.run(max_cycles=2)
    assert core.config is new and core.counters.gain_updates == 1
