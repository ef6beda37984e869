"""Helpers for launch/*.launch.py (needs ROS 2 ``launch`` and ``launch_ros``).

Only the launch files import this module; nothing else in the package does, so the ROS-free
parts install and run without launch. test/test_launch_static.py checks it statically (the
launch packages are not installable in CI).
"""

from __future__ import annotations

from launch.actions import EmitEvent, RegisterEventHandler
from launch.events import matches_action
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

from launch import Action, Condition


def configure_then_activate(node: LifecycleNode, condition: Condition | None = None
                            ) -> list[Action]:
    """Actions that bring the managed ``node`` to *active* when the launch starts.

    The first action registers a handler that requests ``activate`` once the node reaches
    *inactive*; the second requests ``configure``. List them after the node itself. A failed
    configure leaves the node unconfigured (nothing is activated): see its ``/diagnostics``.

    Parameters
    ----------
    node : the lifecycle node action of the launch description (the bridge).
    condition : launch both actions only under this condition (that of the node).

    Returns
    -------
    list of Action
        ``[activate-when-inactive handler, configure event]``.
    """

    def change(transition_id: int) -> EmitEvent:
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                           transition_id=transition_id), condition=condition)

    activate_when_inactive = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=node, goal_state="inactive",
        entities=[change(Transition.TRANSITION_ACTIVATE)]), condition=condition)
    return [activate_when_inactive, change(Transition.TRANSITION_CONFIGURE)]
