"""contour_control: ANTSMC with cross-coupled contour compensation for a two-link arm.

Implements Zhu et al., "Adaptive Non-singular Terminal Sliding Mode Fault-tolerant Control of
Robotic Manipulators Based on Contour Error Compensation". The core (model, control, planning,
contour error, simulation) is ROS-free; ``contour_control.nodes`` holds the rclpy shells.
"""

__version__ = "0.1.0"
