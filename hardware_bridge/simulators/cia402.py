"""Two simulated CiA 402 torque drives (canopen LocalNodes) moving the simulated rig.

Each drive answers SDO and NMT through canopen's LocalNode, reads its PDO configuration
from its own object dictionary when started (NMT start), and on every SYNC:

1. advances the rig to this SYNC (once per SYNC for the pair, whichever drive sees it
   first) with the torques held since the previous SYNC,
2. latches its RPDO (synchronous, transmission type 1): controlword -> state machine,
   target torque -> held until the next SYNC,
3. sends its TPDOs: statusword, position actual (counts), torque actual, velocity actual.

So a torque sent after SYNC k acts over [t_(k+1), t_(k+2)]: one cycle of transport delay,
as on a real SYNC-driven bus.

Loss of the master (CiA 301 heartbeat consumer, CiA 402 0x6007): a drive whose 0x1016 sub 1
names a producer and a time monitors that producer's heartbeat from the first one received.
When none has come for that time on the simulator's clock (checked every :data:`POLL_S`,
whether frames arrive or not), monitoring stops until the next heartbeat and an enabled drive
takes the action of 0x6007 with zero torque: 1 FAULT, 2 SWITCH ON DISABLED (disable voltage),
3 QUICK STOP ACTIVE (the stop ramp is immediate; the drive stays there until the master sends
disable voltage), and sends EMCY 0x8130. With 0 (or 0x1016 unset) it keeps its torque, as an
unconfigured drive does. Faults to inject: :meth:`SimulatedDrive.inject_fault` (EMCY and
FAULT state), :meth:`SimulatedDrive.drop_out` (leaves OPERATION ENABLED without EMCY),
``SimulatedDrive.mute`` (no more TPDOs).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import can
import canopen

from hardware_bridge import cia402
from hardware_bridge.config import BridgeConfig
from hardware_bridge.rig import SimulatedRig

_SW = {
    "SWITCH ON DISABLED": 0x0250,
    "READY TO SWITCH ON": 0x0231,
    "SWITCHED ON": 0x0233,
    "OPERATION ENABLED": 0x0237,
    "QUICK STOP ACTIVE": 0x0217,
    "FAULT": 0x0218,
}
#: State an enabled drive takes for each abort connection option code (0x6007).
_COMM_LOSS_STATE = {1: "FAULT", 2: "SWITCH ON DISABLED", 3: "QUICK STOP ACTIVE"}

POLL_S = 0.002
"""Period of the simulator's heartbeat (and SYNC) monitor on its clock [s]."""


class SimulatedDrive:
    """One joint's drive; created by :class:`DrivePairSimulator`."""

    def __init__(self, pair: DrivePairSimulator, joint: int, network: canopen.Network,
                 node_id: int) -> None:
        self.pair = pair
        self.joint = joint
        self.network = network
        drive = pair.config.drive
        self.scaling = pair.rig.scaling[joint]
        od = cia402.object_dictionary(
            node_id, round(drive.rated_torque_nm[joint] * 1000), drive.max_torque_permille[joint]
        )
        self.node = canopen.LocalNode(node_id, od)
        network.add_node(self.node)
        self.state = "SWITCH ON DISABLED"
        self.mode = 0
        self.mute = False
        self.sync_count = 0
        self.applied_permille: list[int] = []
        self.emcy_sent = 0
        #: Consumer heartbeat (from 0x1016 sub 1): producer node id and time [s] (0: off).
        self.heartbeat_producer = 0
        self.heartbeat_timeout_s = 0.0
        #: Heartbeats received; clock time of the last one (None: not monitoring).
        self.heartbeats_received = 0
        self.heartbeat_at: float | None = None
        #: Clock time of the last heartbeat loss and the state it left (None: none yet).
        self.comm_loss_at: float | None = None
        self.comm_loss_state: str | None = None
        self._last_cw = 0
        self._started = False
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        network.subscribe(0, self._on_nmt)
        network.subscribe(cia402.SYNC_COB_ID, self._on_sync)
        self.node.nmt.state = "PRE-OPERATIONAL"

    @property
    def node_id(self) -> int:
        return self.node.id

    @property
    def enabled(self) -> bool:
        return self.state == "OPERATION ENABLED"

    # --- fault injection ----------------------------------------------------------------
    def inject_fault(self, code: int = 0x2310, register: int = 0x03) -> None:
        """Go to FAULT (zero torque) and send EMCY ``code`` (0x2310: continuous overcurrent)."""
        with self.pair.lock:
            self.state = "FAULT"
            self.pair.hold_torque(self.joint, 0.0)
        self.node.emcy.send(code, register)
        self.emcy_sent += 1

    def drop_out(self, state: str = "SWITCH ON DISABLED") -> None:
        """Leave OPERATION ENABLED silently (e.g. the drive's own safe-torque-off input)."""
        with self.pair.lock:
            self.state = state
            self.pair.hold_torque(self.joint, 0.0)

    # --- CANopen callbacks (notifier thread) ----------------------------------------------
    def _on_read(self, index: int, subindex: int, od: object) -> int | None:
        if index == cia402.STATUSWORD:
            return _SW[self.state]
        if index == cia402.MODES_DISPLAY:
            return self.mode
        return None

    def _on_write(self, index: int, subindex: int, od: object, data: bytes) -> None:
        if index == cia402.MODES_OF_OPERATION:
            self.mode = int.from_bytes(data[:1], "little", signed=True)
        elif index == cia402.CONSUMER_HEARTBEAT and subindex == 1:
            value = int.from_bytes(data[:4], "little")
            with self.pair.lock:
                if self.heartbeat_producer:
                    self.network.unsubscribe(cia402.HEARTBEAT_BASE + self.heartbeat_producer,
                                             self._on_heartbeat)
                self.heartbeat_producer = (value >> 16) & 0x7F
                self.heartbeat_timeout_s = (value & 0xFFFF) * 1e-3
                self.heartbeat_at = None
                if self.heartbeat_producer and self.heartbeat_timeout_s > 0.0:
                    self.network.subscribe(cia402.HEARTBEAT_BASE + self.heartbeat_producer,
                                           self._on_heartbeat)

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        with self.pair.lock:
            self.heartbeats_received += 1
            self.heartbeat_at = self.pair.clock()

    def check_heartbeat(self, now: float) -> None:
        """The consumer heartbeat check at clock time ``now`` (the pair's monitor calls it)."""
        with self.pair.lock:
            if (self.heartbeat_at is None or self.heartbeat_timeout_s <= 0.0
                    or now - self.heartbeat_at <= self.heartbeat_timeout_s):
                return
            self.heartbeat_at = None  # monitoring resumes with the next heartbeat
            self.comm_loss_at = now
            code = self.node.sdo[cia402.ABORT_CONNECTION].raw
            if not self.enabled or code == 0:
                return
            self.state = _COMM_LOSS_STATE.get(code, "FAULT")
            self.comm_loss_state = self.state
            self.pair.hold_torque(self.joint, 0.0)
        try:
            self.node.emcy.send(cia402.EMCY_HEARTBEAT, 0x11)
            self.emcy_sent += 1
        except (can.CanError, RuntimeError):
            pass  # the bus is gone as well: the torque is off all the same

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        cmd, node = data[0], data[1]
        if node not in (0, self.node.id):
            return
        if cmd == 1:  # start: (re)read our PDO configuration from the object dictionary
            self.node.tpdo.read(from_od=False)
            self.node.rpdo.read(from_od=False)
            self._started = True
        elif cmd in (2, 128, 129, 130):
            self._started = False

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if not self._started:
            return
        pair = self.pair
        with pair.lock:
            pair.last_sync = pair.clock()
            self.sync_count += 1
            pair.advance_to(self.sync_count - 1)
            rpdo = self.node.rpdo[1]
            if rpdo.is_received:
                self._controlword(rpdo[cia402.CONTROLWORD].raw)
                permille = rpdo[cia402.TARGET_TORQUE].raw
            else:
                permille = 0
            torque_mode = self.mode in (4, 10)
            if not (self.enabled and torque_mode):
                permille = 0
            lim = self.node.sdo[cia402.MAX_TORQUE].raw
            permille = max(-lim, min(lim, permille))
            self.applied_permille.append(permille)
            pair.hold_torque(self.joint, self.scaling.torque_nm(permille))
            rig = pair.rig
            q, dq = rig.x[self.joint], rig.x[2 + self.joint]
            applied = rig.applied_nm[self.joint] if rig.enabled else 0.0
            values = {
                cia402.STATUSWORD: _SW[self.state],
                cia402.POSITION_ACTUAL: self.scaling.counts(q),
                cia402.VELOCITY_ACTUAL: self.scaling.velocity_units(dq),
                cia402.TORQUE_ACTUAL: self.scaling.permille(applied),
                cia402.MODES_DISPLAY: self.mode,
            }
        if self.mute:
            return
        for tpdo in self.node.tpdo.map.values():
            if not tpdo.enabled:
                continue
            for var in tpdo.map:
                if var.index in values:
                    var.raw = values[var.index]
            tpdo.transmit()

    def _controlword(self, cw: int) -> None:
        s = self.state
        if s == "FAULT":
            if cw & cia402.CW_FAULT_RESET and not self._last_cw & cia402.CW_FAULT_RESET:
                self.state = "SWITCH ON DISABLED"
        elif s == "QUICK STOP ACTIVE":
            if cw & 0x82 == 0x00:  # disable voltage (transition 12); no way back to enabled
                self.state = "SWITCH ON DISABLED"
        elif cw & 0x82 == 0x00 or cw & 0x86 == 0x02:  # disable voltage / quick stop
            self.state = "SWITCH ON DISABLED"
        elif cw & 0x87 == 0x06:  # shutdown
            self.state = "READY TO SWITCH ON"
        elif cw & 0x8F == 0x07:  # switch on (or disable operation)
            if s in ("READY TO SWITCH ON", "OPERATION ENABLED", "SWITCHED ON"):
                self.state = "SWITCHED ON"
        elif cw & 0x8F == 0x0F:  # enable operation
            if s in ("SWITCHED ON", "OPERATION ENABLED"):
                self.state = "OPERATION ENABLED"
        self._last_cw = cw


class DrivePairSimulator:
    """Both joints' drives on python-can buses (one canopen Network per channel).

    Parameters
    ----------
    config : ``backend.can`` gives node ids and channels, ``backend.drive`` the scaling,
        ``backend.sim`` and the plant the simulated arm.
    bus_factory : makes the simulator's own bus for a channel; default the python-can
        ``virtual`` interface (in-process, nothing leaves the machine).
    comm_timeout_s : optional vendor-style SYNC monitoring, on top of the standard heartbeat
        consumer the master configures: an enabled drive that sees no SYNC for this long
        goes to FAULT with zero torque and sends EMCY 0x8130. None (default): off, as on a
        drive nobody configured so.
    clock : the drives' own monotonic clock [s] for the heartbeat and SYNC monitors; tests
        inject one to step it.
    """

    def __init__(self, config: BridgeConfig,
                 bus_factory: Callable[[str], can.BusABC] | None = None,
                 comm_timeout_s: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.comm_timeout_s = comm_timeout_s
        self.clock = clock
        #: Monitor passes so far (a test waits for it to grow after stepping the clock).
        self.watch_checks = 0
        self.last_sync = clock()
        self._stop = threading.Event()
        self._monitor: threading.Thread | None = None
        self.rig = SimulatedRig(config.build_plant(), config.sim, config.drive, config.period_s)
        self.lock = threading.RLock()
        self._factory = bus_factory or (lambda ch: can.Bus(interface="virtual", channel=ch))
        self.networks: dict[str, canopen.Network] = {}
        self.drives: list[SimulatedDrive] = []
        self._torque = [0.0, 0.0]

    def start(self) -> DrivePairSimulator:
        cc = self.config.can
        for joint in range(2):
            ch = cc.channels[joint]
            if ch not in self.networks:
                net = canopen.Network(self._factory(ch))
                net.connect()
                self.networks[ch] = net
            self.drives.append(SimulatedDrive(self, joint, self.networks[ch], cc.node_ids[joint]))
        self._monitor = threading.Thread(target=self._watch, name="cia402-sim-watch",
                                         daemon=True)
        self._monitor.start()
        return self

    def _watch(self) -> None:
        while not self._stop.wait(POLL_S):
            now = self.clock()
            for d in self.drives:
                d.check_heartbeat(now)
            if self.comm_timeout_s is not None and now - self.last_sync > self.comm_timeout_s:
                for d in self.drives:
                    if d.enabled:
                        try:
                            d.inject_fault(cia402.EMCY_HEARTBEAT, 0x11)
                        except (can.CanError, RuntimeError):
                            d.drop_out("FAULT")
            self.watch_checks += 1

    def stop(self) -> None:
        self._stop.set()
        if self._monitor is not None:
            self._monitor.join(timeout=1.0)
        for net in self.networks.values():
            try:
                net.disconnect()
            except (can.CanError, RuntimeError):
                pass
        self.networks.clear()

    def __enter__(self) -> DrivePairSimulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def hold_torque(self, joint: int, tau_nm: float) -> None:
        """Torque joint ``joint`` applies from now on (called under :attr:`lock`)."""
        self._torque[joint] = tau_nm
        self.rig.set_enabled(any(d.enabled for d in self.drives))
        self.rig.set_torque(self._torque[0], self._torque[1])

    def advance_to(self, cycle: int) -> None:
        """Step the rig up to ``cycle`` (no-op if it is there already)."""
        while self.rig.cycle < cycle:
            self.rig.step()
