<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>segway_agent</name>
  <version>0.1.0</version>
  <description>The segway robot's brain: A* planner, tabular Double Q-learning and Q-learning,
    training and evaluation tools reproducing the report's experiment, and the ROS 2 agent node
    (Perception, Action, Insurance).</description>
  <maintainer email="maintainers@hazard-relocation.dev">hazard-relocation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>hazard_msgs</exec_depend>
  <exec_depend>hazard_sim</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- use_rviz:=true needs rviz2 (ros-jazzy-rviz2), left out of the dependencies on purpose -->
  <!-- demo with record: the mcap and mcap-ros2-support packages (pip, no rosdep key) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
