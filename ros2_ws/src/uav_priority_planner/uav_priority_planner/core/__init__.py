"""
Numerical core of the planner: geometry, link budget, service areas, optimizers, missions.

Nothing under this package imports rclpy, a ``*_msgs`` package or pymavlink; the ROS nodes
and the MAVLink transport convert to and from these types.
"""
