# The robot's sonar: distance to the first obstacle cell or map edge in four directions. 1 means
# blocked in the next cell; max_range means nothing closer. Sonar sees obstacles, not water.

std_msgs/Header header
uint32 episode
uint32 tick          # [ticks]
uint8 north          # [cells] towards row 0
uint8 east           # [cells]
uint8 south          # [cells]
uint8 west           # [cells] towards the safe zone on generated maps
uint8 max_range      # [cells]
