"""``ros2 run hazard_sim world``: the hazard simulator as a ROS 2 node.

Topics (relative names, so graphs can run side by side under namespaces):

=================  ==========================  =======  =========================================
topic              type                        QoS      what
=================  ==========================  =======  =========================================
``map``            nav_msgs/OccupancyGrid      latched  obstacles 100, free 0 (RViz, north up)
``safe_zone``      nav_msgs/OccupancyGrid      latched  safe-zone cells 100, others 0
``goal``           geometry_msgs/PoseStamped   latched  the safe point the Action phase may head for
``flood``          nav_msgs/OccupancyGrid      latched  hazard now 100, dry 0; every tick
``flood_forecast`` hazard_msgs/FloodForecast   latched  arrival-time field, once per episode
``flood_state``    hazard_msgs/FloodState      stream   tick, flood type, flooded cells
``proximity``      hazard_msgs/ProximityGrid   stream   the robot's n x n window
``sonar``          hazard_msgs/SonarRanges     stream   N/E/S/W ranges [cells]
``pose``           geometry_msgs/PoseStamped   stream   ground-truth cell centre [m] in ``map``
``outcome``        hazard_msgs/EpisodeOutcome  latched  RUNNING, then SUCCEEDED/FAILED/TIMED_OUT
``cmd_move``       hazard_msgs/MoveCommand     in       the robot's moves
``reset``          hazard_msgs/srv/ResetEpisode service new seed / pair / flood, no restart
``/clock``         rosgraph_msgs/Clock         stream   optional (``publish_clock``): tick / tick_rate
=================  ==========================  =======  =========================================

Modes: ``lockstep:=true`` advances exactly one tick per move command (deterministic: what tests
use), re-sending the current tick every 0.25 s while no command comes; otherwise a timer
advances ``tick_rate`` ticks per second and applies the latest command.
"""

from __future__ import annotations

import sys
import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from hazard_msgs.msg import (EpisodeOutcome, FloodForecast, FloodState, MoveCommand,
                             ProximityGrid, SonarRanges)
from hazard_msgs.srv import ResetEpisode

from ..floods import EDGES, FLOOD_TYPES, SPREADS, FloodConfig
from ..generator import DENSITIES, benchmark_map
from ..grid import GridMap
from ..sensors import SensorConfig
from ..world import HazardWorld, Status
from . import convert
from .qos import LATCHED, STREAM
from .runner import spin_node

STAY = MoveCommand.STAY
HEARTBEAT = 0.25  # [s] lockstep: re-send the current tick after this long without a command


def _int(desc, lo, hi):
    return ParameterDescriptor(description=desc, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])


def _float(desc, lo, hi):
    return ParameterDescriptor(description=desc,
                               floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


def _str(desc, choices=None):
    extra = f" (one of: {', '.join(choices)})" if choices else ""
    return ParameterDescriptor(description=desc + extra)


PARAMETERS = {
    # name: (default, descriptor, choices or None)
    "size": (32, _int("benchmark map side [cells]", 8, 1024), None),
    "density": ("sparse", _str("benchmark map density", sorted(DENSITIES)), sorted(DENSITIES)),
    "map_index": (0, _int("benchmark map index", 0, 9), None),
    "map_file": ("", _str("a .map file instead of a benchmark map ('' = benchmark)"), None),
    "flood_type": ("A", _str("flood type", list(FLOOD_TYPES)), list(FLOOD_TYPES)),
    "flood_speed": (0.0, _float("dr or dd [cells/tick]; 0 = the type's default", 0.0, 100.0), None),
    "flood_onset": (0, _int("calm ticks before the water starts", 0, 100000), None),
    "flood_edge": ("right", _str("edge the D front enters from", list(EDGES)), list(EDGES)),
    "ping_rate": (0.05, _float("E: new pings per tick (Poisson mean)", 0.0, 100.0), None),
    "max_radius": (0.0, _float("largest ping radius [cells]; 0 = the type's default", 0.0, 10000.0), None),
    "spread": ("euclidean", _str("how water spreads", list(SPREADS)), list(SPREADS)),
    "seed": (0, _int("seed of the flood and of any cell not given", 0, 2**31 - 1), None),
    "pair_index": (0, _int("standard (start, safe point) pair; -1 = drawn from the seed", -1, 99), None),
    "lockstep": (False, ParameterDescriptor(description="advance one tick per move command"), None),
    "tick_rate": (10.0, _float("real-time mode: ticks per second [Hz]", 0.1, 10000.0), None),
    "max_steps": (0, _int("episode step limit [ticks]; 0 = 2 * (width + height)", 0, 10**7), None),
    "window": (8, _int("proximity window side [cells]", 1, 64), None),
    "sonar_range": (8, _int("sonar cap [cells]", 1, 255), None),
    "publish_clock": (False, ParameterDescriptor(description="publish /clock (tick / tick_rate)"), None),
    "frame_id": ("map", _str("frame of the grids and the pose"), None),
    "resolution": (1.0, _float("cell size [m]", 0.001, 1000.0), None),
}
RESET_ON_CHANGE = {"size", "density", "map_index", "map_file", "flood_type", "flood_speed",
                   "flood_onset", "flood_edge", "ping_rate", "max_radius", "spread", "seed",
                   "pair_index", "max_steps", "window", "sonar_range"}


class WorldNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("world", **kwargs)
        self.add_on_set_parameters_callback(self._check_parameters)
        for name, (default, desc, _) in PARAMETERS.items():
            self.declare_parameter(name, default, desc)
        self.world: HazardWorld | None = None
        self.episode = 0
        self._advanced = False
        self._resetting = False  # inside the reset service, which applies the change at once
        self._pending: int | None = None

        self.pub_map = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self.pub_safe = self.create_publisher(OccupancyGrid, "safe_zone", LATCHED)
        self.pub_goal = self.create_publisher(PoseStamped, "goal", LATCHED)
        self.pub_flood = self.create_publisher(OccupancyGrid, "flood", LATCHED)
        self.pub_forecast = self.create_publisher(FloodForecast, "flood_forecast", LATCHED)
        self.pub_outcome = self.create_publisher(EpisodeOutcome, "outcome", LATCHED)
        self.pub_state = self.create_publisher(FloodState, "flood_state", STREAM)
        self.pub_prox = self.create_publisher(ProximityGrid, "proximity", STREAM)
        self.pub_sonar = self.create_publisher(SonarRanges, "sonar", STREAM)
        self.pub_pose = self.create_publisher(PoseStamped, "pose", STREAM)
        self.pub_clock = None
        if self.p("publish_clock"):
            self.pub_clock = self.create_publisher(Clock, "/clock", STREAM)
        self.create_subscription(MoveCommand, "cmd_move", self._on_move, STREAM)
        self.create_service(ResetEpisode, "reset", self._on_reset)
        self.timer = None
        self.new_episode()
        self._make_timer()
        self.add_post_set_parameters_callback(self._after_set)

    # --- parameters ------------------------------------------------------------------------
    def p(self, name):
        return self.get_parameter(name).value

    def _check_parameters(self, params) -> SetParametersResult:
        for prm in params:
            spec = PARAMETERS.get(prm.name)
            if spec is None:
                continue
            choices = spec[2]
            if choices is not None and prm.value not in choices:
                return SetParametersResult(
                    successful=False,
                    reason=f"{prm.name} must be one of {', '.join(choices)}, got {prm.value!r}")
            if prm.name == "map_file" and prm.value:
                try:
                    GridMap.load(prm.value)
                except (OSError, ValueError) as exc:
                    return SetParametersResult(successful=False, reason=f"map_file: {exc}")
        return SetParametersResult(successful=True)

    def _after_set(self, params) -> None:
        """Post-set callback: the new values are stored; apply what applies now."""
        names = {p.name for p in params}
        if names & {"tick_rate", "lockstep"}:
            self._make_timer()
        later = sorted(names & RESET_ON_CHANGE)
        if later and not self._resetting:
            self.get_logger().info(f"parameters {later} take effect on the next reset")

    def _make_timer(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None
        if self.p("lockstep"):
            # re-send the current tick while no command comes: a node that joined after the
            # tick was published (volatile topics) still gets it, and the graph never stalls
            self.timer = self.create_timer(HEARTBEAT, self._heartbeat)
        else:
            self.timer = self.create_timer(1.0 / self.p("tick_rate"), self._on_timer)

    def _heartbeat(self) -> None:
        if not self._advanced and not self.world.done:
            self.publish_tick()
        self._advanced = False

    # --- episodes ----------------------------------------------------------------------------
    def _build_world(self) -> tuple[HazardWorld, object]:
        extra = {}
        if self.p("flood_speed") > 0:
            extra["speed"] = self.p("flood_speed")
        if self.p("max_radius") > 0:
            extra["max_radius"] = self.p("max_radius")
        flood = FloodConfig(kind=self.p("flood_type"), onset=self.p("flood_onset"),
                            edge=self.p("flood_edge"), ping_rate=self.p("ping_rate"),
                            spread=self.p("spread"), **extra)
        bm = None
        if self.p("map_file"):
            gmap = GridMap.load(self.p("map_file"))
        else:
            bm = benchmark_map(self.p("size"), self.p("density"), self.p("map_index"))
            gmap = bm.map
        sensors = SensorConfig(window=self.p("window"), sonar_range=self.p("sonar_range"))
        world = HazardWorld(gmap, flood, sensors, max_steps=self.p("max_steps") or None)
        return world, bm

    def new_episode(self) -> None:
        world, bm = self._build_world()
        rng = np.random.default_rng(self.p("seed"))
        start = goal = None
        if bm is not None:
            j = self.p("pair_index")
            if j < 0:
                j = int(rng.integers(len(bm.pairs)))
            sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
            start, goal = (sx, sy), (gx, gy)
        world.reset(rng, start=start, goal=goal)
        self.world = world
        self.episode += 1
        self._pending = None
        self._ended_logged = False
        self._start = world.agent
        mode = "lockstep" if self.p("lockstep") else f"{self.p('tick_rate'):g} ticks/s"
        self.get_logger().info(
            f"episode {self.episode}: {world.map.width}x{world.map.height} map, flood "
            f"{world.flood.kind} ({FLOOD_TYPES[world.flood.kind]}), start {world.agent}, "
            f"safe point {world.goal}, {mode}")
        header = self._header()
        res = self.p("resolution")
        self.pub_map.publish(convert.occupancy(world.map.obstacles, header, res))
        self.pub_safe.publish(convert.occupancy(world.map.safe, header, res))
        self.pub_goal.publish(convert.cell_pose(world.goal, world.map.height, header, res))
        fc = FloodForecast(header=header, episode=self.episode, width=world.map.width,
                           height=world.map.height)
        fc.arrival = convert.arrival_to_msg(world.arrival).tolist()
        self.pub_forecast.publish(fc)
        self.publish_tick()

    def _header(self) -> Header:
        h = Header()
        h.frame_id = self.p("frame_id")
        if self.pub_clock is not None and self.world is not None:
            t = self.world.tick / self.p("tick_rate")
            h.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
        else:
            h.stamp = self.get_clock().now().to_msg()
        return h

    def publish_tick(self) -> None:
        w = self.world
        header = self._header()
        hazard = w.hazard_mask()
        n = int(hazard.sum())
        self.pub_flood.publish(convert.occupancy(hazard, header, self.p("resolution")))
        self.pub_state.publish(FloodState(
            header=header, episode=self.episode, tick=w.tick, flood_type=w.flood.kind,
            spread=w.flood.spread, speed=w.flood.speed, onset=w.flood.onset, flooded_cells=n,
            flooded_fraction=n / hazard.size))
        prox = w.proximity()
        self.pub_prox.publish(ProximityGrid(header=header, episode=self.episode, tick=w.tick,
                                            size=prox.shape[0], cells=prox.tobytes()))
        s = w.sonar()
        self.pub_sonar.publish(SonarRanges(header=header, episode=self.episode, tick=w.tick,
                                           north=int(s[0]), east=int(s[1]), south=int(s[2]),
                                           west=int(s[3]), max_range=w.sensors.sonar_range))
        self.pub_pose.publish(convert.cell_pose(w.agent, w.map.height, header, self.p("resolution")))
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=header.stamp))
        if w.tick == 0 or w.done:
            self.publish_outcome(header)

    def publish_outcome(self, header=None) -> None:
        w = self.world
        status = {Status.RUNNING: EpisodeOutcome.RUNNING, Status.SUCCEEDED: EpisodeOutcome.SUCCEEDED,
                  Status.FAILED: EpisodeOutcome.FAILED, Status.TIMED_OUT: EpisodeOutcome.TIMED_OUT}[w.status]
        reason = {Status.RUNNING: "running", Status.SUCCEEDED: "reached the safe zone",
                  Status.FAILED: "the hazard reached the robot: citizen lost",
                  Status.TIMED_OUT: f"no rescue within {w.max_steps} ticks"}[w.status]
        start = self._start
        self.pub_outcome.publish(EpisodeOutcome(
            header=header or self._header(), status=status, episode=self.episode, tick=w.tick,
            max_steps=w.max_steps, start_x=start[0], start_y=start[1], agent_x=w.agent[0],
            agent_y=w.agent[1], reason=reason))
        if w.done and not self._ended_logged:
            self._ended_logged = True
            self.get_logger().info(f"episode {self.episode} ended at tick {w.tick}: {w.status.name} ({reason})")

    # --- dynamics ----------------------------------------------------------------------------
    def _apply(self, action: int | None) -> None:
        w = self.world
        if w.done:
            return
        if action is not None and action != STAY:
            w.move(action)
        w.advance()
        self._advanced = True
        self.publish_tick()

    def _on_move(self, msg: MoveCommand) -> None:
        w = self.world
        if msg.action > STAY:
            self.get_logger().warning(f"ignoring move command with action {msg.action} (0-8 allowed)")
            return
        if w.done:
            return
        if msg.tick and msg.tick != w.tick:
            self.get_logger().debug(f"ignoring stale command for tick {msg.tick} (now {w.tick})")
            return
        if self.p("lockstep"):
            self._apply(msg.action)
        else:
            self._pending = msg.action

    def _on_timer(self) -> None:
        action, self._pending = self._pending, None
        self._apply(action)

    def _on_reset(self, request, response):
        overrides = []
        try:
            if request.seed >= 0:
                overrides.append(rclpy.parameter.Parameter("seed", value=int(request.seed)))
            if request.map_index >= 0:
                overrides.append(rclpy.parameter.Parameter("map_index", value=int(request.map_index)))
            if request.pair_index != ResetEpisode.Request.KEEP:
                overrides.append(rclpy.parameter.Parameter("pair_index", value=int(request.pair_index)))
            if request.flood_type:
                overrides.append(rclpy.parameter.Parameter("flood_type", value=request.flood_type.upper()))
            self._resetting = True
            try:
                results = self.set_parameters(overrides) if overrides else []
            finally:
                self._resetting = False
            bad = [r.reason for r in results if not r.successful]
            if bad:
                response.success, response.message = False, "; ".join(bad)
                return response
            self.new_episode()
        except (ValueError, ParameterException) as exc:
            response.success, response.message = False, str(exc)
            return response
        w = self.world
        response.success = True
        response.message = f"episode {self.episode} started"
        response.episode = self.episode
        response.start_x, response.start_y = w.agent
        response.goal_x, response.goal_y = w.goal
        return response


def main(args=None) -> int:
    return spin_node(WorldNode, "world: bad parameter", args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
