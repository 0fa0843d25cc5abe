"""The graph as ROS tools expect it (issue 19): one sim clock that never runs backwards, streams
that never go quiet, a controller named by the graph rather than by the message, and the
smaller user-facing checks (params-file typos, one validation path, units, plain --help).

rclpy integration over real DDS (loopback, own domain), conditions polled, as in
test_ros_graph.py / test_ros_user.py."""

import os
import subprocess

import numpy as np
import pytest

try:
    import rclpy  # noqa: F401  (whether rclpy is there; the ctx fixture uses it)
    from rclpy.node import Node

    import hazard_msgs.msg  # noqa: F401
except ImportError as exc:  # pragma: no cover - only without the ROS set-up
    if os.environ.get("HAZARD_REQUIRE_ROS") == "1":
        raise
    pytest.skip(f"ROS 2 not set up ({exc}): run scripts/test.sh", allow_module_level=True)

from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hazard_msgs.msg import AgentPhase, EpisodeOutcome, FloodState, MoveCommand
from hazard_msgs.srv import ResetEpisode
from hazard_sim.nodes import world as world_mod
from hazard_sim.nodes.common import runner
from hazard_sim.nodes.common.qos import LATCHED, LATCHED_LOG, STREAM
from hazard_sim.nodes.station import StationNode
from hazard_sim.nodes.world import WorldNode
from segway_agent.nodes import declarations
from segway_agent.nodes.agent import AgentNode, tables_summary
from segway_agent.nodes.graph import params

from test_ros_graph import exe
from test_ros_user import Graph, PhaseProbe

P = AgentPhase


def secs(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Recorder(Node):
    """Every /clock, pose, flood_state and outcome in arrival order."""

    def __init__(self, ctx):
        super().__init__("time_probe", context=ctx)
        self.events = []
        self.create_subscription(Clock, "/clock", lambda m: self.events.append(("clock", m)), STREAM)
        self.create_subscription(PoseStamped, "pose", lambda m: self.events.append(("pose", m)), STREAM)
        self.create_subscription(FloodState, "flood_state",
                                 lambda m: self.events.append(("state", m)), STREAM)
        self.create_subscription(EpisodeOutcome, "outcome",
                                 lambda m: self.events.append(("outcome", m)), LATCHED_LOG)

    def of(self, kind):
        return [m for k, m in self.events if k == kind]

    def ended(self):
        return {(m.run_id, m.episode) for m in self.of("outcome") if m.status != EpisodeOutcome.RUNNING}


class Logs:
    """A stand-in logger that keeps the lines (the node's own logger is replaced)."""

    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda text, **kw: self.lines.append((level, text))

    def warnings(self):
        return [t for lv, t in self.lines if lv in ("warning", "warn")]


# --- 1: one sim clock for the life of the world ---------------------------------------------

def test_sim_clock_never_goes_back_over_episodes_a_reset_and_tick_rate_changes(ctx):
    """Before: /clock went back to 0 at every episode and mid-episode on a tick_rate change
    (stamp = tick / current tick_rate). Now /clock and every stamp are non-decreasing,
    episodes are spans on it (outcome.start), and ticks are 1 / tick_rate apart."""
    rec = Recorder(ctx)
    world = WorldNode(context=ctx, parameter_overrides=params(
        {"tick_rate": 40.0, "publish_clock": True, "loop_delay": 0.3, "flood_speed": 1.0}))
    g = Graph(ctx, rec, StationNode(context=ctx), AgentNode(context=ctx), world)
    try:
        assert g.spin(lambda: any(m.tick >= 5 for m in rec.of("state")), timeout=30)
        assert world.set_parameters([Parameter("tick_rate", value=20.0)])[0].successful
        n = len(rec.of("state"))
        assert g.spin(lambda: len(rec.of("state")) > n + 5, timeout=20)
        assert world.set_parameters([Parameter("tick_rate", value=80.0)])[0].successful
        assert g.spin(lambda: len(rec.ended()) >= 2, timeout=40)
        cli = rec.create_client(ResetEpisode, "reset")
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(ResetEpisode.Request(seed=4))
        assert g.spin(fut.done) and fut.result().success
        assert g.spin(lambda: len(rec.ended()) >= 4, timeout=60)
    finally:
        g.close()
    for kind in ("clock", "pose", "state", "outcome"):
        t = [secs(m.clock if kind == "clock" else m.header.stamp) for m in rec.of(kind)]
        assert t and all(a <= b for a, b in zip(t, t[1:])), (kind, [
            (a, b) for a, b in zip(t, t[1:]) if a > b][:3])
    starts = {}
    for m in rec.of("outcome"):
        starts.setdefault((m.run_id, m.episode), secs(m.start))
    s = list(starts.values())
    assert len(s) >= 4 and all(a < b for a, b in zip(s, s[1:]))
    # ticks of one running episode are one clock step apart at the tick_rate of that moment
    steps = {round(secs(b.header.stamp) - secs(a.header.stamp), 6)
             for a, b in zip(rec.of("state"), rec.of("state")[1:])
             if b.episode == a.episode and b.tick == a.tick + 1}
    assert steps <= {0.025, 0.05, 0.0125}, steps


def test_lockstep_clock_steps_per_tick_and_per_episode(ctx):
    """Lockstep: the clock advances 1 / tick_rate per tick, and once per new episode, so two
    episodes never share a stamp (before: both started at 0)."""
    rec = Recorder(ctx)
    world = WorldNode(context=ctx, parameter_overrides=params(
        {"lockstep": True, "publish_clock": True, "loop_delay": 0.2, "tick_rate": 10.0}))
    g = Graph(ctx, rec, StationNode(context=ctx), AgentNode(context=ctx), world)
    try:
        assert g.spin(lambda: len(rec.ended()) >= 2, timeout=40)
    finally:
        g.close()
    states = rec.of("state")
    t = [secs(m.header.stamp) for m in states]
    assert all(a <= b for a, b in zip(t, t[1:]))
    first = {}
    for m in states:
        first.setdefault((m.episode, m.tick), secs(m.header.stamp))
    ep1_end = max(v for (e, _), v in first.items() if e == 1)
    assert first[(2, 0)] > ep1_end
    assert abs(first[(1, 3)] - first[(1, 2)] - 0.1) < 1e-9


# --- 2: liveness both ways -------------------------------------------------------------------

def test_world_keeps_publishing_between_episodes(ctx):
    """Before: pose and /clock stopped for the whole loop_delay (ros2 topic hz read 5-6 Hz for
    a 10 Hz world). Now the frames go on between an episode's end and the next start."""
    rec = Recorder(ctx)
    world = WorldNode(context=ctx, parameter_overrides=params(
        {"tick_rate": 20.0, "publish_clock": True, "loop_delay": 1.0, "flood_speed": 1.0}))
    g = Graph(ctx, rec, StationNode(context=ctx), AgentNode(context=ctx), world)
    try:
        assert g.spin(lambda: len({m.episode for m in rec.of("outcome")}) >= 2, timeout=40)
    finally:
        g.close()
    kinds = [(k, m) for k, m in rec.events]
    end = next(i for i, (k, m) in enumerate(kinds) if k == "outcome" and m.status != EpisodeOutcome.RUNNING)
    nxt = next(i for i, (k, m) in enumerate(kinds) if i > end and k == "outcome" and m.episode == 2)
    gap = [k for k, _ in kinds[end:nxt]]
    # ~20 frames in a 1 s gap; a fifth of them is a loose bound, no timing involved
    assert gap.count("pose") >= 4 and gap.count("clock") >= 4, gap.count("pose")


def test_agent_reports_a_silent_world_and_its_return(ctx):
    """Before: the agent stayed in ACTION, silent, when the world died. Now a phase message
    (phase unchanged) and a warning say the world is silent, and another says it is back."""
    probe = PhaseProbe(ctx)
    agent = AgentNode(context=ctx, parameter_overrides=params({"world_timeout": 0.5}))
    world = WorldNode(context=ctx, parameter_overrides=params({"tick_rate": 5.0, "loop": False}))
    g = Graph(ctx, probe, StationNode(context=ctx), agent, world)
    try:
        assert g.spin(lambda: probe.seen(P.ACTION), timeout=30)
        g.ex.remove_node(world)
        g.nodes.remove(world)
        world.destroy_node()
        assert g.spin(lambda: any("world is silent" in m.reason for m in probe.phases), timeout=10), \
            [m.reason for m in probe.phases]
        silent = next(m for m in probe.phases if "world is silent" in m.reason)
        assert silent.phase == silent.previous == P.ACTION
        back = WorldNode(context=ctx, parameter_overrides=params({"tick_rate": 5.0, "loop": False}))
        g.nodes.append(back)
        g.ex.add_node(back)
        n = len(probe.phases)
        # /phase is latched with depth 1: the "back" note may be overtaken by the transitions
        # right after it, so the agent's state says it
        assert g.spin(lambda: not agent._silent, timeout=20)
        assert g.spin(lambda: probe.seen(P.ACTION, n), timeout=20)  # and plays the new episode
    finally:
        g.close()


# --- 3: who drives, from the graph ----------------------------------------------------------

def test_a_spoofed_controller_field_never_moves_the_robot(ctx, monkeypatch):
    """Before: a publisher writing controller '/agent' drove the robot, warned at most once per
    30 s. Now the graph decides: the spoof is refused at each burst, the node named agent
    drives once alone on cmd_move, and a second node named agent is refused and reported."""
    monkeypatch.setattr(world_mod, "BURST_GAP", 0.3)
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True}))
    logs = Logs()
    world.get_logger = lambda: logs
    rogue = Node("rogue", context=ctx)
    ticks = []
    rogue.create_subscription(FloodState, "flood_state", lambda m: ticks.append(m.tick), STREAM)
    spoof = rogue.create_publisher(MoveCommand, "cmd_move", STREAM)
    g = Graph(ctx, world, rogue)

    def add(node):
        g.nodes.append(node)
        g.ex.add_node(node)
    try:
        assert g.spin(lambda: ticks and rogue.count_subscribers("cmd_move"))
        for burst in range(2):
            for _ in range(10):
                spoof.publish(MoveCommand(action=MoveCommand.W, tick=0, controller="/agent"))
            g.spin(lambda: False, timeout=0.6)
        assert world.world.tick == 0 and set(ticks) == {0}
        refused = [t for t in logs.warnings() if t.startswith("refused cmd_move")]
        assert len(refused) == 2 and "'/agent'" in refused[0] and "/rogue" in refused[0], logs.lines
        g.ex.remove_node(rogue)
        g.nodes.remove(rogue)
        rogue.destroy_node()
        ctrl = Node("agent", context=ctx)
        real = ctrl.create_publisher(MoveCommand, "cmd_move", STREAM)
        add(ctrl)
        assert g.spin(lambda: real.get_subscription_count() > 0)
        assert g.spin(lambda: world.world.tick == 1 or real.publish(
            MoveCommand(action=MoveCommand.STAY, tick=0, controller="whatever")), timeout=10)
        twin = Node("agent", context=ctx)  # a second node with the controller's name
        twin_pub = twin.create_publisher(MoveCommand, "cmd_move", STREAM)
        add(twin)
        assert g.spin(lambda: twin_pub.get_subscription_count() > 0)
        n = len(logs.warnings())

        def dup():
            return any("duplicate node names" in t for t in logs.warnings()[n:])
        assert g.spin(lambda: dup() or twin_pub.publish(
            MoveCommand(action=MoveCommand.STAY, tick=1, controller="/agent")), timeout=10), logs.lines
        assert world.world.tick == 1
    finally:
        g.close()


# --- 4: the typed interaction at the defaults ------------------------------------------------

def test_default_episode_outlasts_a_typed_cli_command():
    """`ros2 topic pub --once` takes 0.9-3.5 s to land (measured, docs/ros-graph-time.md); the
    default episode (30 ticks on the default map) lasted 3 s at 10 Hz. At the defaults an
    episode now lasts well beyond it."""
    world = {s.name: s.default for s in declarations.GRAPH["world"]}
    assert world["lockstep"] is False
    assert 30 / world["tick_rate"] >= 10.0  # [s] the default episode's 30 ticks


# --- 5: the smaller items ---------------------------------------------------------------------

def _run_world(*args, timeout=60):
    return subprocess.run([exe("hazard_sim", "world"), *args], capture_output=True, text=True,
                          timeout=timeout)


def test_params_file_typo_stops_the_node_with_did_you_mean(tmp_path):
    """Before: `flod_type` in a params file was silently ignored (launch arguments caught it)."""
    f = tmp_path / "p.yaml"
    f.write_text(declarations.params_file().replace("flood_type: ", "flod_type: "))
    res = _run_world("--ros-args", "--params-file", str(f))
    assert res.returncode == 2, res.stderr[-1000:]
    assert "'flod_type' (did you mean 'flood_type'?)" in res.stderr
    res = _run_world("--ros-args", "-p", "tick_rat:=5.0")
    assert res.returncode == 2 and "did you mean 'tick_rate'" in res.stderr


def test_reset_param_set_and_startup_validate_alike(ctx):
    """Before: /reset took a lowercase flood type that `param set` refused, treated seed -5 as
    'keep' and logged nothing. Now one path: 'e' is E everywhere; seed -5 is refused by
    /reset naming the range, as by param set; each reset is logged."""
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True, "flood_type": "b"}))
    logs = Logs()
    probe = Node("reset_probe2", context=ctx)
    g = Graph(ctx, world, probe)
    try:
        assert world.p("flood_type") == "B"  # start-up
        assert world.set_parameters([Parameter("flood_type", value="c")])[0].successful
        assert world.p("flood_type") == "C"  # param set
        world.get_logger = lambda: logs
        cli = probe.create_client(ResetEpisode, "reset")
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(ResetEpisode.Request(flood_type="e"))
        assert g.spin(fut.done) and fut.result().success
        assert world.p("flood_type") == "E" and world.world.flood.kind == "E"
        fut = cli.call_async(ResetEpisode.Request(seed=-5))
        assert g.spin(fut.done)
        r = fut.result()
        assert not r.success and "seed must be in [0, 2147483647], got -5" in r.message, r.message
        by_set = world.set_parameters([Parameter("seed", value=-5)])[0]
        assert not by_set.successful and "seed must be in [0, 2147483647], got -5" in by_set.reason
        assert any("reset with flood_type 'e'" in t for _, t in logs.lines), logs.lines
        assert any("reset with seed -5" in t for t in logs.warnings()), logs.lines
    finally:
        g.close()


def test_runtime_range_errors_carry_the_unit(ctx):
    """Before: rclpy's own descriptor check answered first ("out of range", no unit)."""
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True}))
    try:
        r = world.set_parameters([Parameter("tick_rate", value=0.0)])[0]
        assert not r.successful and r.reason == "tick_rate must be in [0.1, 10000] [Hz], got 0.0"
        r = world.set_parameters([Parameter("loop_delay", value=-1.0)])[0]
        assert not r.successful and "[s]" in r.reason
        d = world.describe_parameter("tick_rate")  # ros2 param describe still shows the range
        assert d.floating_point_range[0].from_value == 0.1
    finally:
        world.destroy_node()


def test_node_help_is_plain_text():
    """Before: --help showed the docstrings' Sphinx markup (``map``, :mod:`...`)."""
    for pkg, name in (("hazard_sim", "world"), ("hazard_sim", "station"), ("segway_agent", "agent")):
        res = subprocess.run([exe(pkg, name), "--help"], capture_output=True, text=True, timeout=30)
        assert res.returncode == 0
        assert "``" not in res.stdout and ":mod:" not in res.stdout and ":class:" not in res.stdout, name
    assert runner.plain("the :class:`~hazard_sim.scenario.Setting` and ``map``::\n") == \
        "the Setting and map:\n"
    lines = runner.plain(world_mod.HELP).splitlines()
    rule = next(line for line in lines if line.startswith("==="))
    row = next(line for line in lines if line.startswith("map "))
    assert row.index("nav_msgs") == rule.index("  =") + 2  # the columns still line up


def test_startup_line_names_the_station_only_for_tables_that_use_it():
    """Before: the start-up log listed station regions for a table that ignores them."""
    obs = {"window": 8, "sonar_range": 8, "regions": 2, "forecast": 8}
    plain = tables_summary({"learner": "double_q", "observation": {**obs, "station": False}}, "t.npz")
    assert "regions" not in plain and "no station vector in its keys" in plain
    full = tables_summary({"learner": "double_q", "observation": {**obs, "station": True}}, "t.npz")
    assert "regions 2, forecast 8" in full
    assert "straight-line tie-break" not in full
    prior = {**obs, "station": False, "home": True, "recall": True, "recall_margin": 4,
             "recall_margin_cost": 6, "home_straight": True}
    shipped = tables_summary({"learner": "double_q", "observation": prior}, "t.npz")
    assert "4 cells off it, first steps by a straight-line tie-break" in shipped


def _stamp(msg) -> tuple[int, int]:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def test_markers_show_robot_start_safe_zone_and_forecast_front(ctx):
    """RViz markers beside the OccupancyGrids: the robot where pose says, its start, every
    safe-zone cell, and the station's front (cells flooding within its horizon)."""
    from visualization_msgs.msg import Marker, MarkerArray
    from hazard_sim.nodes.common import convert
    got = {"markers": [], "forecast_front": [], "pose": []}
    probe = Node("marker_probe", context=ctx)
    for name in ("markers", "forecast_front"):
        probe.create_subscription(MarkerArray, name, got[name].append, LATCHED)
    probe.create_subscription(PoseStamped, "pose", got["pose"].append, STREAM)
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True, "loop": False}))
    station = StationNode(context=ctx)
    g = Graph(ctx, probe, station, AgentNode(context=ctx), world)
    try:
        assert g.spin(lambda: world.world.tick >= 5 and got["forecast_front"], timeout=30)
        # markers go out at most 11 times a second: the pose sent with the last of them
        assert g.spin(lambda: got["markers"] and _stamp(got["markers"][-1].markers[0]) in
                      {_stamp(p) for p in got["pose"]}, timeout=10)
    finally:
        g.close()
    by_ns = {m.ns: m for m in got["markers"][-1].markers}
    pose = next(p for p in got["pose"] if _stamp(p) == _stamp(by_ns["robot"])).pose.position
    robot = by_ns["robot"].pose.position
    assert (robot.x, robot.y) == (pose.x, pose.y) and by_ns["robot"].type == Marker.SPHERE
    assert len(by_ns["safe_zone"].points) == int(world.world.map.safe.sum())
    h = world.world.map.height
    sx, sy = world._start
    assert (by_ns["start"].pose.position.x, by_ns["start"].pose.position.y) == ((sx + 0.5), (h - 1 - sy + 0.5))
    front = got["forecast_front"][-1].markers[0]
    assert front.ns == "forecast_front" and front.header.frame_id == "map"
    arrival = station.arrival
    assert front.points  # the water is spreading at tick 5
    for p in front.points:
        x, y = int(p.x), h - 1 - int(p.y)
        assert 0 < arrival[y, x] - station._front_tick <= station.station.forecast
    assert convert.front_marker(front.header, 1.0, arrival, 10**6, 8).markers[0].action == Marker.DELETE


def test_the_agents_map_prior_survives_a_late_map_of_another_size(ctx):
    """The agent keeps the map prior's memory of water per episode, from every tick's window. A
    restarted world's map that arrives after its first pose (another size, the old pose off it)
    starts the prior over instead of raising out of the callback (which would stop the node)."""
    from std_msgs.msg import Header

    from hazard_msgs.msg import ProximityGrid
    from hazard_sim.nodes.common import convert
    agent = AgentNode(context=ctx)
    try:
        assert agent.table_meta["observation"].get("recall") is True  # the shipped table
        header = Header(frame_id="map")

        def hold(size, cell, tick, wet=()):
            obst = np.zeros((size, size), bool)
            safe = np.zeros((size, size), bool)
            safe[:, :2] = True
            agent.latest.update(map=convert.occupancy(obst, header, 1.0),
                                safe_zone=convert.occupancy(safe, header, 1.0))
            for k in [k for k in agent.latest if k.endswith(("_mask", "_array"))]:
                del agent.latest[k]
            cells = np.zeros((8, 8), np.uint8)
            for r, c in wet:
                cells[r, c] = 2
            agent.latest["flood_state"] = FloodState(tick=tick, run_id="r", episode=1)
            agent.latest["proximity"] = ProximityGrid(size=8, cells=cells.tobytes(), tick=tick,
                                                      episode=1)
            pose = convert.cell_pose(cell, size, header, 1.0)
            pose.header.stamp = agent.latest["flood_state"].header.stamp
            agent.latest["pose"] = pose

        agent.key = ("r", 1)
        hold(32, (30, 20), 0, wet=[(0, 0)])
        first = agent._observe_prior()
        assert first is not None and first.seen.sum() == 1
        hold(16, (30, 20), 1)  # the new map is 16x16: the old pose is off it
        assert agent._observe_prior() is None  # skipped and said, not raised
        hold(16, (10, 5), 2)
        again = agent._observe_prior()
        assert again is not None and again is not first and again.seen.sum() == 0
    finally:
        agent.destroy_node()
