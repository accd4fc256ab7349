"""The ROS engine: one thin rclpy node per block, each its own process (see docs/ros_cell.md)."""
