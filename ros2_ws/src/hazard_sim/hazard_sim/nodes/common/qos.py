"""The QoS profiles every node of the graph uses (one place, as turtlesim does)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Maps, the flood grid, the forecast, the phase and the outcome: a late joiner (RViz, a test)
#: gets the last message, as Nav2 publishes its map.
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A subscriber that records every message of a latched topic (the phase timeline, the
#: outcomes): the last one on joining, as LATCHED, and every live one after; depth 1 would let
#: two messages in quick succession reach a busy process as the second only.
LATCHED_LOG = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Per-tick sensor messages and commands: reliable, so lockstep runs never drop a tick.
STREAM = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
