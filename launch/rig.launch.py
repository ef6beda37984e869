"""Planner, controller and lifecycle bridge on the rig (or its simulated stand-in).

    ros2 launch contour_control rig.launch.py bridge:=can|serial|sim \
        [controller:=ccc_antsmc] [params_file:=<yaml>] [composed:=true]

``bridge:=`` picks the backend; its settings (``backend.can.*``, ``backend.serial.*``,
``backend.sim.*``), the mode (config/experiment.yaml: ``free_run`` on the wall clock at
``backend.rate_hz``) and the safety limits come from the parameter file (default
config/experiment.yaml). The bridge is configured and activated by lifecycle events;
``ros2 lifecycle set /bridge_node deactivate`` zeroes the torque and disables the drives at
any time. ``composed:=true`` runs composed_node instead (the ros2_control pattern: controller
and backend in one process, the loop in its own thread, no DDS in the loop), on the same
``bridge:=`` backend and parameter file.
"""

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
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

    composed = LaunchConfiguration("composed")
    split = UnlessCondition(composed)

    planner = Node(package=PACKAGE, executable="planner_node", name="planner_node",
                   parameters=[params_file], output="screen", condition=split)
    controller = Node(
        package=PACKAGE, executable="controller_node", name="controller_node",
        parameters=[params_file, {"controller.type": LaunchConfiguration("controller")}],
        output="screen", condition=split)
    bridge = LifecycleNode(
        package=PACKAGE, executable="bridge_node", name="bridge_node", namespace="",
        parameters=[params_file, {"backend.type": LaunchConfiguration("bridge")}],
        output="screen", condition=split)
    composed_node = Node(
        package=PACKAGE, executable="composed_node", name="composed_node",
        parameters=[{"config_file": params_file,
                     "controller.type": LaunchConfiguration("controller"),
                     "node.backend_type": LaunchConfiguration("bridge")}],
        output="screen", condition=IfCondition(composed))

    return LaunchDescription([
        DeclareLaunchArgument("bridge", default_value="sim",
                              description="backend: can | serial | sim"),
        DeclareLaunchArgument("composed", default_value="false",
                              description="true: composed_node (controller and backend in one "
                                          "process, no DDS in the loop) instead of the three "
                                          "nodes"),
        DeclareLaunchArgument("controller", default_value="ccc_antsmc",
                              description="pid | ntsmc | antsmc | ccc_pid | ccc_ntsmc | "
                                          "ccc_antsmc"),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file (one section per node)"),
        planner,
        controller,
        bridge,
        *configure_then_activate(bridge, split),
        composed_node,
    ])
