# Fail or restore the robot's sensors (pose, map and flood view). While failed, the agent
# drives on its learned policy over the proximity grid, sonar and station vector only.
#   ros2 topic pub --once /sensor_failure hazard_msgs/msg/SensorFailure "{failed: true}"
#   ros2 topic pub --once /sensor_failure hazard_msgs/msg/SensorFailure "{failed: false}"

std_msgs/Header header
bool failed          # true: sensors fail; false: sensors are restored
string reason        # optional, for the log and the phase message
uint32 tick          # [ticks] take effect from this world tick on (0 = now); lets a script fail
                     # the sensors at an exact tick, even in a lockstep run
