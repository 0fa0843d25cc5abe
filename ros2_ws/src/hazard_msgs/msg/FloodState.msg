# What the flood is doing now. Published every tick, with the same tick as the sensor messages.

std_msgs/Header header
uint32 episode
string run_id             # the world's run (see EpisodeOutcome.run_id)
uint32 tick               # [ticks] ticks since the episode's reset
string flood_type         # A central ping, B top-right ping, C bottom-right ping, D linear front, E random pings
string spread             # euclidean (water passes under obstacles) or geodesic (flows around them)
float32 speed             # [cells/tick] ping radius growth (A, B, C, E) or front advance (D)
uint32 onset              # [ticks] calm ticks after reset before the water starts
uint32 flooded_cells      # [cells] cells that are hazard now
float32 flooded_fraction  # flooded cells / all cells, in [0, 1]
