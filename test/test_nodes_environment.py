"""The ROS 2 wheels work here: rclpy initialises on the loopback-only, per-run domain."""

from __future__ import annotations

import os
import subprocess
import sys
from typing import Any


def test_ros_environment_is_isolated() -> None:
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 101


def test_rclpy_node_in_fresh_context(rclpy_context: Any) -> None:
    import rclpy
    from rclpy.utilities import get_rmw_implementation_identifier

    node = rclpy.create_node("env_probe", context=rclpy_context)
    try:
        assert node.get_name() == "env_probe"
        assert get_rmw_implementation_identifier() == "rmw_fastrtps_cpp"
        assert rclpy_context.get_domain_id() == int(os.environ["ROS_DOMAIN_ID"])
    finally:
        node.destroy_node()


def test_core_imports_without_rclpy() -> None:
    """The ROS-free core must not pull rclpy in (checked in a clean interpreter)."""
    code = (
        "import sys, contour_control, contour_control.model, contour_control.contour; "
        "assert 'rclpy' not in sys.modules, 'rclpy imported by the core'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
