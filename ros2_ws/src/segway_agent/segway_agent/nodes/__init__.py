"""ROS 2 nodes of segway_agent (need rclpy and hazard_msgs)."""
