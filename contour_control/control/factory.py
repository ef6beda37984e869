"""Build a controller from its validated configuration."""

from __future__ import annotations

from dataclasses import dataclass

from contour_control.control.antsmc import ANTSMC, ANTSMCGains
from contour_control.control.base import JointController
from contour_control.control.cross_coupling import CrossCoupled, CrossCouplingGains
from contour_control.control.ntsmc import NTSMC, NTSMCGains
from contour_control.control.pid import PID, PIDGains
from contour_control.model.two_link import TwoLinkParams

JOINT_CONTROLLERS = ("pid", "ntsmc", "antsmc")
CONTROLLER_TYPES = JOINT_CONTROLLERS + tuple(f"ccc_{name}" for name in JOINT_CONTROLLERS)
PAPER_CONTROLLERS = ("pid", "ntsmc", "antsmc", "ccc_antsmc")
"""The four rows of the paper's Tables 1 and 2, in order."""


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """Every controller's gains; ``type`` picks the one that runs."""

    type: str
    model_coriolis: str
    pid: PIDGains
    ntsmc: NTSMCGains
    antsmc: ANTSMCGains
    ccc: CrossCouplingGains


def make_controller(
    config: ControllerConfig, model: TwoLinkParams, controller_type: str | None = None
) -> JointController:
    """The controller named by ``controller_type`` (default ``config.type``), fresh state.

    ``ccc_<name>`` wraps joint controller ``<name>`` in the cross-coupling layer (eq 42).
    """
    name = config.type if controller_type is None else controller_type
    if name not in CONTROLLER_TYPES:
        raise ValueError(f"controller type must be one of {CONTROLLER_TYPES}, got {name!r}")
    base = name.removeprefix("ccc_")
    inner: JointController
    if base == "pid":
        inner = PID(config.pid)
    elif base == "ntsmc":
        inner = NTSMC(config.ntsmc, model, config.model_coriolis)
    else:
        inner = ANTSMC(config.antsmc, model, config.model_coriolis)
    if name.startswith("ccc_"):
        return CrossCoupled(inner, config.ccc, model)
    return inner
