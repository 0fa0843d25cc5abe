"""``ros2 run segway_agent agent``: the robot's phase machine (see :mod:`segway_agent.phases`).

Subscribes (relative names): ``map``, ``safe_zone``, ``flood``, ``pose``, ``goal`` (the Action
phase's full observation), ``proximity``, ``sonar``, ``hazard_regions`` (what Insurance keeps),
``flood_state`` (the tick), ``outcome`` and ``sensor_failure`` (hazard_msgs/SensorFailure).
Publishes ``cmd_move`` (hazard_msgs/MoveCommand, signed with this node's name: the world obeys
only its controller) once per world tick, ``phase`` (hazard_msgs/AgentPhase, latched) on every
transition and ``plan`` (nav_msgs/Path, latched): the A* plan of the Action phase, empty when
there is none.

In INSURANCE the node stops reading the flood (the sensors that failed), and acts greedily on
its Q-tables (``qtable`` parameter; empty = the shipped Insurance policy, trained once on
generated training maps for every map, docs/insurance-transfer.md) over the key built from the
proximity grid, sonar and station vector, plus, when the table's keys hold it, the map prior
(the way home on its static map from its pose, ``hazard_sim.world.MapPrior``), exactly as
``HazardWorld.key()`` builds it.
The observation's shape is not a parameter: it comes with every message (``ProximityGrid.size``,
``SonarRanges.max_range``, ``HazardRegions.regions_per_side`` / ``forecast_ticks``) and is checked
against the table's; a mismatch is logged naming the field, and Insurance then stays put.

Episodes are named by the world's ``(run_id, episode)``: a new one (also a restarted world, even
in mid-episode) puts the agent back in PERCEPTION. The sensors belong to the robot: a failure
that arrives after an episode ended applies to the next one. ``sensor_failure`` with ``tick: N``
lands at tick N (at most :data:`MAX_SCHEDULED` pending; later ticks than the episode's step
limit are refused).

Liveness: the world sends its state at least every 0.25 s, between episodes too. After
``world_timeout`` seconds (steady time) without a world message the agent logs a warning and
publishes a phase message (phase unchanged, reason "the world is silent ..."); when the world is
back it says so the same way (a restarted world also starts a new episode).
"""

from __future__ import annotations

import bisect
import sys
import time
from pathlib import Path as FsPath

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from hazard_msgs.msg import (AgentPhase, EpisodeOutcome, FloodState, HazardRegions, MoveCommand,
                             ProximityGrid, SensorFailure, SonarRanges)
from hazard_sim.grid import HAZARD, OBSTACLE
from hazard_sim.nodes.common import convert, params
from hazard_sim.nodes.common.qos import LATCHED, STREAM
from hazard_sim.nodes.common.runner import spin_node
from hazard_sim.sensors import observation_key
from hazard_sim.world import MapPrior

from ..phases import Phase, PhaseMachine, Transition
from ..policies import AStarPolicy, deployed_policy, deploys_shield
from ..qtable import QTableError, load_learner, observation_sensors
from .declarations import AGENT

# the shipped transfer policy (segway_agent.transfer.INSURANCE_QTABLE): it beats the per-cell
# default_qtable.npz on unseen validation maps of the default cell (32 sparse A, memory 32:
# 93 % against 82 %; docs/insurance-transfer.md)
DEFAULT_QTABLE = FsPath(__file__).resolve().parent.parent / "data" / "insurance_qtable.npz"
PARAMETERS = {s.name: s for s in AGENT}
MAX_SCHEDULED = 64  # pending sensor failures/restores with a future tick
THROTTLE = 2.0  # [s] repeated log lines (failure storms, mismatches)
#: (table field, message, message field, world parameter) of the observation check
OBSERVATION_FIELDS = (("window", "proximity", "size", "window"),
                      ("sonar_range", "sonar", "max_range", "sonar_range"),
                      ("regions", "hazard_regions", "regions_per_side", "regions"),
                      ("forecast", "hazard_regions", "forecast_ticks", "forecast"))
PER_TICK = ("flood_state", "pose", "flood", "proximity", "sonar", "hazard_regions")
WORLD_TOPICS = {"flood_state"}  # sent by the world only, with its run_id (and outcome)
WATCH_PERIOD = 0.1  # [s] how often the agent checks that the world still talks


def load_tables(path: str, seed: int, memory: int):
    """The Insurance policy and the table's metadata; ``seed`` seeds its tie-breaking,
    ``memory`` is its loop-breaking memory [steps]."""
    learner, meta = load_learner(path)
    observation_sensors(meta, path)  # a bad observation record: refused here, not at the failure
    learner.rng.seed(seed)
    return deployed_policy(learner, meta, memory), meta


def uses_station(meta: dict) -> bool:
    """Whether the table's keys hold the station vector (files before the option do)."""
    return bool(meta.get("observation", {}).get("station", True))


def uses_home(meta: dict) -> bool:
    """Whether the table's keys end in the map prior (``hazard_sim.core.home_plan``; files
    before the option do not)."""
    return bool(meta.get("observation", {}).get("home", False))


def table_prior(meta: dict, obstacles, safe) -> MapPrior:
    """The map prior the table's keys were made with (its memory of water, margin and
    tie-break: ``qtable.observation_sensors``) on the map ``obstacles`` / ``safe``."""
    s = observation_sensors(meta)
    return MapPrior(obstacles, safe, s.recall, None, *s.recall_margins, straight=s.home_straight)


def tables_summary(meta: dict, path: str) -> str:
    """The start-up line about the Insurance tables: the station's regions and forecast only
    when the table's keys hold the station vector."""
    obs = meta.get("observation", {})
    s = observation_sensors(meta)
    margin, _ = s.recall_margins
    station = (f"regions {obs.get('regions')}, forecast {obs.get('forecast')}" if uses_station(meta)
               else "no station vector in its keys")
    return (f"Insurance policy: {meta['learner']} Q-tables from {path} ({meta.get('n_states', '?')} "
            f"states; window {obs.get('window')}, sonar range {obs.get('sonar_range')}, {station}"
            + (", the map prior: the way home on the map from the pose" if uses_home(meta) else "")
            + (", around the water seen this episode" if s.recall else "")
            + (f", {margin} cells off it" if margin else "")
            + (", first steps by a straight-line tie-break" if s.home_straight else "")
            + ("; deployed with the shield" if deploys_shield(meta) else "") + ")")


class AgentNode(Node):
    def __init__(self, **kwargs) -> None:
        self._in_code_overrides = params.in_code(kwargs)
        super().__init__("agent", **kwargs)
        self.add_on_set_parameters_callback(self._check_parameters)
        params.declare(self, AGENT)
        p = self.get_parameter
        self.qtable_path = p("qtable").value or str(DEFAULT_QTABLE)
        self.learner_policy, self.table_meta = load_tables(self.qtable_path, p("seed").value,
                                                           p("memory").value)
        self.astar = AStarPolicy(forecast=False, margin=p("astar_margin").value, seed=p("seed").value)
        self.machine = PhaseMachine(boarding_ticks=p("boarding_ticks").value)
        self._log_tables()

        self.latest: dict[str, object] = {}
        self.scheduled: list[tuple[int, int, bool, str]] = []  # (tick, order, failed, reason)
        self._order = 0
        self.key: tuple[str, int] | None = None  # (run_id, episode) of the world's episode
        self.max_steps = 0
        self.acted_tick = -1
        self._last_cmd: MoveCommand | None = None
        self._mismatch: str | None = None
        self._checked = False  # the observation was checked against the tables this episode
        self._prior: MapPrior | None = None  # the episode's map prior (reset per episode)
        self._prior_tick = -1
        self._prior_src: tuple[int, int] = (0, 0)
        self._replans = -1
        self._plan_empty = True
        self.name = self.get_fully_qualified_name()
        self.pub_cmd = self.create_publisher(MoveCommand, "cmd_move", STREAM)
        self.pub_phase = self.create_publisher(AgentPhase, "phase", LATCHED)
        self.pub_plan = self.create_publisher(Path, "plan", LATCHED)
        for name, typ, qos in (("map", OccupancyGrid, LATCHED), ("safe_zone", OccupancyGrid, LATCHED),
                               ("flood", OccupancyGrid, LATCHED), ("goal", PoseStamped, LATCHED),
                               ("pose", PoseStamped, STREAM), ("proximity", ProximityGrid, STREAM),
                               ("sonar", SonarRanges, STREAM), ("hazard_regions", HazardRegions, STREAM),
                               ("flood_state", FloodState, STREAM)):
            self.create_subscription(typ, name, self._store(name), qos)
        self.create_subscription(EpisodeOutcome, "outcome", self._on_outcome, LATCHED)
        self.create_subscription(SensorFailure, "sensor_failure", self._on_failure, STREAM)
        self.add_post_set_parameters_callback(self._after_set)
        self._heard = time.monotonic()  # last message from the world [s, monotonic]
        self._silent = False
        self._ever_heard = False
        self._back = ""  # "the world is back ..." for the restarted world's first phase message
        self.create_timer(WATCH_PERIOD, self._watch_world,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._publish(Transition(Phase.PERCEPTION, Phase.PERCEPTION, "waiting for a hazard signal", 0))

    # --- liveness ----------------------------------------------------------------------------
    def _world_heard(self, run_id: str) -> None:
        now = time.monotonic()
        if self._silent:
            self._silent = False
            back = (f"the world is back after {now - self._heard:.1f} s of silence"
                    if self._ever_heard else "the world is here")
            if self.key is not None and run_id != self.key[0]:
                self._back = back  # a restarted world: said with the new episode's message
            else:
                self._note(back)
        self._heard = now
        self._ever_heard = True

    def _watch_world(self) -> None:
        limit = self.get_parameter("world_timeout").value
        if not limit or self._silent:
            return
        quiet = time.monotonic() - self._heard
        if quiet >= limit:
            self._silent = True
            what = ("the world is silent: no message for" if self._ever_heard else
                    "no world yet: nothing heard from it in")
            self._note(f"{what} {quiet:.1f} s (world_timeout {limit:g} s); holding in "
                       f"{self.machine.phase.name}", warn=True)

    def _note(self, reason: str, warn: bool = False) -> None:
        """A phase message with the phase unchanged (``ros2 topic echo /phase`` shows it)."""
        ph = self.machine.phase
        tick = max(self.tick, 0)
        msg = AgentPhase(phase=int(ph), previous=int(ph), reason=reason, tick=tick)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._frame()
        self.pub_phase.publish(msg)
        text = f"phase {ph.name} (tick {tick}): {reason}"
        if warn:  # two call sites: rclpy keeps one severity per call site
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    # --- parameters ----------------------------------------------------------------------
    def _log_tables(self) -> None:
        self.get_logger().info(tables_summary(self.table_meta, self.qtable_path))

    def _check_parameters(self, params_) -> SetParametersResult:
        res = params.check(PARAMETERS, params_)
        if not res.successful or not hasattr(self, "machine"):
            return res  # at declaration, __init__ loads the table itself
        for prm in params_:
            if prm.name == "qtable":
                path = prm.value or str(DEFAULT_QTABLE)
                seed = next((q.value for q in params_ if q.name == "seed"),
                            self.get_parameter("seed").value)
                memory = next((q.value for q in params_ if q.name == "memory"),
                              self.get_parameter("memory").value)
                try:
                    self._new_tables = (path, *load_tables(path, seed, memory))
                except QTableError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return res

    def _after_set(self, params_) -> None:
        names = {p.name: p.value for p in params_}
        if "qtable" in names:
            self.qtable_path, self.learner_policy, self.table_meta = self._new_tables
            self._mismatch = None
            self._prior = None  # rebuilt with the new table's recall (its memory starts over)
            self._log_tables()
        elif "seed" in names:
            self.learner_policy.learner.rng.seed(names["seed"])
        if "memory" in names and "qtable" not in names:
            self.learner_policy.memory = names["memory"]
            self.learner_policy.reset()
        if "seed" in names:
            self.astar.rng = np.random.default_rng(names["seed"])
        if "astar_margin" in names:
            self.astar.margin = names["astar_margin"]
            self.astar.reset()  # replan with the new margin
        if "boarding_ticks" in names:
            self.machine.boarding_ticks = names["boarding_ticks"]
        self.get_logger().info(f"parameters {sorted(names)} take effect now")

    # --- inputs ------------------------------------------------------------------------------
    def _store(self, name):
        def cb(msg):
            if name in WORLD_TOPICS:
                self._world_heard(msg.run_id)
            if name == "flood_state" and self._last_cmd is not None and msg.tick == self.acted_tick \
                    and (msg.run_id, msg.episode) == self.key and not self.machine.phase.terminal:
                # the world re-sends a tick only while it has no command for it: ours was lost
                # (e.g. sent before the world's subscription matched); send it again
                self.pub_cmd.publish(self._last_cmd)
            self.latest[name] = msg
            if name in ("map", "safe_zone"):
                self.latest.pop(name + "_array", None)
                self.latest.pop(name + "_mask", None)
            self._maybe_act()
        return cb

    @property
    def tick(self) -> int:
        st = self.latest.get("flood_state")
        return -1 if st is None or (st.run_id, st.episode) != self.key else st.tick

    def _on_failure(self, msg: SensorFailure) -> None:
        log = self.get_logger()
        what = "failure" if msg.failed else "restore"
        if msg.tick > max(self.tick, 0):
            if self.max_steps and msg.tick > self.max_steps:
                log.warning(f"sensor {what} for tick {msg.tick} refused: past the episode's step "
                            f"limit ({self.max_steps} ticks)", throttle_duration_sec=THROTTLE)
                return
            if len(self.scheduled) >= MAX_SCHEDULED:
                log.warning(f"sensor {what} for tick {msg.tick} refused: {MAX_SCHEDULED} already "
                            f"pending", throttle_duration_sec=THROTTLE)
                return
            self._order += 1
            bisect.insort(self.scheduled, (msg.tick, self._order, msg.failed, msg.reason))
            log.info(f"sensor {what} scheduled for tick {msg.tick}", throttle_duration_sec=THROTTLE)
            return
        self._apply_failure(msg.failed, max(self.tick, 0), msg.reason)
        self._maybe_act()

    def _apply_failure(self, failed: bool, tick: int, reason: str) -> None:
        same = failed == self.machine.sensors_failed
        t = self.machine.on_sensor_failure(failed, tick, reason)
        if t is not None:
            self._publish(t, throttle=True)  # every change on /phase; a storm's logs throttled
        elif not same:
            what = "failure" if failed else "restore"
            phase = self.machine.phase
            later = ("; it applies to the next episode" if phase.terminal else
                     "; it applies when the robot leaves PERCEPTION" if phase == Phase.PERCEPTION
                     else "")
            self.get_logger().info(f"sensor {what} noted in phase {phase.name}{later}",
                                   throttle_duration_sec=THROTTLE)

    def _on_outcome(self, msg: EpisodeOutcome) -> None:
        self._world_heard(msg.run_id)
        key = (msg.run_id, msg.episode)
        if key != self.key:
            if msg.status != EpisodeOutcome.RUNNING:
                return  # the end of an episode this agent never played
            self._new_episode(msg, key)
            return
        if msg.status == EpisodeOutcome.RUNNING:
            return
        t = self.machine.on_outcome(msg.status == EpisodeOutcome.SUCCEEDED, msg.tick, msg.reason)
        if t is not None:
            self._publish(t)
            self._publish_plan(None)

    def _new_episode(self, msg: EpisodeOutcome, key: tuple[str, int]) -> None:
        restarted = self.key is not None and key[0] != self.key[0]
        first = self.key is None
        self.key = key
        self.max_steps = msg.max_steps
        self.machine.reset(keep_sensors=True)
        self.astar.reset()
        self.learner_policy.reset()  # the loop-breaking memory is per episode
        self.acted_tick = -1
        self._last_cmd = None
        self._mismatch = None
        self._checked = False
        self._prior: MapPrior | None = None  # the map prior of this episode (its memory of water)
        self._prior_tick = -1
        self._prior_src: tuple[int, int] = (0, 0)  # ids of the map / safe_zone messages it read
        for name in PER_TICK:  # drop what an older episode (or a dead world) sent; pose and
            m = self.latest.get(name)  # flood carry no episode, but match by stamp (_same_tick)
            if m is not None and hasattr(m, "episode") and (
                    m.episode != msg.episode or getattr(m, "run_id", msg.run_id) != msg.run_id):
                del self.latest[name]
        sensors = "; sensors still failed" if self.machine.sensors_failed else ""
        if first:
            self.get_logger().info(f"world run {msg.run_id[:8]} episode {msg.episode}{sensors}")
        else:
            why = f"the world restarted (run {msg.run_id[:8]})" if restarted else "a new episode"
            if self._back:
                why, self._back = f"{why}; {self._back}", ""
            self._publish(Transition(Phase.PERCEPTION, Phase.PERCEPTION,
                                     f"episode {msg.episode}, {why}: waiting for a hazard "
                                     f"signal{sensors}", 0))
        self._publish_plan(None)
        self._maybe_act()

    def _publish(self, t: Transition, throttle: bool = False) -> None:
        msg = AgentPhase(phase=int(t.phase), previous=int(t.previous), reason=t.reason, tick=t.tick)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._frame()
        self.pub_phase.publish(msg)
        text = (f"phase {t.phase.name} (tick {t.tick}): {t.reason}" if t.phase == t.previous else
                f"phase {t.previous.name} -> {t.phase.name} (tick {t.tick}): {t.reason}")
        if throttle:  # its own call site, so throttling never hides another kind of change
            self.get_logger().info(text, throttle_duration_sec=0.5)
        else:
            self.get_logger().info(text)

    def _frame(self) -> str:
        m = self.latest.get("map")
        return m.header.frame_id if m is not None else "map"

    def _publish_plan(self, cells, height: int = 0, resolution: float = 1.0) -> None:
        """The A* plan as nav_msgs/Path (cells from the robot's); None = no plan."""
        if cells is None and self._plan_empty:
            return
        path = Path()
        path.header.stamp = self.get_clock().now().to_msg()
        path.header.frame_id = self._frame()
        if cells:
            path.poses = [convert.cell_pose(c, height, path.header, resolution) for c in cells]
        self._plan_empty = not cells
        self.pub_plan.publish(path)

    # --- acting ------------------------------------------------------------------------------
    def _same_tick(self, *names) -> bool:
        st = self.latest.get("flood_state")
        if st is None:
            return False
        for n in names:
            m = self.latest.get(n)
            if m is None:
                return False
            if hasattr(m, "tick"):
                if m.tick != st.tick or getattr(m, "episode", st.episode) != st.episode:
                    return False
            elif m.header.stamp != st.header.stamp:
                return False
        return True

    def _array(self, name) -> np.ndarray:
        key = name + "_array"
        if key not in self.latest:
            self.latest[key] = convert.grid_array(self.latest[name])
        return self.latest[key]

    def _mask(self, name) -> np.ndarray:
        """Per latched message, once: ``map`` as cell codes without the water (OBSTACLE, else
        0), ``safe_zone`` as a bool mask (a 256x256 map's were rebuilt every tick)."""
        key = name + "_mask"
        if key not in self.latest:
            marked = self._array(name) > convert.OCCUPIED
            self.latest[key] = (np.where(marked, OBSTACLE, 0).astype(np.uint8) if name == "map"
                                else marked)
        return self.latest[key]

    def _observation_mismatch(self) -> str | None:
        """What in the messages differs from the Q-table's observation, or None."""
        obs = self.table_meta.get("observation", {})
        for field, topic, attr, param in OBSERVATION_FIELDS:
            if topic == "hazard_regions" and not uses_station(self.table_meta):
                continue  # the report's E = (F, S): the station vector is not in the key
            got = getattr(self.latest[topic], attr)
            if field in obs and obs[field] != got:
                return (f"the Q-table {self.qtable_path} was trained with {field} {obs[field]}, but "
                        f"{topic} carries {attr} {got} (the world's or station's parameter "
                        f"{param})")
        return None

    def _observe_prior(self) -> MapPrior | None:
        """The episode's :class:`~hazard_sim.world.MapPrior`, this tick's window observed into
        it once (every tick, in every phase: its memory of water, ``sensors.recall``, holds
        what the proximity window showed, as the engine's does); None until the map, the safe
        zone, and this tick's pose and proximity are in. A new ``map`` or ``safe_zone`` message
        with other content (a restarted world's, arriving late) starts it over; a pose off the
        map or a window of another size is logged and skipped, never raised out of a callback."""
        if "map" not in self.latest or "safe_zone" not in self.latest or \
                not self._same_tick("proximity", "pose"):
            return None
        t = self.tick
        if t < 0:
            return None
        src = (id(self.latest["map"]), id(self.latest["safe_zone"]))
        if self._prior is None or src != self._prior_src:  # once per map message, not per call
            obst, safe = self._mask("map") == OBSTACLE, self._mask("safe_zone")
            p = self._prior
            if p is None or p.obstacles.shape != obst.shape or not (
                    np.array_equal(p.obstacles, obst) and np.array_equal(p.safe, safe)):
                # a new episode, or another map: what was seen on the old one says nothing
                self._prior = table_prior(self.table_meta, obst, safe)
            self._prior_src = src
        if self._prior_tick != t:
            prox = self.latest["proximity"]
            n = prox.size
            try:
                self._prior.observe(np.frombuffer(bytes(prox.cells), np.uint8).reshape(n, n),
                                    self._pose_cell())
            except ValueError as exc:
                self.get_logger().warning(f"map prior skipped at tick {t}: {exc}",
                                          throttle_duration_sec=THROTTLE)
                return None
            self._prior_tick = t
        return self._prior

    def _pose_cell(self) -> tuple[int, int]:
        return convert.pose_cell(self.latest["pose"], self._mask("map").shape[0],
                                 self.latest["map"].info.resolution)

    def _maybe_act(self) -> None:
        if uses_home(self.table_meta):
            self._observe_prior()
        phase = self.machine.phase
        t = self.tick
        if phase.terminal or t < 0 or t == self.acted_tick:
            return
        while self.scheduled and self.scheduled[0][0] <= t:
            _, _, failed, reason = self.scheduled.pop(0)
            self._apply_failure(failed, t, reason)
            phase = self.machine.phase
            if phase.terminal:
                return
        if not self._checked and self._same_tick("proximity", "sonar", "hazard_regions"):
            self._checked = True  # once per episode, in any phase: say so before Insurance
            why = self._observation_mismatch()
            if why is not None:
                self.get_logger().warning(f"observation does not match the Q-tables: {why}; "
                                          f"Insurance would stay put")
        if phase == Phase.PERCEPTION:
            if not self._same_tick("hazard_regions"):
                return
            tr = self.machine.on_regions(bytes(self.latest["hazard_regions"].regions), t)
            if tr is None:
                self._command(MoveCommand.STAY, t)
                return
            self._publish(tr)
            phase = self.machine.phase
        if phase == Phase.ACTION:
            if not self._same_tick("pose", "flood") or "map" not in self.latest or "safe_zone" not in self.latest:
                return
            codes = self._mask("map").copy()
            safe = self._mask("safe_zone")  # one array per message: the planner's zone cache holds
            codes[convert.grid_mask(self.latest["flood"])] = HAZARD
            res = self.latest["map"].info.resolution
            cell = convert.pose_cell(self.latest["pose"], codes.shape[0], res)
            goal = None
            if "goal" in self.latest:
                goal = convert.pose_cell(self.latest["goal"], codes.shape[0], res)
            action = self.astar.act_full(codes, cell, safe, goal, None, t)
            self._command(action, t)
            if self.astar.replans != self._replans:
                self._replans = self.astar.replans
                plan = self.astar.last_plan
                self._publish_plan([cell, *plan.path] if plan is not None and plan.found else None,
                                   codes.shape[0], res)
        elif phase == Phase.INSURANCE:
            if not self._same_tick("proximity", "sonar", "hazard_regions"):
                return
            self._publish_plan(None)
            why = self._observation_mismatch()
            if why is not None:
                if why != self._mismatch:
                    self._mismatch = why
                    self.get_logger().error(f"observation does not match the Q-tables: {why}; "
                                            f"Insurance stays put")
                self._command(MoveCommand.STAY, t)
                return
            prox, son, reg = (self.latest[n] for n in ("proximity", "sonar", "hazard_regions"))
            station = bytes(reg.regions) if uses_station(self.table_meta) else b""
            key = observation_key(bytes(prox.cells), (son.north, son.east, son.south, son.west),
                                  station)
            if uses_home(self.table_meta):
                # the map prior: the robot keeps its map and its pose (localisation on that
                # map) when its hazard sensors fail
                if "map" not in self.latest or "safe_zone" not in self.latest:
                    self.get_logger().warning(
                        "Insurance waits for the latched map and safe_zone: its Q-tables read "
                        "the map prior", throttle_duration_sec=THROTTLE)
                    return
                prior = self._observe_prior()
                if prior is None:
                    return
                n = prox.size
                try:
                    key += prior.key(np.frombuffer(bytes(prox.cells), np.uint8).reshape(n, n),
                                     self._pose_cell())
                except ValueError as exc:  # a pose off the map, a window of another size
                    self.get_logger().warning(f"map prior skipped at tick {t}: {exc}; Insurance "
                                              f"stays put", throttle_duration_sec=THROTTLE)
                    self._command(MoveCommand.STAY, t)
                    return
            self._command(self.learner_policy.act_key(key), t)

    def _command(self, action: int, tick: int) -> None:
        self.acted_tick = tick
        msg = MoveCommand(action=int(action), tick=tick, controller=self.name)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._frame()
        self._last_cmd = msg
        self.pub_cmd.publish(msg)


HELP = __doc__ + "\nParameters (--ros-args -p name:=value):\n"


def main(args=None) -> int:
    return spin_node(AgentNode, "agent", args, errors=(ParameterException, ValueError, QTableError),
                     help=HELP + params.help_text(AGENT))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
