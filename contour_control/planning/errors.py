"""Exceptions of the planner; all are ValueError subclasses so callers may catch ValueError."""

from __future__ import annotations


class PlanningError(ValueError):
    """Base class of every planning failure."""


class PathError(PlanningError):
    """A path is geometrically invalid (docs/planning.md, "Validation").

    Attributes
    ----------
    index : the offending waypoint's index in ``path.x`` / ``path.y``.
    point : that waypoint (x, y) in path units.
    """

    def __init__(self, index: int, point: tuple[float, float], unit_m: float, message: str):
        self.index = index
        self.point = point
        x, y = point
        super().__init__(
            f"waypoint {index} ({x:.6g}, {y:.6g}) [= ({x * unit_m:.6g}, {y * unit_m:.6g}) m]: "
            f"{message}"
        )


class InfeasibleTimingError(PlanningError):
    """The parabolic blends do not fit into the segment durations (Craig's condition)."""


class SingularityError(PlanningError):
    """The reference passes too close to a singular arm configuration (det J ~ 0)."""

    def __init__(self, t: float, x: float, y: float, abs_sin_q2: float, margin: float):
        self.t = t
        self.point = (x, y)
        super().__init__(
            f"at t = {t:.6g} s the reference ({x:.6g}, {y:.6g}) m is near a singular "
            f"configuration: |det J| / (l1 l2) = |sin q2| = {abs_sin_q2:.3g} < "
            f"planner.singularity_margin = {margin:.3g}"
        )
