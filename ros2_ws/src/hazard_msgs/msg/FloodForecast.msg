# The flood's arrival-time field for the whole episode: cell (x, y) is hazard at every tick
# t >= arrival[y * width + x]. Rows are north first (row 0 = the north edge), unlike
# nav_msgs/OccupancyGrid. Published latched once per episode. It is what the observation
# station forecasts from; the robot never receives it unless a node asks for the forecast.

uint32 NEVER=4294967295   # the cell never floods (obstacle, safe zone, or out of reach)

std_msgs/Header header
uint32 episode
string run_id             # the world's run (see EpisodeOutcome.run_id)
uint32 width              # [cells]
uint32 height             # [cells]
uint32[] arrival          # [ticks] width * height, row-major, north first
