"""Planner, controller and lifecycle bridge on the rig (or its simulated stand-in).

    ros2 launch contour_control rig.launch.py bridge:=can|serial|sim \
        [controller:=ccc_antsmc] [params_file:=<yaml>]

The bridge runs free at ``backend.rate_hz`` on the wall clock; ``bridge:=`` picks the
backend, whose settings (``backend.can.*``, ``backend.serial.*``) come from the parameter
file (default config/experiment.yaml). The bridge is configured and activated by lifecycle
events; ``ros2 lifecycle set /bridge_node deactivate`` zeroes the torque and disables the
drives at any time.
"""

from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition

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
        parameters=[params_file, {"backend.type": LaunchConfiguration("bridge"),
                                  "backend.mode": "free_run"}],
        output="screen")

    configure = EmitEvent(event=ChangeState(
        lifecycle_node_matcher=matches_action(bridge),
        transition_id=Transition.TRANSITION_CONFIGURE))
    activate_when_inactive = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=bridge, goal_state="inactive",
        entities=[EmitEvent(event=ChangeState(
            lifecycle_node_matcher=matches_action(bridge),
            transition_id=Transition.TRANSITION_ACTIVATE))]))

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
        activate_when_inactive,
        configure,
    ])
