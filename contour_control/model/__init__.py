"""Two-link arm closed forms, lumped uncertainty and actuator faults, and the plant."""

from contour_control.model.plant import Plant
from contour_control.model.two_link import (
    CORIOLIS_VARIANTS,
    TwoLinkParams,
    UnreachableError,
    coriolis,
    forward_kinematics,
    gravity,
    inertia,
    inverse_kinematics,
    jacobian,
    jacobian_dot,
)
from contour_control.model.uncertainty import (
    ActuatorFault,
    fault_profile,
    lumped_uncertainty,
)

__all__ = [
    "CORIOLIS_VARIANTS",
    "ActuatorFault",
    "Plant",
    "TwoLinkParams",
    "UnreachableError",
    "coriolis",
    "fault_profile",
    "forward_kinematics",
    "gravity",
    "inertia",
    "inverse_kinematics",
    "jacobian",
    "jacobian_dot",
    "lumped_uncertainty",
]
