# A move for the robot: one of the 8 neighbouring cells (the report's 3 x 3 mask), clockwise
# from north, or STAY. North is towards row 0 (the map's top edge). A move into an obstacle or
# off the map leaves the robot in place. In lockstep mode each command advances one tick.
# The world takes commands only from its controller (see the controller field).

uint8 N=0
uint8 NE=1
uint8 E=2
uint8 SE=3
uint8 S=4
uint8 SW=5
uint8 W=6
uint8 NW=7
uint8 STAY=8         # no move; in lockstep mode the world still advances one tick

std_msgs/Header header
uint8 action
uint32 tick          # [ticks] the tick of the observation the command answers (0 = unknown;
                     # lockstep needs the exact tick)
string controller    # fully qualified name of the sending node; the world obeys only its
                     # controller (parameter controller, default: the agent)
