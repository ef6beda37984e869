"""planner_node: plans the reference and publishes it as a table on ``~/reference``.

A thin shell over the planner helper (``contour_control.planning``): the ``path.*`` and
``planner.*`` parameters are validated by ``load_planner_section`` (also on every runtime
change, so a bad change is rejected with its message and the old plan stays), the
trajectory is sampled every ``planner.table_period_s`` and sent once, reliable and
transient local, so a controller that starts later still receives it. Every accepted
parameter change replans and republishes.
"""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from contour_control.model.two_link import TwoLinkParams
from contour_control.nodes import parameters as schema
from contour_control.nodes import ros_common as rc
from contour_control.nodes.parameters import load_arm_values
from contour_control.nodes.reference_table import encode, plan_samples
from contour_control.params import ConfigError
from contour_control.reference import ReferenceSample

SOURCE = "planner_node parameters"


def plan(values: dict[str, Any], arm: TwoLinkParams, source: str) -> list[ReferenceSample]:
    """The table rows of the ``path.*`` / ``planner.*`` parameters (raises ConfigError)."""
    return plan_samples(schema.nest(schema.subset(values, schema.PLANNER_PARAMS)), source, arm)


class PlannerNode(Node):
    """See the module docstring; ``kwargs`` go to ``rclpy.node.Node``."""

    def __init__(self, node_name: str = "planner_node", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.values = rc.declare(self, schema.NODE_SCHEMAS["planner_node"], SOURCE)
        self.arm = load_arm_values(self.values, SOURCE).params
        self.samples = plan(self.values, self.arm, SOURCE)
        self.publisher = self.create_publisher(Float64MultiArray, "~/reference",
                                               rc.REFERENCE_QOS)
        self.plans_published = 0
        self._pending: list[ReferenceSample] | None = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.publish_plan()

    def publish_plan(self) -> None:
        self.publisher.publish(rc.table_message(encode(self.samples)))
        self.plans_published += 1
        last = self.samples[-1]
        self.get_logger().info(
            f"reference #{self.plans_published}: {len(self.samples)} samples, "
            f"{last.t:g} s, ends at ({last.x:.4f}, {last.y:.4f}) m")

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        proposed = rc.overlay(self.values, params)
        try:
            self._pending = plan(proposed, self.arm, SOURCE)
        except ConfigError as exc:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self.values = rc.overlay(self.values, params)
        self.samples = self._pending if self._pending is not None else plan(
            self.values, self.arm, SOURCE)
        self._pending = None
        self.publish_plan()


def main(args: list[str] | None = None) -> int:
    """``ros2 run contour_control planner_node --ros-args --params-file <yaml>``."""
    return rc.run_node(PlannerNode, "planner_node", args)


if __name__ == "__main__":
    sys.exit(main())
