"""``ros2 run hazard_sim world``: the hazard simulator as a ROS 2 node.

Topics (relative names, so graphs can run side by side under namespaces):

=================  ==========================  =======  =========================================
topic              type                        QoS      what
=================  ==========================  =======  =========================================
``map``            nav_msgs/OccupancyGrid      latched  obstacles 100, free 0 (RViz, north up)
``safe_zone``      nav_msgs/OccupancyGrid      latched  safe-zone cells 100, others 0
``goal``           geometry_msgs/PoseStamped   latched  the safe point the Action phase may head for
``flood``          nav_msgs/OccupancyGrid      latched  hazard now 100, dry 0; every tick
``trail``          nav_msgs/Path               latched  the robot's cells so far (<= 10 Hz, and at the end)
``flood_forecast`` hazard_msgs/FloodForecast   latched  arrival-time field, once per episode
``flood_state``    hazard_msgs/FloodState      stream   tick, flood type, flooded cells
``proximity``      hazard_msgs/ProximityGrid   stream   the robot's n x n window
``sonar``          hazard_msgs/SonarRanges     stream   N/E/S/W ranges [cells]
``pose``           geometry_msgs/PoseStamped   stream   ground-truth cell centre [m] in ``map``
``outcome``        hazard_msgs/EpisodeOutcome  latched  RUNNING (waiting / running), then the end
``cmd_move``       hazard_msgs/MoveCommand     in       the controller's moves
``markers``        visualization_msgs/MarkerArray latched robot (sphere), start, safe zone (RViz; <= 11 Hz)
``reset``          hazard_msgs/srv/ResetEpisode service new seed / map / pair / flood, atomically
``/clock``         rosgraph_msgs/Clock         stream   optional (``publish_clock``): the sim clock
=================  ==========================  =======  =========================================

Who drives: only the ``controller`` node (default ``agent`` in the world's namespace) moves the
robot. Authority comes from the ROS graph, not from the message's ``controller`` field: a command
passes only while the controller's one ``cmd_move`` publisher (its endpoint gid, bound at its
first command) is the only publisher on the topic, and only if it continues that publisher's
sequence numbers. Jazzy's rclpy MessageInfo names no publisher, so while another publisher is
on ``cmd_move`` (``ros2 topic pub``, a second node with the controller's name) nothing can be
told from a spoof: the robot holds (a real-time episode pauses) and each refused burst is
warned, with the reason.

Sim clock: one clock for the life of the node, never moving back. Real time: it advances by
1 / tick_rate at every frame of the tick_rate timer, which runs always (also while the world
waits for its controller and between episodes), so /clock, pose and the other streams go on at
tick_rate; a tick_rate change changes the step, not the time. Lockstep: it advances by
1 / tick_rate per tick (and once per new episode) and stands still in between, while the world
re-sends its state every 0.25 s. Episodes are spans on it: ``outcome.start`` is the stamp of the
episode's tick 0. With ``publish_clock`` every stamp is this clock (else the node's ROS time).

Episodes: every episode starts paused at tick 0, like a paused Gazebo world: the world re-sends
tick 0 and says on ``outcome`` (and once in the log) that it waits for its controller. The
controller's first command starts it. ``lockstep:=true`` then advances exactly one tick per
command (deterministic: what tests use); otherwise each frame advances one tick and applies the
latest command, and the episode pauses again if the controller goes away. With ``loop`` (the
default) the next episode starts ``loop_delay`` seconds after one ends.

Parameters take effect as ``ros2 param set`` says in the log: the scenario, ``seed`` and
``pair_index`` at the next episode (``reset`` starts one now); everything else at once.
"""

from __future__ import annotations

import sys
import time
import uuid

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from hazard_msgs.msg import (EpisodeOutcome, FloodForecast, FloodState, MoveCommand,
                             ProximityGrid, SonarRanges)
from hazard_msgs.srv import ResetEpisode

from .. import build
from ..mapformats import load_playable
from ..scenario import FLOOD_TYPES, Scenario
from ..world import HazardWorld, Status
from .common import convert, params
from .common.declarations import WORLD
from .common.qos import LATCHED, STREAM
from .common.runner import spin_node

STAY = MoveCommand.STAY
HEARTBEAT = 0.25  # [s] re-send the current state after this long while nothing was sent
REALTIME_FLOOR = 1.0  # [s] real time below 1 Hz: the heartbeat re-sends after this long
BURST_GAP = 1.0  # [s] a refused publisher silent this long starts a new burst (a new warning)
GRAPH_REFRESH = 0.2  # [s] the cmd_move publishers are read from the graph at most this often
SETTLE = 1.0  # [s] after a break in the controller's sequence, time for discovery to show why
PARAMETERS = {s.name: s for s in WORLD}
SCENARIO_NAMES = [n for n in PARAMETERS if n in Scenario.__dataclass_fields__]
NEXT_EPISODE = set(SCENARIO_NAMES) | {"seed", "pair_index"}
REPUBLISH = {"frame_id", "resolution"}
TRAIL_PERIOD = 0.1  # [s] the trail (nav_msgs/Path) is re-published at most this often
MARKERS_PERIOD = 0.09  # [s] the markers (robot, start, safe zone): at most this often (a world
# ticking at 10 Hz or slower still sends them every tick)
WARN_EVERY = 2.0  # [s] throttle of repeated warnings (rogue publishers, stale commands)


def _frame_ok(value) -> str | None:
    return None if value else "frame_id must not be empty (the frame of every grid and pose, e.g. map)"


def _map_ok(value, edges: tuple[str, str] = ("west", "east")) -> str | None:
    if not value:
        return None
    try:  # a readable file (any format) of a map an episode can be played on
        load_playable(value, *edges)
    except (OSError, ValueError) as exc:
        return f"map_file: {exc}"
    return None


class WorldNode(Node):
    def __init__(self, **kwargs) -> None:
        self._in_code_overrides = params.in_code(kwargs)
        super().__init__("world", **kwargs)
        self.add_on_set_parameters_callback(
            lambda ps: params.check(PARAMETERS, ps, self._validators(ps)))
        params.declare(self, WORLD)
        self.run_id = uuid.uuid4().hex
        self.world: HazardWorld | None = None
        self.episode = 0
        self.steady = RclClock(clock_type=ClockType.STEADY_TIME)  # timers never follow /clock
        self._advanced = False
        self._resetting = False  # inside the reset service, which applies the change at once
        self._pending: int | None = None
        self._controller_ready = False  # the controller answered in this episode
        self._ended_at: float | None = None
        self._sim_ns = 0  # [ns] the sim clock (see the module docstring): never decreases
        self._episode_start = Time()
        self._fixed_markers: tuple | None = None  # (map, (res, height, start), start and safe markers)
        self._sent = False  # something was published since the last heartbeat
        self._sent_at = -1e9  # [s, monotonic] the last publish_tick
        self._bound: bytes | None = None  # endpoint gid of the controller's cmd_move publisher
        self._gids: dict[bytes, str] = {}  # cmd_move publisher gid -> node (graph cache)
        self._gids_at = -1.0
        self._seq: int | None = None  # last publication sequence number of the bound publisher
        self._refused_at = -1e9  # last refused command [s, monotonic]
        self._suspect_until = -1e9  # commands are refused until then [s, monotonic]
        self._graph_why: str | None = None  # what the graph check said last (_watch_graph)
        self._trail = Path()
        self._trail_cells: list[tuple[int, int]] = []
        self._trail_sent = 0.0
        self._markers_sent = -1e9  # [s, monotonic]

        self.pub_map = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self.pub_safe = self.create_publisher(OccupancyGrid, "safe_zone", LATCHED)
        self.pub_goal = self.create_publisher(PoseStamped, "goal", LATCHED)
        self.pub_flood = self.create_publisher(OccupancyGrid, "flood", LATCHED)
        self.pub_trail = self.create_publisher(Path, "trail", LATCHED)
        self.pub_forecast = self.create_publisher(FloodForecast, "flood_forecast", LATCHED)
        self.pub_outcome = self.create_publisher(EpisodeOutcome, "outcome", LATCHED)
        self.pub_state = self.create_publisher(FloodState, "flood_state", STREAM)
        self.pub_prox = self.create_publisher(ProximityGrid, "proximity", STREAM)
        self.pub_sonar = self.create_publisher(SonarRanges, "sonar", STREAM)
        self.pub_pose = self.create_publisher(PoseStamped, "pose", STREAM)
        self.pub_markers = self.create_publisher(MarkerArray, "markers", LATCHED)
        self.pub_clock = None
        self._clock_publisher(self.p("publish_clock"))
        # a two-argument callback gets rclpy's MessageInfo (the publisher's gid) with each message
        self.create_subscription(MoveCommand, "cmd_move", self._on_move, STREAM)
        self.create_service(ResetEpisode, "reset", self._on_reset)
        self.timer = None
        self.heartbeat = self.create_timer(HEARTBEAT, self._heartbeat, clock=self.steady)
        self._beats = 0
        self.new_episode(first=True)
        self._make_timer()
        self.add_post_set_parameters_callback(self._after_set)

    # --- parameters ------------------------------------------------------------------------
    def p(self, name):
        return self.get_parameter(name).value

    def _validators(self, changing) -> dict:
        """The on-set checks: the frame, and the map file with the edges it will be played with
        (a new map_file, or new edges for the current one)."""
        def map_check(_value):
            return _map_ok(self._value(changing, "map_file"), self._edges(changing))
        return {"frame_id": _frame_ok, "map_file": map_check, "safe_edge": map_check,
                "start_edge": map_check}

    def _value(self, changing, name):
        new = {p.name: p.value for p in changing}
        return new.get(name, self.p(name) if self.has_parameter(name) else PARAMETERS[name].default)

    def _edges(self, changing) -> tuple[str, str]:
        """(safe_edge, start_edge) a map file is checked with: those being set with it, else
        the node's (the defaults while they are being declared)."""
        return (self._value(changing, "safe_edge"), self._value(changing, "start_edge"))

    @property
    def controller(self) -> str:
        """The controller's fully qualified name ('' = anyone)."""
        name = self.p("controller")
        if not name or name.startswith("/"):
            return name
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{name}"

    def _after_set(self, params_) -> None:
        """Post-set callback: the new values are stored; apply what applies now, say when."""
        names = {p.name for p in params_}
        log = self.get_logger()
        if names & {"tick_rate", "lockstep"}:
            self._make_timer()
        if "publish_clock" in names:
            self._clock_publisher(self.p("publish_clock"))
        if names & REPUBLISH:
            self.publish_latched()
        now = sorted(names - NEXT_EPISODE)
        if now:
            log.info(f"parameters {now} take effect now")
        later = sorted(names & NEXT_EPISODE)
        if later and not self._resetting:
            log.info(f"parameters {later} take effect at the next episode "
                     f"(call the reset service to start one now)")

    def _clock_publisher(self, on: bool) -> None:
        if on and self.pub_clock is None:
            self.pub_clock = self.create_publisher(Clock, "/clock", STREAM)
        elif not on and self.pub_clock is not None:
            self.destroy_publisher(self.pub_clock)
            self.pub_clock = None

    def _make_timer(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None
        if not self.p("lockstep"):
            self.timer = self.create_timer(1.0 / self.p("tick_rate"), self._on_frame, clock=self.steady)

    # --- the sim clock ---------------------------------------------------------------------
    def _advance_clock(self) -> None:
        """One step of the sim clock: 1 / tick_rate [s] at the current tick_rate."""
        self._sim_ns += int(round(1e9 / self.p("tick_rate")))

    def sim_time(self) -> Time:
        """The sim clock now, as a message stamp."""
        return Time(sec=self._sim_ns // 1_000_000_000, nanosec=self._sim_ns % 1_000_000_000)

    # --- episodes ----------------------------------------------------------------------------
    def scenario(self) -> Scenario:
        return Scenario(**{n: self.p(n) for n in SCENARIO_NAMES})

    def _build_world(self) -> tuple[HazardWorld, object]:
        sc = self.scenario()
        bm = build.load_map(sc)  # a benchmark map, or map_file's case: its pools and standard pairs
        gmap = bm.map
        world = HazardWorld(gmap, build.flood_config(sc), build.sensor_config(sc),
                            max_steps=sc.steps_limit)
        return world, bm

    def new_episode(self, first: bool = False) -> None:
        """Build and publish the next episode; the sim clock steps once (but for the first), so
        its tick 0 is stamped after everything of the episode before."""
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
        if not first:
            self._advance_clock()
        self.world = world
        self.episode += 1
        self._pending = None
        self._ended_logged = False
        self._ended_at = None
        self._controller_ready = False  # held at tick 0 until the controller answers
        self._start = world.agent
        self._trail = Path()
        self._trail_cells = []
        mode = "lockstep" if self.p("lockstep") else f"{self.p('tick_rate'):g} ticks/s"
        self.get_logger().info(
            f"episode {self.episode}: {world.map.width}x{world.map.height} map, flood "
            f"{world.flood.kind} ({FLOOD_TYPES[world.flood.kind]}), start {world.agent}, "
            f"safe point {world.goal}, {mode}; paused at tick 0 until {self._who()} sends a "
            f"command")
        self._episode_start = self._header().stamp
        self.publish_latched(forecast=True)
        self.publish_tick()

    def _who(self) -> str:
        return f"the controller {self.controller}" if self.controller else "a controller"

    def publish_latched(self, forecast: bool = False) -> None:
        """Map, safe zone and goal (and the forecast at an episode's start): latched."""
        w = self.world
        header = self._header()
        res = self.p("resolution")
        self.pub_map.publish(convert.occupancy(w.map.obstacles, header, res))
        self.pub_safe.publish(convert.occupancy(w.map.safe, header, res))
        self.pub_goal.publish(convert.cell_pose(w.goal, w.map.height, header, res))
        if forecast:
            fc = FloodForecast(header=header, episode=self.episode, run_id=self.run_id,
                               width=w.map.width, height=w.map.height)
            fc.arrival = convert.arrival_to_msg(w.arrival).tolist()
            self.pub_forecast.publish(fc)
        else:  # frame or resolution changed: the per-tick grids and the trail too
            self._trail.poses = [convert.cell_pose(c, w.map.height, header, res)
                                 for c in self._trail_cells]
            self._trail_sent = 0.0
            self._markers_sent = -1e9
            self.publish_tick()

    def _header(self) -> Header:
        h = Header()
        h.frame_id = self.p("frame_id")
        if self.pub_clock is not None:
            h.stamp = self.sim_time()
        else:
            h.stamp = self.get_clock().now().to_msg()  # sim time under use_sim_time:=true
        return h

    def publish_tick(self, resend: bool = False) -> None:
        """Every per-tick message (and /clock) with one stamp. ``resend``: the same tick again
        (a frame while nothing advances, a heartbeat): the latched outcome and trail are not
        sent again."""
        self._sent = True
        self._sent_at = time.monotonic()
        w = self.world
        header = self._header()
        res = self.p("resolution")
        hazard = w.hazard_mask()
        n = int(hazard.sum())
        self.pub_flood.publish(convert.occupancy(hazard, header, res))
        self.pub_state.publish(FloodState(
            header=header, episode=self.episode, run_id=self.run_id, tick=w.tick,
            flood_type=w.flood.kind, spread=w.flood.spread, speed=w.flood.speed,
            onset=w.flood.onset, flooded_cells=n, flooded_fraction=n / hazard.size))
        prox = w.proximity()
        self.pub_prox.publish(ProximityGrid(header=header, episode=self.episode, tick=w.tick,
                                            size=prox.shape[0], cells=prox.tobytes()))
        s = w.sonar()
        self.pub_sonar.publish(SonarRanges(header=header, episode=self.episode, tick=w.tick,
                                           north=int(s[0]), east=int(s[1]), south=int(s[2]),
                                           west=int(s[3]), max_range=w.sensors.sonar_range))
        pose = convert.cell_pose(w.agent, w.map.height, header, res)
        self.pub_pose.publish(pose)
        now = time.monotonic()
        if not resend and (w.tick == 0 or w.done or now - self._markers_sent >= MARKERS_PERIOD):
            # at most 11 times a second (and at the episode's start and end): a 256x256 map's
            # safe zone is thousands of cubes, whose serialization was most of a lockstep tick
            self._markers_sent = now
            fm, key = self._fixed_markers, (res, w.map.height, self._start)
            if fm is None or fm[0] is not w.map or fm[1] != key:  # the map object: kept here
                fm = self._fixed_markers = (w.map, key, convert.fixed_markers(
                    header, res, w.map.height, self._start, w.map.safe))
            self.pub_markers.publish(convert.world_markers(header, res, w.map.height, w.agent,
                                                           self._start, w.map.safe, fm[2]))
        if len(self._trail_cells) <= w.tick:  # one pose per tick (a heartbeat re-sends a tick)
            self._trail_cells.append(w.agent)
            self._trail.poses.append(pose)
        if not resend and (w.tick == 0 or w.done or now - self._trail_sent >= TRAIL_PERIOD):
            # the whole path each time: at most 10 times a second, so a fast lockstep graph
            # does not serialize a growing path on every tick (and at the episode's start/end)
            self._trail_sent = now
            self._trail.header = header
            self.pub_trail.publish(self._trail)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=header.stamp))
        if not resend and (w.tick == 0 or w.done):
            self.publish_outcome(header)

    def publish_outcome(self, header=None) -> None:
        w = self.world
        status = {Status.RUNNING: EpisodeOutcome.RUNNING, Status.SUCCEEDED: EpisodeOutcome.SUCCEEDED,
                  Status.FAILED: EpisodeOutcome.FAILED, Status.TIMED_OUT: EpisodeOutcome.TIMED_OUT}[w.status]
        if w.status == Status.RUNNING:
            reason = ("running" if self._controller_ready else
                      f"paused at tick {w.tick}: waiting for {self._who()} to send a command")
        else:
            reason = {Status.SUCCEEDED: "reached the safe zone",
                      Status.FAILED: "the hazard reached the robot: citizen lost",
                      Status.TIMED_OUT: f"no rescue within {w.max_steps} ticks"}[w.status]
        start = self._start
        self.pub_outcome.publish(EpisodeOutcome(
            header=header or self._header(), status=status, episode=self.episode,
            run_id=self.run_id, start=self._episode_start, tick=w.tick, max_steps=w.max_steps,
            start_x=start[0],
            start_y=start[1], agent_x=w.agent[0], agent_y=w.agent[1], reason=reason))
        if w.done and not self._ended_logged:
            self._ended_logged = True
            self._ended_at = time.monotonic()
            then = (f"; the next episode starts in {self.p('loop_delay'):g} s" if self.p("loop")
                    else "; loop is off: call the reset service for another")
            self.get_logger().info(f"episode {self.episode} ended at tick {w.tick}: "
                                   f"{w.status.name} ({reason}){then}")

    # --- dynamics ----------------------------------------------------------------------------
    def _apply(self, action: int | None) -> None:
        w = self.world
        if w.done:
            return
        if action is not None and action != STAY:
            w.move(action)
        if self.p("lockstep"):
            self._advance_clock()  # real time: the frame stepped it
        w.advance()
        self._advanced = True
        self.publish_tick()

    def _set_ready(self, ready: bool, why: str) -> None:
        if ready == self._controller_ready:
            return
        self._controller_ready = ready
        self.get_logger().info(why)
        self.publish_outcome()

    # --- who drives: the graph's word, not the message's --------------------------------------
    def _refresh_gids(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._gids_at < GRAPH_REFRESH:
            return
        self._gids_at = now
        self._gids = {bytes(i.endpoint_gid): _fqn(i.node_namespace, i.node_name)
                      for i in self.get_publishers_info_by_topic(self.pub_cmd_name)}
        if self._bound is not None and self._bound not in self._gids:
            self.get_logger().info(f"the controller's cmd_move publisher ({_short(self._bound)}) "
                                   f"left the graph; the next one of {self.controller} is bound")
            self._bound = None

    def _graph_refusal(self) -> tuple[str | None, bytes | None]:
        """(why the graph does not let a command through now, or None; the controller's
        publisher gid). Commands pass only while the controller's one publisher is alone on
        cmd_move: rclpy's MessageInfo here names no publisher, so with a second publisher on
        the topic no message could be told from a spoofed one."""
        self._refresh_gids()
        mine = [g for g, n in self._gids.items() if n == self.controller]
        others = sorted({n or "an unnamed node" for n in self._gids.values()} - {self.controller})
        if len(mine) > 1:
            return (f"{len(mine)} nodes named {self.controller} publish cmd_move (duplicate node "
                    f"names: rename or stop one)"), None
        if others:
            return (f"cmd_move also has publisher(s) {', '.join(others)}, not the controller "
                    f"{self.controller}"), None
        if not mine:
            return f"the controller {self.controller} has no cmd_move publisher in the graph", None
        return None, mine[0]

    def _authorized(self, msg: MoveCommand, info) -> bool:
        """Whether the graph says this command is the controller's, whatever its controller
        field says: the controller's publisher is alone on the topic, and the message's
        publication sequence number is the last one + 1 (a publisher the graph does not show
        yet has its own sequence). A break refuses that message and resynchronizes; the first
        message after binding only starts the sequence (the controller re-sends). Each refused
        burst is warned."""
        if not self.controller:
            return True
        why, gid = self._graph_refusal()
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        if why is None:
            if gid != self._bound:
                self._bound, self._seq = gid, None
                self.get_logger().info(f"controller {self.controller} bound: its cmd_move "
                                       f"publisher {_short(gid)} drives the robot")
            if seq is None:  # an rmw without sequence numbers: the graph alone decides
                return True
            last, self._seq = self._seq, seq
            now = time.monotonic()
            if last is not None and seq == last + 1 and now >= self._suspect_until:
                return True
            if last is None:
                return False  # the first message after binding only starts the sequence
            if seq != last + 1:  # distrust every command until discovery has had time to
                self._suspect_until = now + SETTLE  # show the other publisher in the graph
                self._gids_at = -1.0
            why = (f"message {seq} does not continue the controller's sequence (last {last}): "
                   f"a publisher not in the graph yet (or a lost message); commands wait "
                   f"{SETTLE:g} s for the graph")
        now = time.monotonic()
        if now - self._refused_at >= BURST_GAP:
            claim = f" (its controller field says {msg.controller!r})" if msg.controller else ""
            self.get_logger().warning(f"refused cmd_move{claim}: {why}; the robot holds")
        self._refused_at = now
        return False

    def _on_move(self, msg: MoveCommand, info) -> None:
        """``info``: rclpy's MessageInfo (two parameters, so rclpy passes it)."""
        w = self.world
        log = self.get_logger()
        if not self._authorized(msg, info):
            return
        if msg.action > STAY:
            log.warning(f"ignoring move command with action {msg.action} (0-8 allowed)",
                        throttle_duration_sec=WARN_EVERY)
            return
        if w.done:
            return
        lockstep = self.p("lockstep")
        if (lockstep or msg.tick) and msg.tick != w.tick:
            log.debug(f"ignoring stale command for tick {msg.tick} (now {w.tick})")
            return
        if not self._controller_ready:
            self._set_ready(True, f"episode {self.episode}: {self._who()} is here; "
                                  f"{'stepping' if lockstep else 'ticking'} from tick {w.tick}")
        if lockstep:
            self._apply(msg.action)
        else:
            self._pending = msg.action

    def _on_frame(self) -> None:
        """Real time, every 1 / tick_rate s: the clock steps; the episode advances one tick if
        it runs, else the current state is sent again (waiting, paused, between episodes)."""
        w = self.world
        if w.done and self.p("loop") and self._ended_at is not None and \
                time.monotonic() - self._ended_at >= self.p("loop_delay"):
            self.new_episode()  # steps the clock itself
            return
        self._advance_clock()
        if self._controller_ready and not w.done:
            why = self._graph_refusal()[0] if self.controller else (
                None if self.count_publishers(self.pub_cmd_name) else "no cmd_move publisher")
            if why:
                self._set_ready(False, f"episode {self.episode}: paused at tick {w.tick}: {why}")
        if not self._controller_ready or w.done:
            self.publish_tick(resend=True)
            return
        action, self._pending = self._pending, None
        self._apply(action)

    @property
    def pub_cmd_name(self) -> str:
        return self.resolve_topic_name("cmd_move")

    def _heartbeat(self) -> None:
        """Every 0.25 s: re-send the state if nothing was sent since the last beat (lockstep
        between commands; real time only below 1 Hz, after 1 s, so ``ros2 topic hz`` reads
        tick_rate), so the world is never silent; start the next lockstep episode (loop);
        watch the graph."""
        w = self.world
        if self.p("lockstep") and w.done and self.p("loop") and self._ended_at is not None and \
                time.monotonic() - self._ended_at >= self.p("loop_delay"):
            self.new_episode()
        elif not self._sent and (self.p("lockstep") or
                                 time.monotonic() - self._sent_at >= REALTIME_FLOOR):
            self.publish_tick(resend=True)
        self._sent = False
        self._beats += 1
        if self._beats % 8 == 0:
            self._watch_graph()

    def _watch_graph(self) -> None:
        """Every 2 s: say what keeps the controller's commands out (a foreign publisher, a
        duplicate controller name), once per change; a second /clock publisher."""
        log = self.get_logger()
        if self.controller:
            self._refresh_gids(force=True)
            why = self._graph_refusal()[0]
            if why and why != self._graph_why and self._gids:
                log.warning(f"{why}: commands are refused while it lasts")
            self._graph_why = why
        if self.pub_clock is not None and self.count_publishers("/clock") > 1:
            log.warning("another node publishes /clock too: /clock is global, so run one graph "
                        "with publish_clock:=true per ROS_DOMAIN_ID", throttle_duration_sec=30.0)

    def _on_reset(self, request, response):
        """Set the request's values as parameters, all or nothing, through the one validation
        path of start-up and ``ros2 param set`` (``e`` is ``E``; ``seed: -5`` is refused
        naming the range; -1 / -2 keep, as the service definition says); then a new episode.
        Every request and its result are logged."""
        log = self.get_logger()
        overrides = []
        if request.seed != ResetEpisode.Request.FROM_SEED:  # -1 keeps the seed
            overrides.append(Parameter("seed", value=int(request.seed)))
        if request.map_index != -1:
            overrides.append(Parameter("map_index", value=int(request.map_index)))
        if request.pair_index != ResetEpisode.Request.KEEP:
            overrides.append(Parameter("pair_index", value=int(request.pair_index)))
        if request.flood_type:
            overrides.append(Parameter("flood_type", value=request.flood_type))
        asked = ", ".join(f"{p.name} {p.value!r}" for p in overrides) or "the current settings"
        if overrides:
            self._resetting = True
            try:
                result = self.set_parameters_atomically(overrides)  # all or nothing
            except Exception as exc:  # noqa: BLE001 - rclpy raises on a wrong type
                result = SetParametersResult(successful=False, reason=str(exc))
            finally:
                self._resetting = False
            if not result.successful:
                response.success, response.message = False, f"refused, nothing changed: {result.reason}"
                log.warning(f"reset with {asked}: {response.message}")
                return response
        try:
            self.new_episode()
        except (ValueError, OSError) as exc:
            response.success, response.message = False, str(exc)
            log.warning(f"reset with {asked}: {exc}")
            return response
        w = self.world
        response.success = True
        response.message = f"episode {self.episode} started"
        log.info(f"reset with {asked}: {response.message}")
        response.episode = self.episode
        response.start_x, response.start_y = w.agent
        response.goal_x, response.goal_y = w.goal
        return response


def _fqn(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def _short(gid: bytes | None) -> str:
    return "gid " + (gid.hex()[:12] if gid else "?")


HELP = __doc__ + "\nParameters (--ros-args -p name:=value):\n"


def main(args=None) -> int:
    return spin_node(WorldNode, "world", args,
                     help=HELP + params.help_text(WORLD))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
