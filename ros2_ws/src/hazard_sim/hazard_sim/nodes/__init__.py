"""ROS 2 nodes of hazard_sim: thin translations between messages/parameters and the engine.

Importing this package needs rclpy and hazard_msgs; the engine itself does not."""
