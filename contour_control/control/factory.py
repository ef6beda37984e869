"""The controller as one law over one gains vector: its layout, the law, and the handle.

:data:`CONTROLLER` lays a controller out as a float64 vector: which law (PID, NTSMC, ANTSMC),
whether the CCC layer is on, the model's Coriolis variant, every gain group and the
controller's model arm. :func:`law` (continuous form: torque and state rate),
:func:`constrain` (projection of the state) and :func:`sampled_step` (one sampled step) are
the kernels every caller runs: the single run, the campaign batch, the nodes' ControlCore and
the composed loop; :func:`table_step` is the nodes' step on a reference table, in one call.
:class:`Controller` is the Python handle: the gains vector and the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contour_control.contour import monitor
from contour_control.control.antsmc import (
    ANTSMC,
    ANTSMCGains,
    antsmc_constrain,
    antsmc_law,
)
from contour_control.control.base import Vec2
from contour_control.control.cross_coupling import (
    CCC,
    FORM,
    REFERENCE_FORM,
    UNINTEGRATED_FORM,
    CrossCouplingGains,
    contour_torque,
    corrected_reference,
)
from contour_control.control.ntsmc import NTSMC, NTSMCGains, ntsmc_law
from contour_control.control.pid import PID, PIDGains, pid_constrain, pid_law
from contour_control.control.smc_terms import (
    SURFACE,
    SWITCHING,
    SurfaceGains,
    SwitchingGains,
)
from contour_control.jit import njit
from contour_control.model.two_link import (
    ARM_SIZE,
    CORIOLIS_VARIANTS,
    TwoLinkParams,
    arm_at,
)
from contour_control.packing import Struct
from contour_control.reference import lookup
from contour_control.schema import param, scale_torque_gains

JOINT_CONTROLLERS = ("pid", "ntsmc", "antsmc")
CONTROLLER_TYPES = JOINT_CONTROLLERS + tuple(f"ccc_{name}" for name in JOINT_CONTROLLERS)
PAPER_CONTROLLERS = ("pid", "ntsmc", "antsmc", "ccc_antsmc")
"""The four rows of the paper's Tables 1 and 2, in order."""
LABELS = {name: name.upper().replace("CCC_", "CCC-") for name in CONTROLLER_TYPES}
"""The paper's name of each controller type (``ccc_antsmc``: CCC-ANTSMC), for tables and
figures."""
PID_LAW = JOINT_CONTROLLERS.index("pid")
NTSMC_LAW = JOINT_CONTROLLERS.index("ntsmc")
ANTSMC_LAW = JOINT_CONTROLLERS.index("antsmc")


@dataclass(frozen=True, slots=True)
class ControllerSelection:
    """``controller``: which law runs, the model it uses, and the unit of the gains."""

    type: str = param(doc="the control law; ccc_<law> adds the contour compensation "
                      "(eqs 41-46, in the form ccc.form)", choices=CONTROLLER_TYPES)
    model_coriolis: str = param("textbook", doc="Coriolis form of the controller's model",
                                choices=CORIOLIS_VARIANTS, eq="43")
    gain_scale_nm_per_unit: float = param(
        1.0, doc="N m per unit of the torque-producing gains (the experiment gains are in "
        "the rig's command units: measure it, docs/hardware.md)", unit="N m/unit",
        ge=1e-6, le=1e6)


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """Every controller's gains, torque-producing ones in N m; ``type`` picks the law."""

    type: str
    model_coriolis: str
    pid: PIDGains
    surface: SurfaceGains
    switching: SwitchingGains
    ntsmc: NTSMCGains
    antsmc: ANTSMCGains
    ccc: CrossCouplingGains

    @classmethod
    def from_groups(cls, selection: ControllerSelection, pid: PIDGains,
                    surface: SurfaceGains, switching: SwitchingGains, ntsmc: NTSMCGains,
                    antsmc: ANTSMCGains, ccc: CrossCouplingGains) -> ControllerConfig:
        """The configuration of the parameter groups as written in the file: every
        ``torque`` gain multiplied by ``controller.gain_scale_nm_per_unit``."""
        k = selection.gain_scale_nm_per_unit
        return cls(selection.type, selection.model_coriolis, scale_torque_gains(pid, k),
                   surface, scale_torque_gains(switching, k), ntsmc,
                   scale_torque_gains(antsmc, k), scale_torque_gains(ccc, k))


CONTROLLER = Struct((
    ("law", 1),
    ("ccc_on", 1),
    ("model_coriolis", 1),
    ("pid", PID),
    ("surface", SURFACE),
    ("switching", SWITCHING),
    ("ntsmc", NTSMC),
    ("antsmc", ANTSMC),
    ("ccc", CCC),
    ("model", ARM_SIZE),
))
"""The gains vector: the joint law (index of ``JOINT_CONTROLLERS``), CCC on (1) or off (0),
the model's Coriolis variant (index of ``CORIOLIS_VARIANTS``), the gain groups in their
layouts, and the controller's model arm (``TwoLinkParams`` fields)."""
(G_LAW, G_CCC_ON, G_CORIOLIS, G_PID, G_SURFACE, G_SWITCHING, G_NTSMC, G_ANTSMC, G_CCC,
 G_MODEL) = CONTROLLER.slots("law", "ccc_on", "model_coriolis", "pid", "surface", "switching",
                             "ntsmc", "antsmc", "ccc", "model")


def gains_vector(config: ControllerConfig, model: TwoLinkParams,
                 controller_type: str | None = None) -> np.ndarray:
    """The gains vector (:data:`CONTROLLER`) of ``controller_type`` (default ``config.type``)
    with the configuration's gains and the controller's ``model`` arm."""
    name = config.type if controller_type is None else controller_type
    if name not in CONTROLLER_TYPES:
        raise ValueError(f"controller type must be one of {CONTROLLER_TYPES}, got {name!r}")
    return np.array(CONTROLLER.pack({
        "law": [JOINT_CONTROLLERS.index(name.removeprefix("ccc_"))],
        "ccc_on": [name.startswith("ccc_")],
        "model_coriolis": [CORIOLIS_VARIANTS.index(config.model_coriolis)],
        "pid": PID.values(config.pid),
        "surface": SURFACE.values(config.surface),
        "switching": SWITCHING.values(config.switching),
        "ntsmc": NTSMC.values(config.ntsmc),
        "antsmc": ANTSMC.values(config.antsmc),
        "ccc": CCC.values(config.ccc),
        "model": model,
    }))


@njit
def law(
    g: np.ndarray, z1: float, z2: float, t: float, q1: float, q2: float, w1: float, w2: float,
    r: np.ndarray,
) -> tuple[float, float, float, float]:
    """The controller of gains vector ``g`` in continuous form: (tau1, tau2) [N m] and the
    state rate (dz1, dz2) at internal state (z1, z2), time ``t`` [s], joint state (q, dq)
    and reference row ``r``. PID (eq 10, z = int(e)), NTSMC (eq 21, no state) or ANTSMC
    (eqs 25-26, z = K-hat), with the CCC layer when it is on: its torque (eq 42) added, and
    for ``torque_unintegrated`` passed to the joint law to keep out of its state, or (form
    ``reference``) the joint law run on the corrected reference
    (:mod:`~contour_control.control.cross_coupling`)."""
    kind = g[G_LAW]
    model = arm_at(g, G_MODEL)
    variant = int(g[G_CORIOLIS])
    form = g[G_CCC + FORM] if g[G_CCC_ON] != 0.0 else -1.0
    c1 = c2 = 0.0
    if form == REFERENCE_FORM:
        r = corrected_reference(g, G_CCC, model, q1, q2, w1, w2, r)
    elif form >= 0.0:
        c1, c2 = contour_torque(g, G_CCC, model, q1, q2, w1, w2, r)
    b1, b2 = (c1, c2) if form == UNINTEGRATED_FORM else (0.0, 0.0)
    if kind == PID_LAW:
        tau1, tau2, dz1, dz2 = pid_law(g, G_PID, z1, z2, q1, q2, w1, w2, r, b1, b2)
    elif kind == NTSMC_LAW:
        tau1, tau2 = ntsmc_law(g, G_NTSMC, G_SURFACE, G_SWITCHING, model, variant, q1, q2, w1,
                               w2, r)
        dz1 = 0.0
        dz2 = 0.0
    else:
        tau1, tau2, dz1, dz2 = antsmc_law(g, G_ANTSMC, G_SURFACE, G_SWITCHING, model, variant,
                                          z1, z2, q1, q2, w1, w2, r, b1, b2)
    return tau1 + c1, tau2 + c2, dz1, dz2


@njit
def constrain(g: np.ndarray, z1: float, z2: float) -> tuple[float, float]:
    """The internal state projected into its admissible set: PID's integrator clamp,
    ANTSMC's estimate bound; NTSMC has no state."""
    kind = g[G_LAW]
    if kind == PID_LAW:
        return pid_constrain(g, G_PID, z1, z2)
    if kind == ANTSMC_LAW:
        return antsmc_constrain(g, G_ANTSMC, z1, z2)
    return z1, z2


@njit
def advance(g: np.ndarray, z: np.ndarray, dz1: float, dz2: float, dt: float) -> None:
    """The state ``z`` (a 2-array) advanced in place by forward Euler with rate (dz1, dz2)
    over ``dt`` [s], then projected (:func:`constrain`)."""
    z[0], z[1] = constrain(g, z[0] + dt * dz1, z[1] + dt * dz2)


@njit
def sampled_step(
    g: np.ndarray, z: np.ndarray, t: float, q1: float, q2: float, w1: float, w2: float,
    r: np.ndarray, dt: float,
) -> tuple[float, float]:
    """One sampled control step: the torque [N m] from the state ``z`` (a 2-array), then
    ``z`` advanced in place over the control period ``dt`` [s] (:func:`advance`)."""
    tau1, tau2, dz1, dz2 = law(g, z[0], z[1], t, q1, q2, w1, w2, r)
    advance(g, z, dz1, dz2, dt)
    return tau1, tau2


@njit
def table_step(
    g: np.ndarray, z: np.ndarray, arm: np.ndarray, table: np.ndarray, row: np.ndarray,
    t: float, q1: float, q2: float, w1: float, w2: float, integrate: bool, dz1: float,
    dz2: float, dt: float,
) -> tuple[float, ...]:
    """One control step of a node, in one call: with ``integrate``, the state ``z`` first
    advanced over the interval ``dt`` [s] since the last step with that step's rate
    (dz1, dz2) (:func:`advance`); then the reference at ``t`` [s] looked up in ``table`` into
    ``row`` (``reference.lookup``), :func:`law` at joint state (q, dq), and the monitoring
    values of the arm ``arm`` against that row (``contour.monitor``). Returns (tau1, tau2,
    dz1, dz2, z1, z2) [N m, state rate, state: K-hat of an adaptive law] followed by the
    monitoring values. The same kernels as :func:`sampled_step`'s, so a node's steps equal
    a sampled run's."""
    if integrate:
        advance(g, z, dz1, dz2, dt)
    lookup(table, t, row)
    tau1, tau2, rate1, rate2 = law(g, z[0], z[1], t, q1, q2, w1, w2, row)
    m = monitor(arm, q1, q2, w1, w2, row)
    return (tau1, tau2, rate1, rate2, z[0], z[1], *m)


class Controller:
    """One controller: its gains vector (the parameters, replaced as a whole by
    :meth:`set_gains`) and its internal state (the integral or K-hat, two floats).

    Parameters
    ----------
    config : the gains (torque gains in N m).
    model : the arm as the controller believes it is.
    controller_type : one of ``CONTROLLER_TYPES`` (default ``config.type``).

    ``step``, ``evaluate`` and ``contour_torque`` take the reference as a row
    (``reference.as_row``, a reference table's ``row``, a simulation grid's row).
    """

    def __init__(self, config: ControllerConfig, model: TwoLinkParams,
                 controller_type: str | None = None) -> None:
        self.name = config.type if controller_type is None else controller_type
        self.gains = gains_vector(config, model, self.name)
        self.config = config
        self.model = model
        base = self.name.removeprefix("ccc_")
        self.adaptive = base == "antsmc"
        """Whether the state is the adaptive estimate K-hat."""
        self.state_size = 0 if base == "ntsmc" else 2
        self.z = np.zeros(2)
        """The internal state as :func:`sampled_step` updates it (unused for NTSMC)."""

    @property
    def state(self) -> tuple[float, ...]:
        """The internal state: (int e1, int e2) [rad s], K-hat [N m], () for NTSMC."""
        return tuple(float(v) for v in self.z[:self.state_size])

    def reset(self) -> None:
        """Forget the internal state (integral, adaptive estimate)."""
        self.z[:] = 0.0

    def set_gains(self, config: ControllerConfig) -> None:
        """Use the gains of ``config`` from now on: a new gains vector, the state kept."""
        self.gains = gains_vector(config, self.model, self.name)
        self.config = config

    def step(self, t: float, q: Vec2, dq: Vec2, ref: np.ndarray, dt: float) -> Vec2:
        """One sampled control step (:func:`sampled_step`): torque [N m] now, internal
        state advanced by dt [s]."""
        return sampled_step(self.gains, self.z, t, q[0], q[1], dq[0], dq[1], ref, dt)

    def evaluate(self, t: float, q: Vec2, dq: Vec2, ref: np.ndarray,
                 z: tuple[float, ...] | None = None) -> tuple[float, float, tuple[float, ...]]:
        """(tau1, tau2, dz/dt) of :func:`law` at internal state ``z`` (default the current
        one); does not change the state."""
        z1, z2 = (self.z[0], self.z[1]) if z is None else (*z, 0.0, 0.0)[:2]
        tau1, tau2, dz1, dz2 = law(self.gains, z1, z2, t, q[0], q[1], dq[0], dq[1], ref)
        return tau1, tau2, (dz1, dz2)[:self.state_size]

    def adaptive_estimate(self) -> Vec2 | None:
        """K-hat [N m], or None for non-adaptive controllers."""
        return (float(self.z[0]), float(self.z[1])) if self.adaptive else None

    def contour_torque(self, q: Vec2, dq: Vec2, ref: np.ndarray) -> Vec2:
        """The cross-coupling torque of eq (42) alone [N m], with this controller's CCC gains,
        force bound and model (whether or not its CCC layer is on, whatever its form)."""
        return contour_torque(self.gains, G_CCC, self.model, q[0], q[1], dq[0], dq[1], ref)


def make_controller(
    config: ControllerConfig, model: TwoLinkParams, controller_type: str | None = None
) -> Controller:
    """The controller named by ``controller_type`` (default ``config.type``), fresh state.

    ``ccc_<name>`` adds the cross-coupled contour compensation (``ccc.form``) to joint
    controller ``<name>``.
    """
    return Controller(config, model, controller_type)
