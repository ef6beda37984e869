"""ROS 2 shells over the ROS-free core, and the ROS-free helpers they use.

Modules that import rclpy: ``planner_node``, ``controller_node``, ``composed_node``,
``ros_common`` (and ``hardware_bridge.bridge_node``). Everything else here is ROS-free and
tested without rclpy: ``reference_table`` (the planner -> controller table), ``joint_input``
(JointState checks), ``parameters`` (parameter schemas), ``control_core`` (one control step
with monitoring), ``bridge_core`` (the bridge's lockstep / free-run sequencing), ``loop``
(the composed node's real-time loop). Importing this package imports no rclpy.
"""
