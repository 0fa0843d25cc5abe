"""The ROS 2 helpers every node of the graph shares (both packages import them from here).

* :mod:`.convert`: engine arrays and cells <-> ``nav_msgs`` / ``geometry_msgs`` messages.
* :mod:`.qos`: the two QoS profiles of the graph (latched and stream).
* :mod:`.params`: rcl_interfaces parameter descriptors and checks built from
  :class:`hazard_sim.scenario.Setting` declarations (one helper for every node).
* :mod:`.declarations`: the world's and station's parameters as ``Setting`` lists (no rclpy:
  the launch file and the params-file generator import them).
* :mod:`.runner`: the one ``main()`` of every node (``--help``, Ctrl-C, bad parameters).

Only :mod:`.declarations` can be imported without rclpy.
"""
