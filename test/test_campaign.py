"""Robustness campaigns: the vectorised batch against the scalar core, sampling, divergence,
and the serial, process-pool and Dask routes (docs/campaign.md)."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
from support import ArcAroundBase

from contour_control.campaign import (
    STATUS_NAMES,
    ReferenceGrid,
    load_campaign,
    parse_campaign,
    run_campaign,
    simulate_batch,
)
from contour_control.campaign.batch import BatchResult
from contour_control.campaign.cli import EXAMPLE_CAMPAIGN, main, trajectories_for
from contour_control.campaign.progress import ProgressBar
from contour_control.campaign.report import drivers, paired_change, spearman
from contour_control.campaign.runner import CampaignResult
from contour_control.control import CONTROLLER_TYPES, make_controller
from contour_control.control.antsmc import ADAPTIVE_LAWS, SWITCHING_GAINS
from contour_control.control.cross_coupling import CCC_FORMS, CCC_SIGNS
from contour_control.control.smc_terms import SWITCHING_NORMS
from contour_control.metrics import compute_metrics
from contour_control.model.two_link import CORIOLIS_VARIANTS
from contour_control.params import Config, ConfigError, load_config
from contour_control.simulation import simulate

REL_TOL = 1e-9
"""Batch against single run: |batch - single| <= REL_TOL * max(1, |single|) (docs/campaign.md)."""

# The 1 kHz gain set (designed for a 1 ms zero-order-hold loop under a torque limit), with a
# short run so the whole file stays fast.
PARAMS_YAML = """
/**:
  ros__parameters:
    arm:
      masses_kg: [1.0, 1.0]
      link_lengths_m: [0.2, 0.2]
      com_distances_m: [0.1, 0.1]
      inertias_kgm2: [0.64, 0.16]
      gravity_mps2: 9.8
      joint_names: [joint1, joint2]
    loop: {rate_hz: 1000.0}
planner_node:
  ros__parameters:
    path: {x: [3.0, 1.0, 1.0, 3.0], y: [1.0, 3.0, 1.0, 1.0], unit_m: 0.1}
    planner: {profile: raw, elbow: 1, timing: duration, segment_durations_s: [0.1, 0.1, 0.1],
              start: abrupt, end: abrupt}
controller_node:
  ros__parameters:
    controller: {type: ccc_antsmc, model_coriolis: textbook, gain_scale_nm_per_unit: 1.0}
    pid: {kp: [1440.0, 272.0], ki: [5760.0, 1088.0], kd: [72.0, 13.6],
          integral_limit_rad_s: [1.0, 1.0]}
    surface: {c1: [5.0, 5.0], c2: [5.0, 5.0], eta: [0.5, 0.5], alpha: 3, beta: 5,
              singularity_threshold_rad: 0.01}
    switching: {upsilon: [180.0, 34.0], norm: elementwise}
    ntsmc: {uncertainty_bound_nm: 55.0}
    antsmc: {xi: 2000.0, adaptive_law: lyapunov, switching_gain: upsilon,
             estimate_limit_nm: [60.0, 20.0]}
    ccc: {kp: 5000.0, kd: 100.0, sign: negative_feedback, form: torque, force_limit_n: 20.0,
          reference_gain: 1.0, correction_limit_m: 0.005}
    model_error: {mass_scale: [1.0, 1.0], inertia_scale: [1.0, 1.0]}
bridge_node:
  ros__parameters:
    plant: {coriolis: textbook, torque_saturation: true, torque_limit_nm: [80.0, 20.0]}
    uncertainty: {scale: 1.0}
    fault: {onset_time_s: [0.1, 0.1], evolution_rate_per_s: [10.0, 10.0],
            magnitude_scale: [1.0, 0.0]}
    backend:
      sim: {substeps: 10, initial_position_rad: [0.3, 0.3], initial_velocity_rad_s: [0.0, 0.0]}
    safety: {torque_limit_nm: [80.0, 20.0]}
contour_sim:
  ros__parameters:
    simulation: {mode: sampled, duration_s: 0.25, log_period_s: 1.0e-3, command_delay_s: 0.0}
    metrics: {transient_cut_s: 0.1}
"""

SPEC = {
    "seed": 11,
    "fault": {
        "onset_time_s": {"uniform": [0.05, 0.15]},
        "evolution_rate_per_s": {"uniform": [5.0, 50.0]},
        "magnitude_scale": [{"uniform": [0.5, 1.5]}, {"choice": [0.0, 0.2]}],
    },
    "uncertainty_scale": {"uniform": [0.5, 1.5]},
    "model_error": {
        "mass_scale": [{"uniform": [0.8, 1.2]}, {"uniform": [0.8, 1.2]}],
        "inertia_scale": {"uniform": [0.8, 1.2]},
    },
    "initial_state": {
        "q_rad": [{"uniform": [0.25, 0.35]}, {"uniform": [0.25, 0.35]}],
        "dq_rad_s": [{"uniform": [-0.1, 0.1]}, 0.0],
    },
}


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Config:
    path = tmp_path_factory.mktemp("campaign") / "params.yaml"
    path.write_text(PARAMS_YAML)
    return load_config(path)


def with_sim(config: Config, **changes: object) -> Config:
    return replace(config, simulation=replace(config.simulation, **changes))


def single_run(config: Config, scenarios, i: int, controller: str, trajectory, grid=None):
    cfg = scenarios.scenario(i).apply(config)
    ctrl = make_controller(cfg.controller, cfg.control_model, controller)
    result = simulate(cfg.build_plant(), ctrl, trajectory, cfg.simulation, grid)
    return result, compute_metrics(result, cfg.metrics.transient_cut_s)


def assert_close(batch: np.ndarray, single: np.ndarray, what: str) -> None:
    assert np.array_equal(np.isnan(batch), np.isnan(single)), what
    finite = ~np.isnan(single)
    err = np.abs(batch[finite] - single[finite]) / np.maximum(1.0, np.abs(single[finite]))
    worst = float(err.max()) if err.size else 0.0
    assert worst <= REL_TOL, f"{what}: relative difference {worst:.3g} > {REL_TOL}"


def assert_equals_single_runs(config: Config, scenarios, controller: str, trajectory,
                              require_completed: bool = True) -> int:
    """Every scenario of a recorded batch against its single run: outcome, message, every
    logged value up to the end or the trip, and (completed runs) every figure. Returns the
    number of completed runs."""
    grid = ReferenceGrid.build(trajectory, config)
    batch = simulate_batch(config, scenarios, controller, grid, record=True)
    if require_completed:
        assert batch.stable.any(), f"{controller}: no completed run to compare"
    for i in range(len(scenarios)):
        result, metrics = single_run(config, scenarios, i, controller, trajectory, grid.table)
        where = f"{controller} scenario {i} ({result.message})"
        assert bool(batch.stable[i]) == result.stable, where
        # the plain-Python route raises where compiled code carries a NaN to the next check:
        # its single run says "arithmetic failure", the batch "state became non-finite"
        assert batch.message(i) == result.message or "arithmetic failure" in result.message
        n = len(result.t)
        log = batch.log[i]
        assert np.isnan(log[n:, 0]).all()
        cols = {
            "t": result.t,
            "q1": result.q[:, 0],
            "q2": result.q[:, 1],
            "dq1": result.dq[:, 0],
            "dq2": result.dq[:, 1],
            "x": result.xy[:, 0],
            "y": result.xy[:, 1],
            "tau1": result.torque[:, 0],
            "tau2": result.torque[:, 1],
            "contour_error": result.contour_error,
            "khat1": result.adaptive_estimate[:, 0],
            "khat2": result.adaptive_estimate[:, 1],
        }
        for j, (name, single) in enumerate(cols.items()):
            assert_close(log[:n, j], single, f"{where} {name}")
        if not result.stable:
            continue
        figs = {
            "rms_contour_error_m": metrics.rms_contour_error_m,
            "steady_rms_contour_error_m": metrics.steady_rms_contour_error_m,
            "max_contour_error_m": metrics.max_contour_error_m,
            "steady_max_contour_error_m": metrics.steady_max_contour_error_m,
            "torque_variation": metrics.torque_variation,
        }
        for name, value in figs.items():
            assert_close(np.array([getattr(batch, name)[i]]), np.array([value]), name)
        for name in ("rms_joint_error_rad", "steady_rms_joint_error_rad", "peak_torque_nm"):
            assert_close(getattr(batch, name)[i], np.array(getattr(metrics, name)), name)
    return int(batch.stable.sum())


MODES = {
    "sampled": {},
    # 1.5 control periods: two commands in flight at once, the first acting mid-period
    "sampled_delayed": {"command_delay_s": 1.5e-3},
    "continuous": {
        "mode": "continuous",
        "integration_step_s": 2.0e-4,
        "duration_s": 0.16,
        "log_period_s": 1.0e-3,
    },
}
VARIANTS = {
    "model_coriolis": CORIOLIS_VARIANTS,
    "plant_coriolis": CORIOLIS_VARIANTS,
    "adaptive_law": ADAPTIVE_LAWS,
    "switching_gain": SWITCHING_GAINS,
    "switching_norm": SWITCHING_NORMS,
    "ccc_sign": CCC_SIGNS,
    "ccc_form": CCC_FORMS,
}
"""Every variant string of every choice the kernels branch on; with CONTROLLER_TYPES and
MODES, the whole matrix."""
CCC_VARIANTS = ("ccc_sign", "ccc_form")
"""The choices only the CCC layer reads (a joint controller alone never branches on them)."""


def variant_combinations(controller: str) -> list[dict[str, str]]:
    """The product of VARIANTS a controller type branches on: all of it for a ccc_ type, the
    first value of each CCC choice for a joint controller alone."""
    axes = {name: values if controller.startswith("ccc_") or name not in CCC_VARIANTS
            else values[:1] for name, values in VARIANTS.items()}
    return [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]


def with_variants(config: Config, variants: dict[str, str]) -> Config:
    """``config`` with the controller's and the plant's variant strings of ``variants``."""
    c = config.controller
    controller = replace(
        c, model_coriolis=variants["model_coriolis"],
        antsmc=replace(c.antsmc, adaptive_law=variants["adaptive_law"],
                       switching_gain=variants["switching_gain"]),
        switching=replace(c.switching, norm=variants["switching_norm"]),
        ccc=replace(c.ccc, sign=variants["ccc_sign"], form=variants["ccc_form"]))
    plant = replace(config.plant, coriolis=variants["plant_coriolis"])
    return replace(config, controller=controller, bridge=replace(config.bridge, plant=plant))


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("controller", CONTROLLER_TYPES)
def test_batch_equals_single_runs_for_every_variant(base: Config, mode: str,
                                                    controller: str) -> None:
    """The product of VARIANTS the controller type branches on (192 combinations with the
    CCC layer, 32 without) for every controller type and mode, two scenarios each on an arc:
    outcome, logs and figures of the batch equal the single runs'."""
    config = with_sim(base, **MODES[mode])
    scenarios = parse_campaign(SPEC, "test").sample(config, 2)
    trajectory = ArcAroundBase(config.arm.params)
    combinations = variant_combinations(controller)
    completed = 0
    for variants in combinations:
        completed += assert_equals_single_runs(with_variants(config, variants), scenarios,
                                               controller, trajectory, require_completed=False)
    assert completed >= len(combinations), \
        "most runs must complete for the comparison to mean something"


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("controller", ["pid", "ccc_ntsmc", "ccc_antsmc"])
def test_batch_of_n_equals_n_single_runs(base: Config, mode: str, controller: str) -> None:
    """On the planner's triangle (LINE references with corners), several scenarios at once."""
    from contour_control.campaign.cli import trajectories_for

    config = with_sim(base, **MODES[mode])
    scenarios = parse_campaign(SPEC, "test").sample(config, 4)
    trajectory = trajectories_for(config, "raw")["raw"]
    assert_equals_single_runs(config, scenarios, controller, trajectory)


def test_sampling_follows_ranges_and_seed(base: Config) -> None:
    spec = parse_campaign(SPEC, "test")
    s = spec.sample(base, 500)
    assert len(s) == 500
    on = s.onset_time_s
    assert np.all((on >= 0.05) & (on <= 0.15)) and np.array_equal(on[:, 0], on[:, 1])
    assert on[:, 0].std() > 0.02  # spread over the range, one draw for both joints
    assert np.all((s.evolution_rate_per_s >= 5.0) & (s.evolution_rate_per_s <= 50.0))
    m = s.magnitude_scale
    assert np.all((m[:, 0] >= 0.5) & (m[:, 0] <= 1.5))
    assert set(np.unique(m[:, 1])) == {0.0, 0.2}
    assert np.all((s.uncertainty_scale >= 0.5) & (s.uncertainty_scale <= 1.5))
    assert not np.array_equal(s.mass_scale[:, 0], s.mass_scale[:, 1])  # independent joints
    assert np.array_equal(s.inertia_scale[:, 0], s.inertia_scale[:, 1])
    assert np.all(s.initial_dq_rad_s[:, 1] == 0.0)
    # Same seed, same scenarios; another seed, others; unsampled keys keep the base values.
    again = parse_campaign(SPEC, "test").sample(base, 500)
    for k in ("onset_time_s", "magnitude_scale", "mass_scale", "initial_q_rad"):
        assert np.array_equal(getattr(s, k), getattr(again, k))
    other = spec.sample(base, 500, seed=12)
    assert not np.array_equal(s.onset_time_s, other.onset_time_s)
    plain = parse_campaign({"seed": 3}, "test").sample(base, 2)
    assert plain.scenario(1).fault == base.plant.fault
    assert plain.scenario(0).apply(base).simulation == base.simulation
    # Scenario i as scalar objects carries exactly the sampled numbers.
    sc = s.scenario(7)
    assert sc.fault.onset_time_s == (on[7, 0], on[7, 1])
    assert sc.model_error.mass_scale == tuple(s.mass_scale[7])


@pytest.mark.parametrize(
    ("section", "key"),
    [
        (
            {"fault": {"onset_time_s": {"uniform": [2.0, 1.0]}}},
            "campaign.fault.onset_time_s.uniform",
        ),
        (
            {"fault": {"evolution_rate_per_s": [1.0, {"uniform": [0.0, 1.0]}]}},
            "campaign.fault.evolution_rate_per_s[1].uniform[0]",
        ),
        ({"fault": {"magnitude_scale": [1.0, 2.0, 3.0]}}, "campaign.fault.magnitude_scale"),
        ({"uncertainty_scale": [0.5, 1.5]}, "campaign.uncertainty_scale"),
        ({"uncertainty_scale": {"choice": []}}, "campaign.uncertainty_scale.choice"),
        ({"uncertainty_scale": {"normal": [1.0, 0.1]}}, "campaign.uncertainty_scale"),
        (
            {"model_error": {"mass_scale": {"choice": [1.0, -1.0]}}},
            "campaign.model_error.mass_scale.choice[1]",
        ),
        ({"model_error": {"length_scale": 1.0}}, "campaign.model_error.length_scale"),
        ({"initial_state": {"q_rad": [0.3, True]}}, "campaign.initial_state.q_rad[1]"),
        ({"seed": -1}, "campaign.seed"),
        ({"scenarios": 0}, "campaign.scenarios"),
        ({"faults": {}}, "campaign.faults"),
    ],
)
def test_invalid_campaign_names_the_key(section: dict, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_campaign(section, "camp.yaml")
    assert info.value.key == key
    assert str(info.value).startswith(f"camp.yaml: {key}: ")


def test_example_campaign_is_valid(base: Config) -> None:
    spec = load_campaign(EXAMPLE_CAMPAIGN)
    assert len(spec.sample(base)) == spec.scenarios


@pytest.mark.parametrize("delay_s", [0.0, 1.5e-3])
def test_diverging_scenarios_are_masked_while_others_complete(base: Config, delay_s: float
                                                              ) -> None:
    """A 1000x fault (49 kN m against an 80 N m actuator) trips a bound; its neighbours in the
    same batch finish exactly as their single runs (also with delayed commands in flight
    when the batch drops the diverged ones)."""
    base = with_sim(base, command_delay_s=delay_s)
    spec = parse_campaign(
        {
            **SPEC,
            "fault": {"onset_time_s": 0.05, "magnitude_scale": [{"choice": [1.0, 1000.0]}, 0.0]},
        },
        "test",
    )
    scenarios = spec.sample(base, 6)
    big = scenarios.magnitude_scale[:, 0] == 1000.0
    assert big.any() and not big.all()
    trajectory = ArcAroundBase(base.arm.params)
    grid = ReferenceGrid.build(trajectory, base)
    batch = simulate_batch(base, scenarios, "ccc_antsmc", grid)
    assert np.array_equal(batch.stable, ~big)
    assert np.all(np.isnan(batch.rms_contour_error_m[big]))
    assert np.all(np.isfinite(batch.rms_contour_error_m[~big]))
    assert np.all(batch.trip_time_s[big] > 0.05)
    assert_equals_single_runs(base, scenarios, "ccc_antsmc", trajectory)


def test_paper_pid_gains_diverge_at_1ms(base: Config) -> None:
    """Kd dt / M22 = 650 x 0.001 / 0.17 = 3.8 > 2: every sampled run is reported unstable
    with its reason and time, as the single runs report them."""
    pid = replace(base.controller.pid, kp=(4500.0, 4500.0), ki=(150.0, 150.0), kd=(650.0, 650.0))
    bridge = replace(base.bridge, plant=replace(base.plant, torque_saturation=False),
                     safety=replace(base.bridge.safety, torque_limit_nm=(1e6, 1e6)))
    config = replace(base, controller=replace(base.controller, pid=pid), bridge=bridge)
    scenarios = parse_campaign(SPEC, "test").sample(config, 3)
    out = run_campaign(
        config, scenarios, {"arc": ArcAroundBase(config.arm.params)}, ["pid"], workers=1
    )
    r = out.results["arc", "pid"]
    assert not r.stable.any()
    assert all(STATUS_NAMES[s] in ("diverged", "speed_bound") for s in r.status)
    assert all(r.message(i).startswith("t = ") for i in range(3))
    for i in range(3):
        result, _ = single_run(config, scenarios, i, "pid", out.trajectories["arc"])
        assert not result.stable and result.message == r.message(i)


def _same(a: CampaignResult, b: CampaignResult) -> None:
    """Every per-scenario field of every (path, controller) result equal, bit for bit."""
    assert a.results.keys() == b.results.keys()
    for key in a.results:
        ra, rb = a.results[key], b.results[key]
        for f in fields(BatchResult):
            np.testing.assert_array_equal(getattr(ra, f.name), getattr(rb, f.name), f.name)


def test_process_pool_equals_serial(base: Config) -> None:
    scenarios = parse_campaign(SPEC, "test").sample(base, 7)
    trajs = {"arc": ArcAroundBase(base.arm.params)}
    ctrls = ["ntsmc", "ccc_antsmc"]
    serial = run_campaign(base, scenarios, trajs, ctrls, workers=1)
    pooled = run_campaign(base, scenarios, trajs, ctrls, workers=2, chunk_size=3)
    assert len(pooled.results["arc", "ntsmc"].index) == 7
    _same(serial, pooled)


def test_dask_local_cluster_equals_serial(base: Config) -> None:
    distributed = pytest.importorskip("distributed")
    scenarios = parse_campaign(SPEC, "test").sample(base, 5)
    trajs = {"arc": ArcAroundBase(base.arm.params)}
    serial = run_campaign(base, scenarios, trajs, ["ccc_antsmc"], workers=1)
    with (
        distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=2,
            processes=False,
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        done = []
        dasked = run_campaign(
            base, scenarios, trajs, ["ccc_antsmc"], dask=client, chunk_size=2, progress=done.append
        )
    assert sum(done) == 5
    _same(serial, dasked)


def test_progress_bar_quiet_when_short_and_drawn_when_long() -> None:
    import io

    quiet = io.StringIO()
    with ProgressBar(10, stream=quiet, delay_s=60.0) as bar:
        bar.advance(10)
    assert quiet.getvalue() == ""
    shown = io.StringIO()
    with ProgressBar(4, stream=shown, delay_s=0.0, interval_s=0.0) as bar:
        for _ in range(4):
            bar.advance(1)
    assert "4/4 runs" in shown.getvalue() and shown.getvalue().endswith("\n")


def test_cli_json_and_plots(
    base: Config, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(PARAMS_YAML)
    camp = tmp_path / "camp.yaml"
    camp.write_text(json.dumps({"campaign": {**SPEC, "scenarios": 3}}))
    code = main(
        [
            "--config",
            str(params),
            "--campaign",
            str(camp),
            "--controller",
            "pid,antsmc,ccc_antsmc",
            "--json",
            "--workers",
            "1",
            "--plots",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["scenarios"] == 3 and report["seed"] == 11
    rows = {r["controller"]: r for r in report["results"]}
    assert set(rows) == {"pid", "antsmc", "ccc_antsmc"}
    row = rows["ccc_antsmc"]
    assert row["path"] == "raw" and row["fraction_unstable"] == 0.0
    eps = row["rms_contour_error_m"]
    assert 0.0 < eps["median"] <= eps["p95"] <= eps["worst"]
    assert len(row["rms_joint_error_rad"]) == 2
    # the steady figures and the paired CCC change agree with the scalar core, run by run
    scenarios = load_campaign(camp).sample(base, 3)
    trajectory = trajectories_for(base, None)["raw"]
    steady = {
        c: np.array([single_run(base, scenarios, i, c, trajectory)[1].steady_rms_contour_error_m
                     for i in range(3)])
        for c in ("antsmc", "ccc_antsmc")
    }
    assert row["steady_rms_contour_error_m"]["worst"] == pytest.approx(
        steady["ccc_antsmc"].max(), rel=REL_TOL)
    (pair,) = report["ccc_paired"]
    assert (pair["controller"], pair["against"], pair["path"]) == ("ccc_antsmc", "antsmc", "raw")
    change = steady["ccc_antsmc"] / steady["antsmc"] - 1.0
    figures = pair["steady_rms_contour_error_m"]
    assert figures["scenarios"] == 3
    assert figures["median_change"] == pytest.approx(np.median(change), rel=1e-6)
    assert figures["share_better"] == pytest.approx(np.mean(change < 0))
    for name in ("campaign_distributions.png", "campaign_worst_raw.png", "campaign_ccc_change.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def _batch(steady_rms: list[float], steady_max: list[float], status: list[int]) -> BatchResult:
    n = len(status)
    nan = np.full(n, np.nan)
    return BatchResult(
        index=np.arange(n), rms_joint_error_rad=np.zeros((n, 2)), rms_contour_error_m=nan,
        steady_rms_joint_error_rad=np.zeros((n, 2)),
        steady_rms_contour_error_m=np.array(steady_rms), max_contour_error_m=nan,
        steady_max_contour_error_m=np.array(steady_max), peak_torque_nm=np.zeros((n, 2)),
        torque_variation=nan, status=np.array(status), trip_time_s=nan,
    )


def test_paired_change_compares_scenario_by_scenario_where_both_completed() -> None:
    ok, tripped = STATUS_NAMES.index("completed"), STATUS_NAMES.index("diverged")
    base = _batch([1.0, 2.0, 4.0, 1.0, 3.0], [2.0, 2.0, 2.0, 2.0, 2.0], [ok, ok, ok, ok, tripped])
    comp = _batch([0.5, 2.2, 3.0, 9.0, 0.1], [1.0, 3.0, 2.0, 1.0, 0.1], [ok, ok, ok, tripped, ok])
    pair = paired_change(base, comp)
    rms = pair["steady_rms_contour_error_m"]
    # scenarios 0-2 only: changes -50 %, +10 %, -25 %
    assert rms["scenarios"] == 3
    assert rms["share_better"] == pytest.approx(2 / 3)
    assert rms["median_change"] == pytest.approx(-0.25)
    assert rms["p5_change"] < rms["median_change"] < rms["p95_change"]
    assert rms["worst_change"] == pytest.approx(0.1)
    assert rms["share_halved"] == pytest.approx(1 / 3)  # -50 % counts as halved
    peak = pair["steady_max_contour_error_m"]
    assert peak["median_change"] == pytest.approx(0.0)
    assert peak["share_better"] == pytest.approx(1 / 3)
    nothing = paired_change(base, _batch([1.0] * 5, [1.0] * 5, [tripped] * 5))
    assert nothing["steady_rms_contour_error_m"]["scenarios"] == 0
    assert math.isnan(nothing["steady_rms_contour_error_m"]["share_better"])


def test_cli_bad_campaign_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(PARAMS_YAML)
    camp = tmp_path / "camp.yaml"
    camp.write_text("campaign:\n  uncertainty_scale: {uniform: [2.0, 1.0]}\n")
    assert main(["--config", str(params), "--campaign", str(camp), "--workers", "1"]) == 2
    assert "campaign.uncertainty_scale.uniform" in capsys.readouterr().err


def test_spearman_is_a_rank_correlation_with_averaged_ties() -> None:
    x = np.array([0.3, -1.0, 2.0, 5.0, 0.1])
    assert spearman(x, x**3) == pytest.approx(1.0)
    assert spearman(x, -np.exp(x)) == pytest.approx(-1.0)
    # ties: ranks of [1, 1, 2, 3] are [0.5, 0.5, 2, 3]
    a, b = np.array([1.0, 1.0, 2.0, 3.0]), np.array([4.0, 3.0, 2.0, 1.0])
    ra, rb = np.array([0.5, 0.5, 2.0, 3.0]), np.array([3.0, 2.0, 1.0, 0.0])
    assert spearman(a, b) == pytest.approx(np.corrcoef(ra, rb)[0, 1])
    assert math.isnan(spearman(np.ones(5), x))


def test_drivers_name_the_sampled_factor_that_sets_the_figure(base: Config) -> None:
    scenarios = parse_campaign(SPEC, "test").sample(base, 30)
    ok = STATUS_NAMES.index("completed")
    steady = scenarios.uncertainty_scale**2 + 1e-3
    result = _batch(list(steady), list(steady), [ok] * 30)
    found = drivers(result, scenarios)
    assert found[0] == {"factor": "uncertainty_scale", "spearman": pytest.approx(1.0)}
    names = {d["factor"] for d in found}
    assert "onset_time_s" in names  # one draw shared by both joints: one factor
    assert "initial_dq_rad_s[0]" in names and "initial_dq_rad_s[1]" not in names  # fixed 0
    assert all(abs(d["spearman"]) < 0.7 for d in found[1:])
