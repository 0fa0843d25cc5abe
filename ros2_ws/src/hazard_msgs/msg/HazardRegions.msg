# The observation station's hazard-region vector: the only global information the robot keeps
# when its sensors fail. The map is split into k x k regions, row-major from the north-west
# (region i * k + j is block row i from the north, block column j from the west; cell (x, y)
# is in block (y * k // height, x * k // width)). It carries no robot position.

uint8 CLEAR=0        # no hazard in the region now nor within the forecast horizon
uint8 FORECAST=1     # hazard will reach the region within forecast_ticks
uint8 FLOODED=2      # hazard is in the region now

std_msgs/Header header
uint32 episode
uint32 tick               # [ticks] the world tick this vector describes
uint8 regions_per_side    # k
uint32 forecast_ticks     # [ticks] forecast horizon
uint8[] regions           # k * k values, CLEAR / FORECAST / FLOODED
