"""The CCC gain design rule: contour-loop bandwidth and damping to Kp, Kd (docs/model.md,
section 5.2).

Along the path normal n the arm, its joint loop and the compensation form one second-order
loop in the contour error eps. Linearised at e = 0 (the arm on its reference), with
C = n^T J (eq 46) and v = J^-1 n (the joint motion that moves the end effector one metre
along n, C v = 1):

    eps'' + (a_d + Kd / m_n) eps' + (a_k + Kp / m_n) eps = 0     (forms torque, torque_unintegrated)
    eps'' + (1 + k) (a_d eps' + a_k eps) = 0                     (form reference)

* m_n = 1 / (C M^-1 C^T) [kg], the effective inertia along the normal: a force F along n,
  applied as the torque C^T F (eq 42), accelerates the end effector along n by F / m_n;
* a_d = C M^-1 D v [1/s] and a_k = C M^-1 K v [1/s^2], the joint loop's damping and stiffness
  along the normal, from its linearisation tau = -D de - K e at e = 0 (:func:`joint_loop`).

The compensation is designed at the lightest point of the path, m_ref = min m_n, as a PD of
natural frequency omega and damping zeta: Kp = m_ref omega^2, Kd = 2 zeta omega m_ref (where m_n
is larger the contour loop is slower: omega sqrt(m_ref / m_n)). Its bound is the loop's
stability as the controller runs it (:func:`loop_radius`): sampled with zero-order hold over
the control period and the file's command delay, or integrated by RK4 with the controller at
every stage (continuous mode). The recommendation keeps a gain margin of 2 (the loop stays
stable at twice the compensation gains, or twice the reference gain k) at every point of the
path. The contour force bound is the torque the planned motion leaves unused
(:func:`torque_headroom`).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from contour_control.contour import contour_error_row, coupling_gains
from contour_control.control.cross_coupling import CrossCouplingGains
from contour_control.control.factory import JOINT_CONTROLLERS, ControllerConfig
from contour_control.control.sliding_surface import surface
from contour_control.control.smc_terms import equivalent_control
from contour_control.model.two_link import CORIOLIS_VARIANTS, TwoLinkParams, inertia, jacobian
from contour_control.params import Config, load_config
from contour_control.planning.trajectory import PROFILES
from contour_control.reference import DQ1, DQ2, Q1, Q2, X, Y
from contour_control.runs import trajectory_for
from contour_control.simulation import reference_grid

GAIN_MARGIN = 2.0
"""The recommended gains keep the loop stable at this multiple of themselves."""
STABLE_RADIUS = 1.0 - 1e-9
"""A loop is stable when every eigenvalue of its one-step map lies inside this radius."""
DESIGN_SAMPLES = 4000
"""The path is checked at the control period, or at this many points when that is more (the
continuous mode's 1e-5 s step): the effective inertia changes on the path's own time scale."""
OMEGA_SPAN = (1e-3, 10.0)
"""The bandwidths searched, as omega times the loop's step [-]."""
REFERENCE_GAIN_SPAN = (1e-6, 100.0)
"""The reference gains k searched [-] (100: ``ccc.reference_gain``'s bound)."""


def joint_loop(controller: ControllerConfig, law: str) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """The joint controller ``law`` linearised at e = 0 as tau = -D de - K e with
    D = M diag(lam) + diag(dd) and K = diag(kk): returns (lam [1/s], dd [N m s/rad],
    kk [N m/rad]) per joint.

    PID (eq 10): lam = 0, dd = Kd, kk = Kp (the integral is slow next to the sampling and is
    left out). NTSMC and ANTSMC (eqs 11, 17, 21, 26): u_eq = M (qdd_d - n) with n = lam de, and
    the reaching term k (s|s| + s) ~ k s with s = de + lam e, so D = M lam + k, K = k lam, where
    lam is the surface's slope at e = 0 (eq 11 with its continuation) and k = ||K||_max +
    upsilon (NTSMC) or upsilon (ANTSMC, with k-hat = upsilon; ``estimate_norm`` adds ||K-hat||
    to it, which this leaves out).
    """
    if law == "pid":
        pid = controller.pid
        return np.zeros(2), np.array(pid.kd, dtype=float), np.array(pid.kp, dtype=float)
    sf = controller.surface
    a = sf.alpha / sf.beta
    lam = np.array([surface(sf.c1[i], sf.c2[i], a, sf.eta[i], sf.singularity_threshold_rad,
                            0.0, 1.0)[1] for i in range(2)])
    k = np.array(controller.switching.upsilon, dtype=float)
    if law == "ntsmc":
        k = k + controller.ntsmc.uncertainty_bound_nm
    return lam, k, k * lam


@dataclass(frozen=True)
class PathLoops:
    """The arm, its joint loop and the compensation's geometry at each reference sample
    (module docstring), as arrays over the samples."""

    t_s: np.ndarray
    inverse_inertia: np.ndarray
    """M^-1 of the controller's model, (n, 2, 2) [1/(kg m^2)]."""
    damping: np.ndarray
    """D of :func:`joint_loop`, (n, 2, 2) [N m s/rad]."""
    stiffness: np.ndarray
    """K of :func:`joint_loop`, (n, 2, 2) [N m/rad]."""
    coupling_m_per_rad: np.ndarray
    """C = n^T J (eq 46), (n, 2) [m/rad]."""
    normal_joint_rad_per_m: np.ndarray
    """v = J^-1 n, (n, 2) [rad/m]."""

    @property
    def inertia_kg(self) -> np.ndarray:
        """m_n = 1 / (C M^-1 C^T), the effective inertia along the normal, (n,) [kg]."""
        c = self.coupling_m_per_rad
        return 1.0 / np.einsum("ni,nij,nj->n", c, self.inverse_inertia, c)

    def torque_form(self, kp: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, A_k) of the loop e'' = -A_d e' - A_k e with the contour PD (kp [N/m],
        kd [N s/m]) added as the torque -C^T (kp C e + kd C e') (eqs 42, 45): A_d =
        M^-1 (D + kd C^T C), A_k = M^-1 (K + kp C^T C), (n, 2, 2)."""
        cc = np.einsum("ni,nj->nij", self.coupling_m_per_rad, self.coupling_m_per_rad)
        return (self.inverse_inertia @ (self.damping + kd * cc),
                self.inverse_inertia @ (self.stiffness + kp * cc))

    def reference_form(self, k: float) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, A_k) with the joint reference corrected by k eps v: the joint loop acts on
        e' = (I + k v C) e, so A_d = M^-1 D (I + k v C), A_k = M^-1 K (I + k v C)."""
        vc = np.eye(2) + k * np.einsum("ni,nj->nij", self.normal_joint_rad_per_m,
                                       self.coupling_m_per_rad)
        return (self.inverse_inertia @ self.damping @ vc,
                self.inverse_inertia @ self.stiffness @ vc)


def path_loops(rows: np.ndarray, model: TwoLinkParams, controller: ControllerConfig,
               law: str) -> PathLoops:
    """:class:`PathLoops` at reference rows ``rows`` for the controller's ``model`` and its
    joint controller ``law`` (:func:`joint_loop`)."""
    lam, dd, kk = joint_loop(controller, law)
    n = len(rows)
    minv = np.empty((n, 2, 2))
    damping = np.empty((n, 2, 2))
    c = np.empty((n, 2))
    v = np.empty((n, 2))
    for i, r in enumerate(rows):
        m11, m12, m22 = inertia(model, r[Q2])
        mass = np.array([[m11, m12], [m12, m22]])
        jac = np.array(jacobian(model, r[Q1], r[Q2])).reshape(2, 2)
        _, nx, ny = contour_error_row(r[X], r[Y], r)
        minv[i] = np.linalg.inv(mass)
        damping[i] = mass * lam + np.diag(dd)
        c[i] = coupling_gains(tuple(jac.ravel()), nx, ny)
        v[i] = np.linalg.solve(jac, [nx, ny])
    return PathLoops(rows[:, 0].copy(), minv, damping, np.broadcast_to(np.diag(kk), (n, 2, 2)),
                     c, v)


def sampled_radius(damping: np.ndarray, stiffness: np.ndarray, period_s: float,
                   delay_s: float) -> np.ndarray:
    """Spectral radius of the sampled loop e'' = u, u = -(A_d e' + A_k e) computed at each
    sample and held (zero-order hold) from ``delay_s`` after it, one value per sample:
    ``damping`` A_d and ``stiffness`` A_k are (n, d, d) (or (n,) for d = 1) [1/s, 1/s^2];
    stable below 1.

    Delay-free and for d = 1 the map is [[1 - p/2, T (1 - q/2)], [-p/T, 1 - q]] with
    q = A_d T, p = A_k T^2, stable for 0 < p < 2 q and q < 2 (Jury; docs/model.md)."""
    ad, ak = _matrices(damping), _matrices(stiffness)
    n, d, _ = ad.shape
    t = period_s
    m = math.floor(delay_s / t + 1e-9)
    f = max(0.0, delay_s - m * t)
    if f < 1e-12 * t:
        f = 0.0
    size = d * (3 + m)  # e, e', u_{k-1} .. u_{k-m-1}

    def command(j: int) -> np.ndarray:
        """The rows (on the state at step k) of the command u_{k-j}, (n, d, size)."""
        row = np.zeros((n, d, size))
        if j == 0:
            row[:, :, :d] = -ak
            row[:, :, d:2 * d] = -ad
        else:
            row[:, :, d * (1 + j):d * (2 + j)] = np.eye(d)
        return row

    early, late = command(m + 1), command(m)  # acting over [0, f) and [f, T)
    eye = np.eye(d)
    a = np.zeros((n, size, size))
    a[:, :d] = (f * t - 0.5 * f * f) * early + 0.5 * (t - f) ** 2 * late
    a[:, :d, :d] += eye
    a[:, :d, d:2 * d] += t * eye
    a[:, d:2 * d] = f * early + (t - f) * late
    a[:, d:2 * d, d:2 * d] += eye
    for j in range(m + 1):
        a[:, d * (2 + j):d * (3 + j)] = command(j)
    return np.abs(np.linalg.eigvals(a)).max(axis=1)


def rk4_radius(damping: np.ndarray, stiffness: np.ndarray, step_s: float) -> np.ndarray:
    """Spectral radius of one RK4 step of e'' + A_d e' + A_k e = 0 with the controller at
    every stage (continuous mode): max |R(h lambda)| over the eigenvalues lambda of
    [[0, I], [-A_k, -A_d]], R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 [-]."""
    ad, ak = _matrices(damping), _matrices(stiffness)
    n, d, _ = ad.shape
    a = np.zeros((n, 2 * d, 2 * d))
    a[:, :d, d:] = np.eye(d)
    a[:, d:, :d] = -ak
    a[:, d:, d:] = -ad
    z = step_s * np.linalg.eigvals(a)
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24).max(axis=1)


def _matrices(x: np.ndarray) -> np.ndarray:
    """(n, d, d) from (n, d, d), or (n, 1, 1) from (n,) or a number."""
    x = np.asarray(x, dtype=float)
    return x if x.ndim == 3 else np.atleast_1d(x).reshape(-1, 1, 1)


@dataclass(frozen=True)
class LoopTiming:
    """How the controller runs: sampled with ``period_s`` and ``delay_s``, or continuous
    (RK4 step ``period_s``)."""

    continuous: bool
    period_s: float
    delay_s: float

    @classmethod
    def of(cls, config: Config, delay_s: float | None = None) -> LoopTiming:
        sim = config.simulation
        if sim.mode == "continuous":
            return cls(True, sim.integration_step_s, 0.0)
        return cls(False, sim.control_period_s,
                   sim.command_delay_s if delay_s is None else delay_s)

    def radius(self, damping: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
        """:func:`rk4_radius` or :func:`sampled_radius` of this timing."""
        if self.continuous:
            return rk4_radius(damping, stiffness, self.period_s)
        return sampled_radius(damping, stiffness, self.period_s, self.delay_s)


def torque_form_stable(loops: PathLoops, timing: LoopTiming, kp: float, kd: float) -> bool:
    """Whether the loop of the torque forms with gains (kp [N/m], kd [N s/m]) is stable at
    every sample."""
    return bool(np.all(timing.radius(*loops.torque_form(kp, kd)) < STABLE_RADIUS))


def reference_form_stable(loops: PathLoops, timing: LoopTiming, k: float) -> bool:
    """Whether the loop of the reference form with gain k is stable at every sample."""
    return bool(np.all(timing.radius(*loops.reference_form(k)) < STABLE_RADIUS))


def largest_stable(stable: Callable[[float], bool], lo: float, hi: float,
                   iterations: int = 30) -> float:
    """The largest x in [lo, hi] with ``stable(x)`` by bisection on log x (stability assumed
    to hold below the bound and fail above it); 0 if ``stable(lo)`` fails, hi if stable(hi)."""
    if not stable(lo):
        return 0.0
    if stable(hi):
        return hi
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class GainDesign:
    """The recommended CCC gains of one parameter file (see the module docstring)."""

    law: str
    path: str
    timing: LoopTiming
    damping: float
    inertia_kg: tuple[float, float, float]
    """m_n along the path: minimum, median, maximum [kg]."""
    lightest_t_s: float
    joint_stable: bool
    """The joint loop alone is stable along the normal (else nothing can be recommended)."""
    omega_bound: float
    """Largest contour-loop bandwidth at the lightest point that is stable [rad/s]."""
    omega: float
    """The bandwidth the gains are designed for [rad/s]."""
    limited_by: str
    kp: float
    kd: float
    headroom_nm: tuple[float, float]
    """Torque limit minus the torque the planned motion needs, per joint [N m]."""
    force_limit_n: float
    reference_gain_bound: float
    """Largest stable reference gain k of the reference form (100: the search's end) [-]."""
    reference_gain: float
    """The recommended k, stable at twice itself [-]."""
    correction_limit_m: float


def schema_bound(name: str) -> float:
    """The upper bound of parameter ``ccc.<name>`` in the schema."""
    rule = next(f for f in fields(CrossCouplingGains) if f.name == name).metadata["param"]
    return float(rule.le)


def design_gains(config: Config, path: str | None = None, damping: float = 0.7,
                 bandwidth: float | None = None, delay_s: float | None = None,
                 law: str | None = None) -> GainDesign:
    """The CCC gains of ``config`` on ``path`` (default the file's ``planner.profile``) for
    contour-loop damping ``damping`` and bandwidth ``bandwidth`` [rad/s] (default: the
    largest with the gain margin), the sampled loop with ``delay_s`` (default the file's
    ``simulation.command_delay_s``), around joint controller ``law`` (default the file's
    ``controller.type`` without ``ccc_``)."""
    path = path or config.planner.planner.profile
    law = law or config.controller.type.removeprefix("ccc_")
    if law not in JOINT_CONTROLLERS:
        raise ValueError(f"law must be one of {JOINT_CONTROLLERS}, got {law!r}")
    if not 0.0 < damping <= 10.0:
        raise ValueError(f"damping must be in (0, 10], got {damping}")
    if bandwidth is not None and not 0.0 < bandwidth <= 1e6:
        raise ValueError(f"bandwidth must be in (0, 1e6] rad/s, got {bandwidth}")
    timing = LoopTiming.of(config, delay_s)
    sim = config.simulation
    spacing = max(timing.period_s, sim.duration_s / DESIGN_SAMPLES)
    rows = reference_grid(trajectory_for(config, path), spacing,
                          int(sim.duration_s / spacing) + 1)
    loops = path_loops(rows, config.control_model, config.controller, law)
    m = loops.inertia_kg
    light = int(np.argmin(m))
    m_ref = float(m[light])

    def gains(omega: float, factor: float = 1.0) -> tuple[float, float]:
        return factor * m_ref * omega * omega, factor * 2.0 * damping * omega * m_ref

    step = timing.period_s
    lo, hi = OMEGA_SPAN[0] / step, OMEGA_SPAN[1] / step
    joint_stable = torque_form_stable(loops, timing, 0.0, 0.0)
    bound = largest_stable(lambda w: torque_form_stable(loops, timing, *gains(w)), lo, hi)
    margin = largest_stable(
        lambda w: torque_form_stable(loops, timing, *gains(w, GAIN_MARGIN)), lo, hi)
    if bandwidth is not None and bandwidth <= margin:
        omega, limited_by = bandwidth, "the requested bandwidth"
    else:
        omega = margin
        limited_by = (f"the {'RK4 step' if timing.continuous else 'sampling'} bound with "
                      f"gain margin {GAIN_MARGIN:g} at t = {loops.t_s[light]:.3f} s "
                      f"(m_n = {m_ref:.3g} kg)")
        if bandwidth is not None:
            limited_by += f"; {bandwidth:g} rad/s was asked for"
    schema_omega = min(math.sqrt(schema_bound("kp") / m_ref),
                       schema_bound("kd") / (2.0 * damping * m_ref))
    if omega > schema_omega:
        omega = schema_omega
        limited_by = (f"the parameter bounds ccc.kp <= {schema_bound('kp'):g} N/m, "
                      f"ccc.kd <= {schema_bound('kd'):g} N s/m")
    kp, kd = gains(omega)
    k_bound = largest_stable(lambda k: reference_form_stable(loops, timing, k),
                             *REFERENCE_GAIN_SPAN)
    k_margin = largest_stable(
        lambda k: reference_form_stable(loops, timing, GAIN_MARGIN * k), *REFERENCE_GAIN_SPAN)
    headroom = torque_headroom(config, rows)
    force = min(h / float(np.abs(loops.coupling_m_per_rad[:, i]).max())
                for i, h in enumerate(headroom))
    kv = np.einsum("nij,nj->ni", loops.stiffness, loops.normal_joint_rad_per_m)
    correction = min(h / float(np.abs(kv[:, i]).max()) for i, h in enumerate(headroom))
    return GainDesign(
        law=law, path=path, timing=timing, damping=damping,
        inertia_kg=(m_ref, float(np.median(m)), float(m.max())),
        lightest_t_s=float(loops.t_s[light]),
        joint_stable=joint_stable, omega_bound=bound,
        omega=omega, limited_by=limited_by, kp=kp, kd=kd, headroom_nm=headroom,
        force_limit_n=min(force, schema_bound("force_limit_n")),
        reference_gain_bound=k_bound, reference_gain=k_margin,
        correction_limit_m=min(correction, schema_bound("correction_limit_m")))


def planned_torque(rows: np.ndarray, model: TwoLinkParams, variant: str) -> np.ndarray:
    """The torque the planned motion needs on the controller's ``model``, inverse dynamics
    M qdd_d + C(q_d, dq_d) dq_d + G(q_d) (eq 43, Coriolis ``variant``) at each reference row,
    (n, 2) [N m]."""
    index = CORIOLIS_VARIANTS.index(variant)
    out = np.empty((len(rows), 2))
    for i, r in enumerate(rows):  # eq (17)'s u_eq on the reference: s = 0, dq = dq_d
        out[i] = equivalent_control(model, index, r[Q1], r[Q2], r[DQ1], r[DQ2], r,
                                    0.0, 0.0, 0.0, 0.0)[:2]
    return out


def torque_headroom(config: Config, rows: np.ndarray) -> tuple[float, float]:
    """The torque limit minus the largest torque the planned motion needs on the controller's
    model (:func:`planned_torque`), per joint [N m] (at least 0): what the compensation may
    use while the joint controller carries the motion (the disturbances it rejects are not
    in the plan, and are left to it)."""
    need = np.abs(planned_torque(rows, config.control_model,
                                 config.controller.model_coriolis)).max(axis=0)
    limit = config.torque_limit_nm
    return tuple(max(0.0, float(limit[i] - need[i])) for i in range(2))


def format_design(design: GainDesign, source: str) -> str:
    """The design as a user reads it: the loop, the inertia along the normal, the gains with
    the bound that limits them, and the ``ccc`` section to paste into the file."""
    d = design
    t = d.timing
    loop = (f"continuous, RK4 step {t.period_s:g} s" if t.continuous else
            f"sampled, period {1e3 * t.period_s:g} ms, command delay {1e3 * t.delay_s:g} ms")
    lo, mid, hi = d.inertia_kg
    lines = [
        f"CCC gain design for {source}: joint controller {d.law}, {d.path} path",
        f"loop: {loop}",
        f"effective inertia along the path normal, m_n = 1 / (C M^-1 C^T): min {lo:.3g} kg "
        f"(t = {d.lightest_t_s:.3f} s), median {mid:.3g} kg, max {hi:.3g} kg",
    ]
    if not d.joint_stable:
        lines.append("the joint loop alone is unstable along the path normal at this "
                     "timing: no compensation gains can be recommended")
        return "\n".join(lines)
    lines += [
        f"contour loop of the torque forms: damping {d.damping:g}, bandwidth {d.omega:.4g} "
        f"rad/s (stable up to {d.omega_bound:.4g} rad/s at m_n = {lo:.3g} kg)",
        f"  limited by {d.limited_by}",
        _row("ccc.kp", d.kp, "N/m", "Kp = m_n omega^2"),
        _row("ccc.kd", d.kd, "N s/m", "Kd = 2 zeta omega m_n"),
        _row("ccc.force_limit_n", d.force_limit_n, "N",
             f"torque headroom [{d.headroom_nm[0]:.3g}, {d.headroom_nm[1]:.3g}] N m "
             "over max |C_i|"),
        f"reference form: k stable up to {d.reference_gain_bound:.4g}"
        + (" (the search's end)" if d.reference_gain_bound >= REFERENCE_GAIN_SPAN[1] else ""),
        _row("ccc.reference_gain", d.reference_gain, "", f"gain margin {GAIN_MARGIN:g}"),
        _row("ccc.correction_limit_m", d.correction_limit_m, "m",
             "torque headroom over max |K v_i|"),
        "the ccc section, rounded (every form; ccc.form chooses):",
        f"    ccc: {{kp: {d.kp:.3g}, kd: {d.kd:.3g}, force_limit_n: {d.force_limit_n:.3g}, "
        f"reference_gain: {d.reference_gain:.3g}, correction_limit_m: "
        f"{d.correction_limit_m:.3g}}}",
    ]
    return "\n".join(lines)


def _row(name: str, value: float, unit: str, note: str) -> str:
    return f"  {name:<24} {value:11.4g} {unit:<6} {note}"


def main(argv: list[str]) -> int:
    """``contour-sim ccc-gains ARGS``: print the design; exit status 0, 1 when the joint loop
    alone is unstable (nothing to recommend)."""
    p = argparse.ArgumentParser(prog="contour-sim ccc-gains",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True)
    p.add_argument("--path", choices=PROFILES, default=None,
                   help="the path to design on (default: the file's planner.profile)")
    p.add_argument("--controller", choices=JOINT_CONTROLLERS, default=None,
                   help="the joint controller (default: the file's controller.type)")
    p.add_argument("--damping", type=float, default=0.7,
                   help="damping ratio of the contour loop (default 0.7)")
    p.add_argument("--bandwidth", type=float, default=None,
                   help="contour-loop bandwidth [rad/s] (default: the largest with the "
                   "gain margin)")
    p.add_argument("--delay", type=float, default=None,
                   help="sample -> torque delay [s] (default: simulation.command_delay_s)")
    args = p.parse_args(argv)
    config = load_config(args.config)
    try:
        design = design_gains(config, args.path, args.damping, args.bandwidth, args.delay,
                              args.controller)
    except ValueError as exc:
        p.error(str(exc))
    print(format_design(design, args.config))
    return 0 if design.joint_stable else 1
