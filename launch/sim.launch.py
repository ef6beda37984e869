"""Planner, controller and lifecycle bridge on the simulated plant in lockstep.

    ros2 launch contour_control sim.launch.py [params_file:=<yaml>] [controller:=<type>] \
        [composed:=true]

The bridge publishes /clock and advances the simulated arm one 1 ms step per command, so the
controller (use_sim_time) runs exactly contour-sim's sampled loop on
config/simulation_1khz.yaml, whose bridge_node section sets the simulated rig (sim backend,
lockstep, initial state, safety limits). The bridge is configured, then activated, by
lifecycle events. ``composed:=true`` runs composed_node instead: controller and simulated
plant in one process, the loop in its own thread at ``backend.rate_hz``, no DDS in the loop.
"""

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import LifecycleNode, Node
from launch_ros.substitutions import FindPackageShare

from contour_control.launch_helpers import configure_then_activate
from launch import LaunchDescription

PACKAGE = "contour_control"
CONFIG = "simulation_1khz.yaml"


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    controller_type = LaunchConfiguration("controller")
    default_params = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", CONFIG])

    composed = LaunchConfiguration("composed")
    split = UnlessCondition(composed)

    planner = Node(package=PACKAGE, executable="planner_node", name="planner_node",
                   parameters=[params_file], output="screen", condition=split)
    controller = Node(
        package=PACKAGE, executable="controller_node", name="controller_node",
        parameters=[params_file, {"use_sim_time": True, "controller.type": controller_type}],
        output="screen", condition=split)
    bridge = LifecycleNode(package=PACKAGE, executable="bridge_node", name="bridge_node",
                           namespace="", parameters=[params_file], output="screen",
                           condition=split)
    composed_node = Node(
        package=PACKAGE, executable="composed_node", name="composed_node",
        parameters=[{"config_file": params_file, "controller.type": controller_type}],
        output="screen", condition=IfCondition(composed))

    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file (one section per node)"),
        DeclareLaunchArgument("composed", default_value="false",
                              description="true: composed_node (controller and backend in one "
                                          "process, no DDS in the loop) instead of the three "
                                          "nodes"),
        DeclareLaunchArgument("controller", default_value="ccc_antsmc",
                              description="pid | ntsmc | antsmc | ccc_pid | ccc_ntsmc | "
                                          "ccc_antsmc"),
        planner,
        controller,
        bridge,
        *configure_then_activate(bridge, split),
        composed_node,
    ])
