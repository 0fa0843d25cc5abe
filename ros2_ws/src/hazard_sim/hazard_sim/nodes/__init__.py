"""ROS 2 nodes of hazard_sim: thin translations between messages/parameters and the engine.

``world`` and ``station`` are the nodes; ``common/`` holds what every node of the graph (also
the agent in segway_agent) shares. Importing the nodes needs rclpy and hazard_msgs; the engine
itself does not."""
