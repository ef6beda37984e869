"""Sim backend, safety layer and Bridge: exactness, realism, safe-state behaviour."""

from __future__ import annotations

import math

import pytest

from contour_control.model.two_link import gravity
from contour_control.reference import ReferenceSample, as_row
from hardware_bridge import Bridge, SafetyLayer, load_bridge_config, session
from hardware_bridge.backends.sim import SimBackend
from hardware_bridge.config import default_section

TWO_PI = 2.0 * math.pi


def config(**backend_overrides):
    """The example section with ``backend.<group>.<key>`` overrides (``sim__substeps=4``)."""
    sec = default_section()
    for key, value in backend_overrides.items():
        group, _, name = key.partition("__")
        if name:
            sec["backend"][group][name] = value
        elif group in sec["safety"]:
            sec["safety"][group] = value
        else:
            sec["backend"][group] = value
    return load_bridge_config(sec, "test")


def torque_sequence(k: int) -> tuple[float, float]:
    return 3.0 * math.sin(0.01 * k) + 1.0, 1.5 * math.cos(0.013 * k)


@pytest.mark.parametrize("substeps", [1, 4])
def test_sim_backend_reproduces_plant_rk4_bitwise(substeps):
    # Uncertainty on, fault starting inside the run: the whole eq (7) right-hand side.
    sec = default_section()
    sec["fault"]["onset_time_s"] = [0.05, 0.05]
    sec["backend"]["sim"]["substeps"] = substeps
    sec["backend"]["sim"]["initial_position_rad"] = [0.3, -0.4]
    cfg = load_bridge_config(sec, "test")
    plant = cfg.build_plant()
    backend = SimBackend(cfg)
    h = cfg.period_s / substeps
    x = (0.3, -0.4, 0.0, 0.0)
    with session(backend):
        s = backend.read_state()
        assert s.position_rad == (0.3, -0.4)
        for k in range(200):
            tau = torque_sequence(k)
            backend.write_torque(tau)
            for j in range(substeps):
                x = plant.rk4_step((k * substeps + j) * h, x, tau[0], tau[1], h)
            s = backend.read_state()
            assert s.position_rad == (x[0], x[1]), k  # bitwise, not approximately
            assert s.velocity_rad_s == (x[2], x[3]), k
            assert s.effort_nm == tau
            assert s.t == (k + 1) * cfg.period_s
    assert plant.fault is not None and x != (0.3, -0.4, 0.0, 0.0)


def test_explicit_advance_matches_lockstep():
    a, b = SimBackend(config()), SimBackend(config(mode="free_run"))
    for be in (a, b):
        be.open()
        be.enable()
    a.read_state()
    for _ in range(10):
        a.write_torque((1.0, 0.5))
        b.write_torque((1.0, 0.5))
        a.read_state()
        b.advance()
    assert a.rig.x == b.rig.x
    with pytest.raises(ValueError, match="whole number"):
        b.advance(0.0015)


def test_free_run_follows_injected_clock():
    now = [0.0]
    be = SimBackend(config(mode="free_run"), clock=lambda: now[0])
    be.open()
    be.enable()
    now[0] = 0.0105
    s = be.read_state()
    assert s.t == pytest.approx(0.010) and be.rig.cycle == 10


def test_encoder_quantisation_shows_in_the_states():
    gear = 5.0
    cfg = config(sim__quantize_encoder=True, drive__gear_ratio=[gear, gear],
                 sim__initial_position_rad=[0.123456, -0.654321])
    res = TWO_PI / (10000 * gear)
    with session(SimBackend(cfg)) as be:
        s = be.read_state()
        true_q = be.rig.x[0]
        assert s.position_rad[0] != true_q
        assert abs(s.position_rad[0] - true_q) < res
        steps = set()
        for _ in range(100):
            be.write_torque((0.0, 0.0))
            s = be.read_state()
            for i in range(2):
                n = s.position_rad[i] / res
                assert n == pytest.approx(round(n), abs=1e-6)
                m = s.velocity_rad_s[i] * cfg.period_s / res
                assert m == pytest.approx(round(m), abs=1e-6)
                steps.add(round(m))
        assert len(steps) > 1  # the arm moved: velocities in whole counts per cycle


def test_actuation_delay_and_saturation():
    cfg = config(sim__actuation_delay_cycles=1, sim__saturate_torque=True,
                 drive__max_torque_permille=[500, 500], torque_limit_nm=[5.0, 5.0])
    with session(SimBackend(cfg)) as be:
        be.read_state()
        be.write_torque((8.0, -1.0))
        assert be.read_state().effort_nm == (0.0, 0.0)  # one cycle late
        be.write_torque((8.0, -1.0))
        assert be.read_state().effort_nm == (5.0, -1.0)  # saturated at 500 per-mille of 10 Nm


def test_friction_opposes_motion():
    free = config(sim__initial_velocity_rad_s=[2.0, -2.0])
    rough = config(sim__initial_velocity_rad_s=[2.0, -2.0],
                   sim__friction_viscous_nm_s_per_rad=[0.5, 0.5],
                   sim__friction_coulomb_nm=[0.2, 0.2])
    out = []
    for cfg in (free, rough):
        with session(SimBackend(cfg)) as be:
            be.read_state()
            be.write_torque((0.0, 0.0))
            out.append(be.read_state().velocity_rad_s)
    assert out[1][0] < out[0][0] and out[1][1] > out[0][1]


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_session_leaves_actuators_disabled_with_zero_torque(exc):
    be = SimBackend(config())
    with pytest.raises(exc):
        with session(be):
            be.read_state()
            be.write_torque((4.0, 4.0))
            assert be.rig.command_nm == (4.0, 4.0)
            raise exc()
    assert not be.enabled and not be.rig.enabled and be.rig.command_nm == (0.0, 0.0)
    be2 = SimBackend(config())
    with pytest.raises(exc):
        with be2:
            be2.enable()
            be2.write_torque((4.0, 4.0))
            raise exc()
    assert not be2.enabled and be2.rig.command_nm == (0.0, 0.0)


def pd_gravity(arm, q, dq, target, kp=100.0, kd=10.0):
    g1, g2 = gravity(arm, q[0], q[1])
    return (kp * (target[0] - q[0]) - kd * dq[0] + g1,
            kp * (target[1] - q[1]) - kd * dq[1] + g2)


def make_bridge(cfg):
    return Bridge(SimBackend(cfg), SafetyLayer(cfg.safety, cfg.arm))


def test_pd_holds_set_point_through_the_bridge():
    sec = default_section()
    sec["uncertainty"]["scale"] = 0.0
    sec["backend"]["sim"]["initial_position_rad"] = [-1.0, 0.3]
    cfg = load_bridge_config(sec, "test")
    target = (-0.9, 0.45)
    with make_bridge(cfg) as br:
        br.start(0.0)
        for _ in range(1500):
            s = br.read()
            br.submit(s.t, pd_gravity(cfg.arm, s.position_rad, s.velocity_rad_s, target))
            br.apply(s.t)
        assert br.fault is None
        assert s.position_rad == pytest.approx(target, abs=1e-3)
        assert s.velocity_rad_s == pytest.approx((0.0, 0.0), abs=1e-2)


def run_hold(br, cycles, command=(1.0, 0.5), ref=None):
    out = []
    for _ in range(cycles):
        s = br.read()
        br.submit(s.t, command)
        out.append(br.apply(s.t, ref))
    return out


def test_watchdog_trips_within_timeout_plus_one_cycle():
    cfg = config(command_timeout_s=0.02)
    with make_bridge(cfg) as br:
        br.start(0.0)
        run_hold(br, 50)
        t_last = br.last_sample.t
        trip_t = None
        for _ in range(100):
            s = br.read()
            tau = br.apply(s.t)
            if br.safety.fault is not None:
                trip_t = s.t
                assert tau == (0.0, 0.0)
                break
            assert tau == (1.0, 0.5)
        assert trip_t is not None
        assert cfg.safety.command_timeout_s < trip_t - t_last
        assert trip_t - t_last <= cfg.safety.command_timeout_s + cfg.period_s + 1e-12
        assert br.safety.counters.watchdog_trips == 1
        assert not br.backend.enabled and br.backend.rig.command_nm == (0.0, 0.0)
        # Latched: a fresh command does not restart the torque...
        s = br.read()
        br.submit(s.t, (1.0, 0.5))
        assert br.apply(s.t) == (0.0, 0.0)
        # ... until re-armed.
        br.rearm(s.t)
        s = br.read()
        br.submit(s.t, (1.0, 0.5))
        assert br.apply(s.t) == (1.0, 0.5) and br.backend.rig.command_nm == (1.0, 0.5)


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf), (1.0,), (1.0, 2.0, 3.0),
                                 ("a", 1.0), None])
def test_malformed_commands_are_rejected_and_never_applied(bad):
    cfg = config()
    with make_bridge(cfg) as br:
        br.start(0.0)
        run_hold(br, 5, (1.0, 0.5))
        s = br.read()
        assert br.submit(s.t, bad) is False
        assert br.apply(s.t) == (1.0, 0.5)  # the previous safe command stays in force
        assert br.backend.rig.command_nm == (1.0, 0.5)
        assert br.safety.counters.commands_rejected == 1
        s = br.read()
        applied = br.backend.rig.applied_nm
        assert all(math.isfinite(v) for v in applied) and applied == (1.0, 0.5)


def test_rejected_first_command_applies_zero():
    with make_bridge(config()) as br:
        br.start(0.0)
        s = br.read()
        br.submit(s.t, (math.nan, math.nan))
        assert br.apply(s.t) == (0.0, 0.0)


def test_over_limit_torque_is_clamped_and_counted():
    cfg = config(torque_limit_nm=[5.0, 2.0])
    with make_bridge(cfg) as br:
        br.start(0.0)
        run_hold(br, 3, (100.0, -100.0))
        assert br.last_applied == (5.0, -2.0)
        assert br.backend.rig.command_nm == (5.0, -2.0)
        assert br.safety.counters.commands_clamped == 3
        assert br.fault is None


def test_following_error_trips_to_zero_torque():
    cfg = config(following_error_rad=[0.05, 0.05])
    ref = as_row(ReferenceSample(0.0, 0.4, 0.0, 0, 0, 0, 0, 0.0, 0.0, 0, 0, 0, 0))
    far = as_row(ReferenceSample(0.0, 0.4, 0.0, 0, 0, 0, 0, 0.06, 0.0, 0, 0, 0, 0))
    with make_bridge(cfg) as br:
        br.start(0.0)
        assert run_hold(br, 3, ref=ref)[-1] == (1.0, 0.5)
        assert run_hold(br, 1, ref=far)[-1] == (0.0, 0.0)
        assert br.safety.counters.following_error_trips == 1
        # signed as the controller's ~/tracking_error reports it: e = q - q_d (eq 10)
        q1 = br.last_sample.position_rad[0]
        assert f"following error: joint 1 q - q_d = {q1 - 0.06:.4f} rad" in br.fault
        assert q1 - 0.06 < 0.0
        assert not br.backend.enabled and br.backend.rig.command_nm == (0.0, 0.0)


def test_contour_error_trips():
    cfg = config(contour_error_m=0.01)
    # Line along x through y = 0.02 m: the arm at q = 0 has its tip at (0.4, 0), 2 cm off.
    ref = as_row(ReferenceSample(0.0, 0.4, 0.02, 0, 0, 0, 0, 0.0, 0.0, 0, 0, 0, 0, cx=0.0,
                                 cy=1.0))
    with make_bridge(cfg) as br:
        br.start(0.0)
        assert run_hold(br, 1, ref=ref)[-1] == (0.0, 0.0)
        assert br.safety.counters.contour_error_trips == 1
        assert br.backend.rig.command_nm == (0.0, 0.0)


def test_position_limit_trips():
    cfg = config(position_max_rad=[0.1, 3.0], sim__initial_position_rad=[0.2, 0.0])
    with make_bridge(cfg) as br:
        br.start(0.0)
        assert run_hold(br, 1)[-1] == (0.0, 0.0)
        assert br.safety.counters.position_limit_trips == 1
        assert not br.backend.enabled


def test_backend_ignores_commands_while_disabled():
    be = SimBackend(config())
    be.open()
    be.write_torque((3.0, 3.0))
    be.read_state()
    assert be.rig.command_nm == (0.0, 0.0) and be.rig.x[2:] == (0.0, 0.0)  # brake holds


def test_a_trip_from_outside_the_cycle_is_the_safe_state_at_once():
    """A fault found between cycles (a second command source, the lockstep watchdog) takes
    the torque off and disables the drive when it is found, not at the next cycle, which in
    lockstep may never come."""
    with make_bridge(config()) as br:
        br.start(0.0)
        assert run_hold(br, 3)[-1] == (1.0, 0.5) and br.backend.rig.command_nm == (1.0, 0.5)
        br.trip("2 command sources on /effort_controller/commands: /a, /b")
        assert br.backend.rig.command_nm == (0.0, 0.0) and not br.backend.enabled
        assert br.last_applied == (0.0, 0.0)
        assert br.fault == "2 command sources on /effort_controller/commands: /a, /b"
        assert run_hold(br, 2) == [(0.0, 0.0), (0.0, 0.0)]  # latched
