# The robot's proximity sensor: an n x n window of cell codes around the robot. cells[i * n + j]
# is map cell (x - n/2 + j, y - n/2 + i) for the robot at (x, y) (integer division), rows north
# first, so the robot is at row n/2, column n/2. Cells off the map read OBSTACLE.

uint8 FREE=0
uint8 OBSTACLE=1
uint8 HAZARD=2

std_msgs/Header header
uint32 episode
uint32 tick          # [ticks]
uint8 size           # n [cells]
uint8[] cells        # n * n codes, row-major, north first
