"""Planner, controller and lifecycle bridge on the rig (or its simulated stand-in).

    ros2 launch contour_control rig.launch.py bridge:=can|serial|sim \
        [controller:=ccc_antsmc] [params_file:=<yaml>]

``bridge:=`` picks the backend; its settings (``backend.can.*``, ``backend.serial.*``,
``backend.sim.*``), the mode (config/experiment.yaml: ``free_run`` on the wall clock at
``backend.rate_hz``) and the safety limits come from the parameter file (default
config/experiment.yaml). The bridge is configured and activated by lifecycle events;
``ros2 lifecycle set /bridge_node deactivate`` zeroes the torque and disables the drives at
any time.
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import LifecycleNode, Node
from launch_ros.substitutions import FindPackageShare

from contour_control.launch_helpers import configure_then_activate
from launch import LaunchDescription

PACKAGE = "contour_control"
CONFIG = "experiment.yaml"


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    default_params = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", CONFIG])

    planner = Node(package=PACKAGE, executable="planner_node", name="planner_node",
                   parameters=[params_file], output="screen")
    controller = Node(
        package=PACKAGE, executable="controller_node", name="controller_node",
        parameters=[params_file, {"controller.type": LaunchConfiguration("controller")}],
        output="screen")
    bridge = LifecycleNode(
        package=PACKAGE, executable="bridge_node", name="bridge_node", namespace="",
        parameters=[params_file, {"backend.type": LaunchConfiguration("bridge")}],
        output="screen")

    return LaunchDescription([
        DeclareLaunchArgument("bridge", default_value="sim",
                              description="backend: can | serial | sim"),
        DeclareLaunchArgument("controller", default_value="ccc_antsmc",
                              description="pid | ntsmc | antsmc | ccc_pid | ccc_ntsmc | "
                                          "ccc_antsmc"),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file (one section per node)"),
        planner,
        controller,
        bridge,
        *configure_then_activate(bridge),
    ])
