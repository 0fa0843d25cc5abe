# The agent's phase (the report's Method section). Published on every transition, latched
# (reliable, transient_local, depth 1), so a late subscriber sees the current phase.
#
# PERCEPTION -> ACTION when the hazard signal comes and the passenger is aboard;
# ACTION -> INSURANCE when the sensors fail, INSURANCE -> ACTION when they are restored;
# any -> SUCCEEDED / FAILED when the episode ends (terminal).

uint8 PERCEPTION=0   # waiting for a hazard signal, then taking the passenger
uint8 ACTION=1       # relocating on A* over the full observation (map, flood, pose)
uint8 INSURANCE=2    # sensors failed: Double-Q policy on proximity grid, sonar, station only
uint8 SUCCEEDED=3    # terminal: the citizen reached the safe zone
uint8 FAILED=4       # terminal: the citizen was lost to the hazard, or time ran out

std_msgs/Header header
uint8 phase
uint8 previous       # the phase before this transition (equal to phase for the first message)
string reason        # why the transition happened, human readable
uint32 tick          # [ticks] world tick at the transition
