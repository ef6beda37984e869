"""CAN backend end to end against two simulated CiA 402 drives on a python-can virtual bus."""

from __future__ import annotations

import copy
import itertools
import math
import time

import can
import pytest

from contour_control.model.two_link import gravity
from hardware_bridge import Bridge, SafetyLayer, load_bridge_config
from hardware_bridge.backends.base import BackendError
from hardware_bridge.backends.can_backend import CanBackend, default_bus_factory
from hardware_bridge.config import EXAMPLE_SECTION
from hardware_bridge.simulators.cia402 import DrivePairSimulator

_channels = itertools.count()


def can_config(split_buses=False, **safety):
    n = next(_channels)
    sec = copy.deepcopy(EXAMPLE_SECTION)
    sec["uncertainty"]["scale"] = 0.0
    sec["fault"]["onset_time_s"] = [100.0, 100.0]
    sec["backend"]["type"] = "can"
    sec["backend"]["sim"]["initial_position_rad"] = [-1.0, 0.3]
    sec["backend"]["can"].update(
        interface="virtual",
        channels=[f"test{n}a", f"test{n}b" if split_buses else f"test{n}a"],
        response_timeout_s=0.2, missed_feedback_limit=3,
    )
    sec["safety"].update(safety)
    return load_bridge_config(sec, "test")


class Rig:
    """Drive simulator + CAN backend behind the safety layer, with the master's buses kept."""

    def __init__(self, cfg):
        self.buses = []

        def factory(interface, channel, bitrate):
            bus = default_bus_factory(interface, channel, bitrate)
            self.buses.append(bus)
            return bus

        self.sim = DrivePairSimulator(cfg, comm_timeout_s=0.5).start()
        self.backend = CanBackend(cfg, bus_factory=factory)
        self.bridge = Bridge(self.backend, SafetyLayer(cfg.safety, cfg.arm))
        self.cfg = cfg

    def close(self):
        self.bridge.stop()
        self.sim.stop()


@pytest.fixture
def rig(request):
    r = Rig(can_config(**getattr(request, "param", {})))
    r.bridge.start(0.0)
    yield r
    r.close()


def pd(arm, s, target, kp=100.0, kd=10.0):
    g1, g2 = gravity(arm, *s.position_rad)
    q, dq = s.position_rad, s.velocity_rad_s
    return (kp * (target[0] - q[0]) - kd * dq[0] + g1, kp * (target[1] - q[1]) - kd * dq[1] + g2)


def loop(rig, n, target=(-0.9, 0.45), command=None):
    s = None
    for _ in range(n):
        s = rig.bridge.read()
        rig.bridge.submit(s.t, command if command is not None else pd(rig.cfg.arm, s, target))
        rig.bridge.apply(s.t)
    return s


@pytest.mark.parametrize("split", [False, True])
def test_pd_holds_set_point_and_states_are_quantised(split):
    r = Rig(can_config(split_buses=split))
    try:
        r.bridge.start(0.0)
        assert [d.state for d in r.sim.drives] == ["OPERATION ENABLED"] * 2
        assert all(d.mode == 10 for d in r.sim.drives)  # cyclic synchronous torque
        s = loop(r, 1200)
        assert r.bridge.fault is None and s.valid
        assert s.position_rad == pytest.approx((-0.9, 0.45), abs=2e-3)
        res = 2.0 * math.pi / 10000
        for q in s.position_rad:
            assert q / res == pytest.approx(round(q / res), abs=1e-6)
        assert r.backend.counters.missed_feedback == 0
        assert r.backend.counters.frames_received >= 2 * 2 * 1200
        assert len(r.buses) == (2 if split else 1)
    finally:
        r.close()


def test_emergency_latches_fault_and_zero_torque(rig):
    loop(rig, 20, command=(2.0, 1.0))
    drive = rig.sim.drives[0]
    n_before = len(drive.applied_permille)
    drive.inject_fault(0x2310)
    deadline = time.monotonic() + 1.0
    while rig.backend.counters.emergencies == 0 and time.monotonic() < deadline:
        time.sleep(0.001)
    loop(rig, 5, command=(2.0, 1.0))
    assert rig.backend.counters.emergencies == 1
    assert rig.bridge.fault.startswith("can: EMCY 0x2310")
    assert not rig.backend.enabled
    other = rig.sim.drives[1]
    assert other.state == "READY TO SWITCH ON"  # told to shut down
    assert all(p == 0 for p in drive.applied_permille[n_before:])
    assert other.applied_permille[-1] == 0


def test_feedback_stops_after_n_sync_periods(rig):
    loop(rig, 10, command=(2.0, 1.0))
    rig.sim.drives[1].mute = True
    samples = [rig.bridge.read() for _ in range(4)]
    for s in samples:
        rig.bridge.submit(s.t, (2.0, 1.0))
        rig.bridge.apply(s.t)
    assert not any(s.valid for s in samples)
    assert rig.backend.counters.missed_feedback >= 3
    assert "no TPDO from node 2 for 3 SYNC periods" in rig.bridge.fault
    assert not rig.backend.enabled
    loop(rig, 2, command=(2.0, 1.0))
    assert rig.sim.drives[0].applied_permille[-1] == 0
    assert rig.sim.drives[1].applied_permille[-1] == 0


def test_drive_dropping_out_of_operation_enabled(rig):
    loop(rig, 10, command=(2.0, 1.0))
    rig.sim.drives[1].drop_out()
    loop(rig, 3, command=(2.0, 1.0))
    assert rig.backend.counters.drive_dropouts == 1
    assert "node 2 left OPERATION ENABLED" in rig.bridge.fault
    assert rig.sim.drives[0].state == "READY TO SWITCH ON"
    assert rig.sim.drives[0].applied_permille[-1] == 0


def test_bus_off_on_send(rig):
    loop(rig, 10, command=(2.0, 1.0))
    for bus in rig.buses:
        bus.shutdown()  # the master's interface goes away (bus-off, cable pulled)
    s = rig.bridge.read()
    rig.bridge.apply(s.t)
    assert not s.valid
    assert rig.backend.counters.bus_errors >= 1
    assert rig.bridge.fault.startswith("can: bus error")
    assert not rig.backend.enabled
    # The drives lose SYNC and fall back to their own safe state within comm_timeout_s.
    deadline = time.monotonic() + 3.0
    while any(d.enabled for d in rig.sim.drives) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [d.state for d in rig.sim.drives] == ["FAULT", "FAULT"]
    assert rig.sim.rig.command_nm == (0.0, 0.0)


def test_error_frames_are_counted_and_bus_off_frame_trips(rig):
    sim_bus = rig.sim.networks[rig.cfg.can.channels[0]].bus
    sim_bus.send(can.Message(is_error_frame=True, arbitration_id=0x004, is_extended_id=False))
    loop(rig, 3, command=(1.0, 1.0))
    assert rig.backend.counters.bus_errors == 1 and rig.bridge.fault is None
    sim_bus.send(can.Message(is_error_frame=True, arbitration_id=0x040, is_extended_id=False))
    deadline = time.monotonic() + 1.0
    while rig.backend.counters.bus_errors < 2 and time.monotonic() < deadline:
        time.sleep(0.001)
    loop(rig, 2, command=(1.0, 1.0))
    assert rig.bridge.fault == "can: bus-off reported by the interface"
    assert rig.sim.drives[0].applied_permille[-1] == 0


@pytest.mark.parametrize("rig", [{"command_timeout_s": 0.01}], indirect=True)
def test_watchdog_zeroes_drive_torque(rig):
    loop(rig, 20, command=(2.0, 1.0))
    t_last = rig.bridge.last_sample.t
    for _ in range(30):
        s = rig.bridge.cycle()
        if rig.bridge.fault:
            break
    assert rig.bridge.safety.counters.watchdog_trips == 1
    assert s.t - t_last <= 0.01 + rig.cfg.period_s + 1e-9
    rig.bridge.read()  # one more SYNC: the drives latch the zero/shutdown RPDO
    assert [d.applied_permille[-1] for d in rig.sim.drives] == [0, 0]
    assert [d.state for d in rig.sim.drives] == ["READY TO SWITCH ON"] * 2


def test_fault_reset_on_enable(rig):
    rig.sim.drives[0].inject_fault()
    time.sleep(0.02)
    loop(rig, 2, command=(0.0, 0.0))
    assert rig.bridge.fault is not None
    rig.bridge.rearm(rig.bridge.last_sample.t)  # steps the drive out of FAULT (bit 7 edge)
    assert rig.backend.enabled and rig.sim.drives[0].state == "OPERATION ENABLED"


def test_no_drive_answers():
    sec = copy.deepcopy(EXAMPLE_SECTION)
    sec["backend"]["can"].update(interface="virtual", channels=["nobody", "nobody"],
                                 sdo_timeout_s=0.02)
    backend = CanBackend(load_bridge_config(sec, "test"))
    with pytest.raises(BackendError, match="does not answer SDO"):
        backend.open()
    assert backend.networks == {}
