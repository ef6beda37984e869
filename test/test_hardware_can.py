"""CAN backend end to end against two simulated CiA 402 drives on a python-can virtual bus."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from contextlib import contextmanager

import can
import canopen
import pytest
from canopen.sdo.exceptions import SdoAbortedError
from support import StepClock, wait_for

from contour_control.model.two_link import gravity
from contour_control.schema import ConfigError
from hardware_bridge import Bridge, SafetyLayer, cia402, load_bridge_config
from hardware_bridge.backends.base import BackendError
from hardware_bridge.backends.can_backend import (
    CanBackend,
    default_bus_factory,
    heartbeat_every_cycles,
)
from hardware_bridge.config import default_section
from hardware_bridge.simulators.cia402 import (
    NAMED_VARIANTS,
    SIM_VENDOR_ID,
    DrivePairSimulator,
    DriveVariant,
)

_channels = itertools.count()
HEARTBEAT_S = 0.2


def sim_checks_after_now(sim):
    """Wait for two more monitor passes: the second read the clock after this call began."""
    n = sim.watch_checks
    assert wait_for(lambda: sim.watch_checks >= n + 2)


def can_config(split_buses=False, can=None, rate_hz=1000.0, **safety):
    n = next(_channels)
    sec = default_section()
    sec["loop"] = {"rate_hz": rate_hz}
    sec["uncertainty"]["scale"] = 0.0
    sec["fault"]["onset_time_s"] = [100.0, 100.0]
    sec["backend"]["type"] = "can"
    sec["backend"]["mode"] = "free_run"
    sec["backend"]["sim"]["initial_position_rad"] = [-1.0, 0.3]
    sec["backend"]["can"].update(
        interface="virtual",
        channels=[f"test{n}a", f"test{n}b" if split_buses else f"test{n}a"],
        response_timeout_s=0.2, missed_feedback_limit=3, heartbeat_timeout_s=HEARTBEAT_S,
    )
    sec["backend"]["can"].update(can or {})
    sec["safety"].update(safety)
    return load_bridge_config(sec, "test")


class Rig:
    """Drive simulator + CAN backend behind the safety layer, with the master's buses kept.
    The drives run on a step clock (``clock``): their heartbeat monitor fires only when a
    test steps it, never because a loaded machine stalled the test."""

    def __init__(self, cfg, clock=None, variant=NAMED_VARIANTS["standard"]):
        self.buses = []

        def factory(interface, channel, bitrate):
            bus = default_bus_factory(interface, channel, bitrate)
            self.buses.append(bus)
            return bus

        self.clock = StepClock() if clock is None else clock
        self.sim = DrivePairSimulator(cfg, clock=self.clock, variant=variant).start()
        self.backend = CanBackend(cfg, bus_factory=factory)
        self.bridge = Bridge(self.backend, SafetyLayer(cfg.safety, cfg.arm))
        self.cfg = cfg

    def close(self):
        self.bridge.stop()
        self.sim.stop()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@pytest.fixture
def rig(request):
    r = Rig(can_config(**getattr(request, "param", {})))
    r.bridge.start(0.0)
    yield r
    r.close()


DISABLED = ("SWITCH ON DISABLED", "READY TO SWITCH ON")
"""CiA 402 states with the power stage off, from which only the master enables again."""


@contextmanager
def sdo_master(cfg):
    """Each drive as a RemoteNode of a master of the test's own (not the backend)."""
    nets, nodes = {}, []
    try:
        for ch, node_id in zip(cfg.can.channels, cfg.can.node_ids):
            if ch not in nets:
                nets[ch] = canopen.Network(can.Bus(interface="virtual", channel=ch))
                nets[ch].NOTIFIER_CYCLE = cia402.NOTIFIER_CYCLE_S
                nets[ch].connect()
            node = canopen.RemoteNode(node_id, cia402.object_dictionary(node_id))
            nets[ch].add_node(node)
            nodes.append(node)
        yield nodes
    finally:
        for net in nets.values():
            net.disconnect()


def drive_states(cfg):
    """Each drive's CiA 402 state from its statusword, read by SDO."""
    with sdo_master(cfg) as nodes:
        return [cia402.state_name(node.sdo[cia402.STATUSWORD].raw) for node in nodes]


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


@pytest.mark.parametrize("variant", list(NAMED_VARIANTS))
@pytest.mark.parametrize("split", [False, True])
def test_pd_holds_set_point_and_states_are_quantised(split, variant):
    """On each strict variant of drive: writable or read-only scaling objects, or none of
    the optional ones (the config's values are then used)."""
    with Rig(can_config(split_buses=split), variant=NAMED_VARIANTS[variant]) as r:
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
    # No more master heartbeats: the drives quick-stop by themselves after their consumer
    # time (0x1016) on their own clock.
    rig.clock.t += HEARTBEAT_S + 0.01
    assert wait_for(lambda: not any(d.enabled for d in rig.sim.drives))
    assert [d.state for d in rig.sim.drives] == ["QUICK STOP ACTIVE"] * 2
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
    sec = default_section()
    sec["backend"]["can"].update(interface="virtual", channels=["nobody", "nobody"],
                                 sdo_timeout_s=0.02)
    backend = CanBackend(load_bridge_config(sec, "test"))
    with pytest.raises(BackendError, match="does not answer SDO"):
        backend.open()
    assert backend.networks == {}


ACTIONS = [("quick_stop", 3, "QUICK STOP ACTIVE"), ("disable_voltage", 2, "SWITCH ON DISABLED"),
           ("fault", 1, "FAULT")]


@pytest.mark.parametrize(("action", "code", "state"), ACTIONS)
def test_configure_writes_the_loss_of_master_objects(action, code, state):
    with Rig(can_config(split_buses=True, can={"master_node_id": 100, "comm_loss_action": action,
                                               "heartbeat_timeout_s": 0.25})) as r:
        r.bridge.start(0.0)
        for d in r.sim.drives:
            assert d.node.sdo[0x1016][1].raw == (100 << 16) | 250
            assert d.node.sdo[0x6007].raw == code
            assert (d.heartbeat_producer, d.heartbeat_timeout_s) == (100, 0.25)


def test_a_drive_refusing_the_loss_of_master_set_up_stops_the_start():
    r = Rig(can_config(split_buses=True))

    def no_abort_connection_object(index, subindex, od, data):
        if index == 0x6007:
            raise SdoAbortedError(0x06020000)  # object does not exist in the dictionary

    r.sim.drives[1].node.add_write_callback(no_abort_connection_object)
    try:
        with pytest.raises(BackendError, match=r"node 2 \(joint 2\) 0x6007:00 \(Abort connection "
                           r"option code\) = 3: write refused: SDO abort 0x06020000 .*the "
                           r"loss-of-master set-up needs it"):
            r.bridge.start(0.0)
        assert r.backend.networks == {}  # closed again: no half-configured bus left open
    finally:
        r.close()


@pytest.mark.parametrize(("action", "code", "state"), ACTIONS)
def test_drives_remove_torque_when_the_cycle_stops(action, code, state):
    """While the backend cycles (the drives' clock advancing one period per cycle), the
    heartbeat keeps the drives enabled; the beats come from the cycle, one every
    heartbeat_every_cycles SYNCs and no others. When the cycle stops, each drive takes its
    0x6007 action within the consumer time on its own clock (to the 1 ms the test steps past
    it; on a real clock plus POLL_S), with zero torque; on resuming, the backend reports it."""
    with Rig(can_config(can={"comm_loss_action": action})) as r:
        r.bridge.start(0.0)
        every = heartbeat_every_cycles(r.cfg)
        assert every == 20  # 0.2 s / 10 at 1 kHz
        for _ in range(150):
            r.clock.t += r.cfg.period_s
            s = r.bridge.read()
            r.bridge.submit(s.t, (2.0, 1.0))
            r.bridge.apply(s.t)
        assert r.bridge.fault is None and s.valid
        for d in r.sim.drives:
            assert d.enabled and d.comm_loss_at is None
            assert d.heartbeats_received == (d.sync_count + every - 1) // every
        beats = [d.heartbeats_received for d in r.sim.drives]
        fed = [d.heartbeat_at for d in r.sim.drives]
        last = max(fed)
        # The cycle stops here (a stalled or dead bridge).
        r.clock.t = last + HEARTBEAT_S - 1e-3
        sim_checks_after_now(r.sim)
        assert all(d.enabled for d in r.sim.drives)  # not early
        assert r.sim.rig.command_nm != (0.0, 0.0)
        r.clock.t = last + HEARTBEAT_S + 1e-3
        assert wait_for(lambda: not any(d.enabled for d in r.sim.drives))
        for d, t_fed in zip(r.sim.drives, fed):
            assert d.state == state and d.comm_loss_state == state
            assert d.comm_loss_at - t_fed <= HEARTBEAT_S + 1e-3 + 1e-9  # float steps
            assert d.emcy_sent == 1
        assert [d.heartbeats_received for d in r.sim.drives] == beats  # nothing beat meanwhile
        assert r.sim.rig.command_nm == (0.0, 0.0) and not r.sim.rig.enabled
        # The bridge's cycle resumes: the drives' EMCY / statusword latch the fault.
        assert wait_for(lambda: r.backend.counters.emergencies >= 1)
        loop(r, 2, command=(2.0, 1.0))
        assert "lost the master's heartbeat (EMCY 0x8130)" in r.bridge.fault
        assert r.backend.counters.drive_dropouts >= 1
        assert not r.backend.enabled
        assert [d.applied_permille[-1] for d in r.sim.drives] == [0, 0]


def test_heartbeat_monitor_on_the_default_clock():
    """The same on the simulator's default (monotonic) clock, generous consumer time: the
    drives leave OPERATION ENABLED after the cycle stops. Only that is asserted, not how
    late (no timing asserts on a loaded machine); 2 s, so a stalled test thread does not trip
    the drives before the cycle stops."""
    cfg = can_config(can={"heartbeat_timeout_s": 2.0})
    with Rig(cfg, clock=time.monotonic) as r:
        r.bridge.start(0.0)
        loop(r, 20, command=(2.0, 1.0))
        stopped = time.monotonic()
        assert wait_for(lambda: not any(d.enabled for d in r.sim.drives), timeout_s=30.0)
        assert [d.state for d in r.sim.drives] == ["QUICK STOP ACTIVE"] * 2
        assert all(d.comm_loss_at > stopped for d in r.sim.drives)
        assert r.sim.rig.command_nm == (0.0, 0.0)


def test_tpdo_cob_ids_keep_bit_30_as_the_drive_reports_it(rig):
    """The drives have no remote frames: their TPDO COB-IDs read back with bit 30 (no RTR)
    set, and a standard drive refuses a COB-ID that clears it (0x06090030)."""
    for d in rig.sim.drives:
        for number, base in ((1, 0x180), (2, 0x280)):
            cob = d.value(0x1800 + number - 1, 1)
            assert cob == cia402.RTR_NOT_ALLOWED | (base + d.node_id)


def test_sdo_errors_name_the_node_the_object_and_the_abort_text():
    r = Rig(can_config(split_buses=True))

    def max_torque_too_high(index, subindex, od, data):
        if index == cia402.MAX_TORQUE:
            raise SdoAbortedError(0x06090031)

    r.sim.drives[1].node.add_write_callback(max_torque_too_high)
    try:
        with pytest.raises(BackendError) as err:
            r.bridge.start(0.0)
        message = str(err.value)
        assert "node 2 (joint 2)" in message
        assert "0x6072:00 (Max torque) = 3000" in message
        assert "SDO abort 0x06090031 (Value of parameter written too high)" in message
    finally:
        r.close()


def test_without_configure_pdos_an_asynchronous_torque_rpdo_is_refused():
    """Type 255 would apply the torque on arrival, not at the next SYNC."""
    with Rig(can_config(can={"configure_pdos": False}),
             variant=DriveVariant(rpdo_transmission_type=255)) as r:
        with pytest.raises(BackendError, match=r"node 1 \(joint 1\) 0x1400:02 \(RPDO 1 "
                           r"communication: Transmission type\) is 255: .*next SYNC"):
            r.bridge.start(0.0)
        assert not any(d.enabled for d in r.sim.drives)


def test_configure_pdos_gives_the_torque_rpdo_a_synchronous_type():
    with Rig(can_config(), variant=DriveVariant(rpdo_transmission_type=255)) as r:
        r.bridge.start(0.0)
        assert [d.value(0x1400, 2) for d in r.sim.drives] == [1, 1]


def test_without_configure_pdos_feedback_must_come_on_every_sync():
    with Rig(can_config(can={"configure_pdos": False})) as r:
        r.sim.drives[1].node.sdo[0x1801][2].raw = 5  # TPDO 2 (velocity) on every 5th SYNC
        with pytest.raises(BackendError, match=r"node 2 \(joint 2\) 0x1801:02 .* is 5: .*0x606C"
                           r".*every SYNC \(transmission type 1\)"):
            r.bridge.start(0.0)


def test_the_sync_period_is_written_to_0x1006_and_the_drives_integrate_it():
    """At 500 Hz the drives (1000 us by default) must be told 2000 us; the arm then moves
    over the host's time, not half of it."""
    with Rig(can_config(rate_hz=500.0)) as r:
        r.bridge.start(0.0)
        assert [d.value(cia402.COMM_CYCLE_PERIOD) for d in r.sim.drives] == [2000, 2000]
        s = loop(r, 50, command=(0.0, 0.0))
        assert r.sim.rig.t == pytest.approx(s.t, rel=1e-12)


def test_a_rate_without_a_whole_microsecond_period_is_refused():
    """0x1006 holds whole microseconds: 3 kHz (333.33 us) cannot be told to the drives:
    the loader refuses it naming loop.rate_hz, and the backend a hand-built config."""
    with pytest.raises(ConfigError, match=r"loop\.rate_hz: loop\.rate_hz 3000 .*333\.333 us"):
        can_config(rate_hz=3000.0)
    with Rig(dataclasses.replace(can_config(), rate_hz=3000.0)) as r:
        with pytest.raises(BackendError, match=r"loop\.rate_hz 3000 .*333\.333 us.*0x1006"):
            r.bridge.start(0.0)


def test_a_failed_enable_leaves_every_drive_disabled():
    """Joint 2's drive cannot switch on (its STO input is open); joint 1's reached
    OPERATION ENABLED meanwhile and must be switched off again."""
    with Rig(can_config(can={"enable_max_cycles": 20})) as r:
        r.sim.drives[1].sto_active = True
        with pytest.raises(BackendError, match=r"did not reach OPERATION ENABLED.*'OPERATION "
                           r"ENABLED', 'READY TO SWITCH ON'"):
            r.bridge.start(0.0)
        assert all(state in DISABLED for state in drive_states(r.cfg))
        assert r.sim.rig.command_nm == (0.0, 0.0) and not r.sim.rig.enabled


def test_a_failed_open_leaves_every_drive_disabled():
    """Joint 1's drive was left enabled (by another master); the set-up fails at joint 2's:
    both end with the power stage off."""
    r = Rig(can_config(split_buses=True))

    def max_torque_too_high(index, subindex, od, data):
        if index == cia402.MAX_TORQUE:
            raise SdoAbortedError(0x06090031)

    r.sim.drives[1].node.add_write_callback(max_torque_too_high)
    with sdo_master(r.cfg) as nodes:
        nodes[0].sdo[cia402.MODES_OF_OPERATION].raw = 10
        for cw in (0x06, 0x07, 0x0F):
            nodes[0].sdo[cia402.CONTROLWORD].raw = cw
    assert drive_states(r.cfg)[0] == "OPERATION ENABLED"
    try:
        with pytest.raises(BackendError, match=r"node 2 .*0x6072"):
            r.bridge.start(0.0)
        assert all(state in DISABLED for state in drive_states(r.cfg))
    finally:
        r.close()


def test_enable_in_cst_needs_the_drives_to_follow_the_target_torque():
    """A drive in OPERATION ENABLED whose statusword keeps bit 12 clear ignores the target
    torque: the backend does not count it enabled."""
    with Rig(can_config(can={"enable_max_cycles": 20})) as r:
        drive = r.sim.drives[1]
        standard = drive.statusword
        drive.statusword = lambda: standard() & ~cia402.SW_FOLLOWS_TARGET
        with pytest.raises(BackendError, match=r"node 2 \(joint 2\) is OPERATION ENABLED but "
                           r"does not follow the target torque \(statusword 0x0237"):
            r.bridge.start(0.0)
        assert not r.backend.enabled
        assert all(state in DISABLED for state in drive_states(r.cfg))


SCALING_MISMATCHES = [
    pytest.param(DriveVariant(rated_torque_mnm=5000), cia402.RATED_TORQUE, 0, 5000,
                 r"0x6076 \(Motor rated torque\): the drive has 5000 mN m, "
                 r"backend.drive.rated_torque_nm\[1\] = 10 N m", id="rated_torque"),
    pytest.param(DriveVariant(encoder_resolution=(4096, 1)), cia402.ENCODER_RESOLUTION, 1,
                 4096, r"0x608F \(Position encoder resolution\): the drive has 4096 "
                 r"increments / 1 motor revolutions, backend.drive.encoder_counts_per_rev\[1\] "
                 r"= 10000", id="encoder_resolution"),
    pytest.param(DriveVariant(gear_ratio=(3, 1)), cia402.GEAR_RATIO, 1, 3,
                 r"0x6091 \(Gear ratio\): the drive has 3 motor / 1 shaft revolutions, "
                 r"backend.drive.gear_ratio\[1\] = 1", id="gear_ratio"),
]


@pytest.mark.parametrize("read_only", [False, True], ids=["writable", "read_only"])
@pytest.mark.parametrize(("variant", "index", "sub", "value", "message"), SCALING_MISMATCHES)
def test_a_drive_whose_scaling_differs_from_the_config_is_refused(variant, index, sub, value,
                                                                  message, read_only):
    """Joint 2's drive has other units than backend.drive says: the start is refused with
    both values and the object named, the drive's value is left as it was, and no drive
    is left with torque."""
    variant = dataclasses.replace(variant, read_only_scaling=read_only)
    with Rig(can_config(), variant=(NAMED_VARIANTS["standard"], variant)) as r:
        with pytest.raises(BackendError, match=r"node 2 \(joint 2\) " + message +
                           r".*backend.can.write_scaling"):
            r.bridge.start(0.0)
        assert r.sim.drives[1].value(index, sub) == value
        assert all(state in DISABLED for state in drive_states(r.cfg))


def test_write_scaling_writes_the_config_units_to_a_writable_drive():
    """Opted in, the config's units are written (and read back) and then hold: 2 N m
    commanded is 2 N m applied."""
    with Rig(can_config(can={"write_scaling": True}),
             variant=DriveVariant(rated_torque_mnm=5000, encoder_resolution=(4096, 1),
                                  gear_ratio=(3, 1))) as r:
        r.bridge.start(0.0)
        for d in r.sim.drives:
            assert d.value(cia402.RATED_TORQUE) == 10000
            assert (d.value(cia402.ENCODER_RESOLUTION, 1),
                    d.value(cia402.ENCODER_RESOLUTION, 2)) == (10000, 1)
            assert (d.value(cia402.GEAR_RATIO, 1), d.value(cia402.GEAR_RATIO, 2)) == (1, 1)
        loop(r, 3, command=(2.0, -1.0))
        assert r.sim.rig.command_nm == pytest.approx((2.0, -1.0))
        s = r.bridge.read()
        assert s.position_rad == pytest.approx(r.sim.rig.x[:2], abs=2 * math.pi / 10000)


def test_write_scaling_on_read_only_objects_checks_them():
    with Rig(can_config(can={"write_scaling": True}),
             variant=NAMED_VARIANTS["read_only_scaling"]) as r:
        r.bridge.start(0.0)
        assert r.backend.enabled
    with Rig(can_config(can={"write_scaling": True}),
             variant=DriveVariant(rated_torque_mnm=5000, read_only_scaling=True)) as r:
        with pytest.raises(BackendError, match=r"node 1 \(joint 1\) 0x6076 .* 5000 mN m, "
                           r".*read-only on this drive \(SDO abort 0x06010002"):
            r.bridge.start(0.0)


def test_the_set_up_report_says_what_was_read_and_what_the_drive_lacks():
    with Rig(can_config(), variant=NAMED_VARIANTS["no_optional_objects"]) as r:
        r.bridge.start(0.0)
        text = "\n".join(line for rep in r.backend.reports for line in rep.lines())
        assert "node 1 (joint 1): 0x6076 motor rated torque 10000 mN m: matches" in text
        assert ("node 2 (joint 2): 0x608F position encoder resolution: not implemented by "
                "the drive (SDO abort 0x06020000") in text
        assert "backend.drive.encoder_counts_per_rev[1] = 10000 used" in text
        assert "0x6091 gear ratio: not implemented" in text


SMALL, LARGE = 0x00000401, 0x00000750
"""Product codes of two drive types (joint 1 needs the large one)."""


def identity_config(**can):
    return can_config(can={"vendor_ids": [SIM_VENDOR_ID, SIM_VENDOR_ID],
                           "product_codes": [LARGE, SMALL], **can})


def test_the_identity_check_catches_swapped_node_ids():
    """The drive at node 1 is joint 2's type and vice versa (the node ids are swapped)."""
    swapped = (DriveVariant(identity=(SIM_VENDOR_ID, SMALL, 1, 11)),
               DriveVariant(identity=(SIM_VENDOR_ID, LARGE, 1, 12)))
    with Rig(identity_config(), variant=swapped) as r:
        with pytest.raises(BackendError, match=r"node 1 \(joint 1\) 0x1018:02 \(Identity: "
                           r"Product code\) is 0x00000401, backend.can.product_codes\[0\] = "
                           r"0x00000750; node 2 has 0x00000750: the node ids look swapped"):
            r.bridge.start(0.0)
        assert all(state in DISABLED for state in drive_states(r.cfg))


def test_the_identity_check_passes_the_right_drives_and_zero_is_not_checked():
    variant = (DriveVariant(identity=(SIM_VENDOR_ID, LARGE, 0x20001, 11)),
               DriveVariant(identity=(0x12345678, SMALL, 0x20002, 12)))
    with Rig(identity_config(vendor_ids=[SIM_VENDOR_ID, 0]), variant=variant) as r:
        r.bridge.start(0.0)
        lines = [line for rep in r.backend.reports for line in rep.lines()]
        assert ("node 1 (joint 1): 0x1018 identity: vendor 0x00C1A402, product 0x00000750, "
                "revision 0x00020001, serial 11") in lines
        assert ("node 2 (joint 2): 0x1018 identity: vendor 0x12345678, product 0x00000401, "
                "revision 0x00020002, serial 12") in lines


def test_an_expected_product_code_needs_a_drive_that_reports_one():
    with Rig(identity_config(), variant=NAMED_VARIANTS["no_optional_objects"]) as r:
        with pytest.raises(BackendError, match=r"node 1 \(joint 1\) 0x1018:02 .*not "
                           r"implemented .*0x06090011.*cannot check backend.can.product_codes"):
            r.bridge.start(0.0)


BUS_OFF = can.Message(is_error_frame=True, arbitration_id=0x040, is_extended_id=False)


def test_a_bus_off_error_frame_latches_the_fault_at_once(rig):
    loop(rig, 5, command=(1.0, 1.0))
    rig.sim.networks[rig.cfg.can.channels[0]].bus.send(BUS_OFF)
    # no cycle runs: the frame itself latches the fault
    assert wait_for(lambda: rig.backend.fault is not None)
    assert rig.backend.fault == "can: bus-off reported by the interface"
    assert rig.backend.counters.faults == 1
    loop(rig, 2, command=(1.0, 1.0))  # the next cycle sends the drives the safe state
    assert [d.state for d in rig.sim.drives] == ["READY TO SWITCH ON"] * 2
    assert [d.applied_permille[-1] for d in rig.sim.drives] == [0, 0]


@pytest.mark.parametrize("rig", [{"can": {"response_timeout_s": 1.0}}], indirect=True)
def test_a_bus_off_ends_the_wait_for_feedback(rig):
    """The bus goes off right after a SYNC (no TPDO comes): the cycle ends on the bus-off,
    not on the feedback timeout, and does not count as missed feedback."""
    loop(rig, 5, command=(1.0, 1.0))
    sim_net = rig.sim.networks[rig.cfg.can.channels[0]]
    for d in rig.sim.drives:
        d.mute = True
    sim_net.subscribe(cia402.SYNC_COB_ID, lambda can_id, data, ts: sim_net.bus.send(BUS_OFF))
    s = rig.bridge.read()
    assert not s.valid
    assert rig.backend.fault == "can: bus-off reported by the interface"
    assert rig.backend.counters.missed_feedback == 0


def test_a_bus_that_cannot_open_is_named_with_its_key() -> None:
    """The second bus fails to open: the error names that channel and the key, and the
    first bus is released."""
    cfg = can_config(split_buses=True)
    opened = []

    def factory(interface, channel, bitrate):
        if channel == cfg.can.channels[1]:
            raise OSError(19, "No such device")
        bus = default_bus_factory(interface, channel, bitrate)
        opened.append(bus)
        return bus

    backend = CanBackend(cfg, bus_factory=factory)
    with pytest.raises(BackendError, match=rf"channel '{cfg.can.channels[1]}' "
                                           r"\(backend.can.channels\): \[Errno 19\]"):
        backend.open()
    assert backend.networks == {} and len(opened) == 1
