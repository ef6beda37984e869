"""The simulated rig: the true arm (Plant, eq 7) behind simulated drives.

Shared by the sim backend and the device simulators so every backend moves the same arm.
With all realism off (no quantisation, saturation, friction, delay), one cycle is exactly
``Plant.rk4_step`` applied ``substeps`` times with the commanded torque held: the plant
kernel ``plant.held_steps``, compiled (loaded by :func:`contour_control.jit.warm_up` when
the rig is built).
"""

from __future__ import annotations

from collections import deque

from contour_control.jit import warm_up
from contour_control.model.plant import Plant, State, held_steps
from hardware_bridge.config import DriveConfig, SimConfig
from hardware_bridge.protocol import JointScaling, scalings


class SimulatedRig:
    """Plant + drive model, advanced by whole control cycles.

    Parameters
    ----------
    plant : the true arm, uncertainty and fault (eq 7).
    sim : realism switches, initial state, RK4 substeps per cycle.
    drive : transmission and encoder (quantisation, saturation at the drives' limit).
    period_s : one control cycle [s].
    """

    def __init__(self, plant: Plant, sim: SimConfig, drive: DriveConfig, period_s: float):
        self.plant = plant
        self.sim = sim
        self.drive = drive
        self.period_s = period_s
        self.h_s = period_s / sim.substeps
        self.scaling: tuple[JointScaling, JointScaling] = scalings(drive)
        self._limit = drive.max_joint_torque_nm
        warm_up()
        self.reset()

    def reset(self) -> None:
        q, dq = self.sim.initial_position_rad, self.sim.initial_velocity_rad_s
        self.x: State = (q[0], q[1], dq[0], dq[1])
        self.cycle = 0
        self._t0 = 0.0
        self._c0 = 0
        self.enabled = False
        self.command_nm: tuple[float, float] = (0.0, 0.0)
        self.applied_nm: tuple[float, float] = (0.0, 0.0)
        self._queue: deque[tuple[float, float]] = deque(
            [(0.0, 0.0)] * self.sim.actuation_delay_cycles
        )
        self._last_counts = self.counts()
        self._measured_velocity = (self.x[2], self.x[3]) if not self.sim.quantize_encoder else (
            0.0, 0.0)

    @property
    def t(self) -> float:
        """Simulated time at the current cycle [s]."""
        return self._t0 + (self.cycle - self._c0) * self.period_s

    def set_period(self, period_s: float) -> None:
        """Cycles from now on last ``period_s`` [s] (a drive's new SYNC period, 0x1006); the
        time reached so far stays."""
        self._t0 = self.t
        self._c0 = self.cycle
        self.period_s = period_s
        self.h_s = period_s / self.sim.substeps

    def set_enabled(self, on: bool) -> None:
        self.enabled = on
        if not on:
            self.command_nm = (0.0, 0.0)
            for i in range(len(self._queue)):
                self._queue[i] = (0.0, 0.0)

    def set_torque(self, tau1: float, tau2: float) -> None:
        """The joint torque command held from now on (ignored while disabled)."""
        if self.enabled:
            self.command_nm = (tau1, tau2)

    def _actuator(self) -> tuple[float, float]:
        tau = self.command_nm if self.enabled else (0.0, 0.0)
        if self._queue:
            self._queue.append(tau)
            tau = self._queue.popleft()
        if self.sim.saturate_torque:
            l1, l2 = self._limit
            tau = (min(l1, max(-l1, tau[0])), min(l2, max(-l2, tau[1])))
        return tau

    def step(self) -> None:
        """Advance one control cycle with the torque held (zero-order hold)."""
        tau1, tau2 = self._actuator()
        n = self.sim.substeps
        applied = (0.0, 0.0)
        if not self.enabled and self.sim.brake_when_disabled:
            self.x = (self.x[0], self.x[1], 0.0, 0.0)
        else:
            fc, fv = self.sim.friction_coulomb_nm, self.sim.friction_viscous_nm_s_per_rad
            x = self.x
            q1, q2, w1, w2, a1, a2 = held_steps(
                self.plant.vector, self._t0, (self.cycle - self._c0) * n, n, self.h_s, x[0],
                x[1], x[2], x[3], tau1, tau2, fc[0], fc[1], fv[0], fv[1])
            self.x = (q1, q2, w1, w2)
            if self.enabled:
                applied = (a1, a2)
        self.applied_nm = applied
        self.cycle += 1
        if self.sim.quantize_encoder:
            c = self.counts()
            s1, s2 = self.scaling
            dc1, dc2 = c[0] - self._last_counts[0], c[1] - self._last_counts[1]
            self._last_counts = c
            self._measured_velocity = (s1.polarity * dc1 * s1.rad_per_count / self.period_s,
                                       s2.polarity * dc2 * s2.rad_per_count / self.period_s)

    def counts(self) -> tuple[int, int]:
        """Encoder counts of the true joint angles."""
        s1, s2 = self.scaling
        return s1.counts(self.x[0]), s2.counts(self.x[1])

    def measure(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(position, velocity) as the sim backend reports them.

        Without quantisation: the true state. With it: the encoder count converted back and
        the velocity as the count difference over the last cycle, as a motion card does.
        """
        if not self.sim.quantize_encoder:
            return (self.x[0], self.x[1]), (self.x[2], self.x[3])
        c = self._last_counts
        s1, s2 = self.scaling
        return (s1.position_rad(c[0]), s2.position_rad(c[1])), self._measured_velocity

