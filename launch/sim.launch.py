"""Planner, controller and lifecycle bridge on the simulated plant in lockstep.

    ros2 launch contour_control sim.launch.py [params_file:=<yaml>] [controller:=<type>]

The bridge publishes /clock and advances the simulated arm one 1 ms step per command, so the
controller (use_sim_time) runs exactly contour-sim's sampled loop on
config/simulation_1khz.yaml. The bridge is configured, then activated, by lifecycle events.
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
CONFIG = "simulation_1khz.yaml"

# The simulated rig of the contour_sim section: start at q = (0.3, 0.3) rad at rest, RK4
# sub-steps of 1e-4 s in a 1 kHz lockstep loop, safety torque limit = plant limit.
SIM_BRIDGE = {
    "backend.type": "sim",
    "backend.mode": "lockstep",
    "backend.rate_hz": 1000.0,
    "backend.sim.substeps": 10,
    "backend.sim.initial_position_rad": [0.3, 0.3],
    "backend.sim.initial_velocity_rad_s": [0.0, 0.0],
    "safety.torque_limit_nm": [80.0, 20.0],
    "safety.command_timeout_s": 1.0,
}


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    controller_type = LaunchConfiguration("controller")
    default_params = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", CONFIG])

    planner = Node(package=PACKAGE, executable="planner_node", name="planner_node",
                   parameters=[params_file], output="screen")
    controller = Node(
        package=PACKAGE, executable="controller_node", name="controller_node",
        parameters=[params_file, {"use_sim_time": True, "controller.type": controller_type}],
        output="screen")
    bridge = LifecycleNode(package=PACKAGE, executable="bridge_node", name="bridge_node",
                           namespace="", parameters=[params_file, SIM_BRIDGE],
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
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file (one section per node)"),
        DeclareLaunchArgument("controller", default_value="ccc_antsmc",
                              description="pid | ntsmc | antsmc | ccc_pid | ccc_ntsmc | "
                                          "ccc_antsmc"),
        planner,
        controller,
        bridge,
        activate_when_inactive,
        configure,
    ])
