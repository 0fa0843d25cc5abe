"""rclpy integration tests: the node graph over real DDS topics (on loopback, own domain).

Needs the ROS wheels and the built workspace (``scripts/test.sh`` provides both and sets
HAZARD_REQUIRE_ROS=1, so a missing piece fails instead of skipping)."""

import os
import signal
import subprocess
import time
from pathlib import Path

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

from hazard_msgs.msg import (AgentPhase, EpisodeOutcome, FloodForecast, HazardRegions,
                             ProximityGrid, SensorFailure, SonarRanges)
from hazard_msgs.srv import ResetEpisode
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import SingleThreadedExecutor

from hazard_sim import FloodConfig, HazardWorld, benchmark_map
from hazard_sim.nodes.common import convert
from hazard_sim.nodes.common.qos import LATCHED, LATCHED_LOG, STREAM
from hazard_sim.nodes.station import StationNode
from hazard_sim.nodes.world import WorldNode
from segway_agent.nodes.graph import params, run_graph
from segway_agent.nodes.agent import DEFAULT_QTABLE, load_tables
from segway_agent.policies import DEFAULT_MEMORY, AStarPolicy
from segway_agent.qtable import observation_sensors

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "ros2_ws" / "install"


WORLD = {"size": 32, "density": "sparse", "map_index": 0, "flood_type": "A", "seed": 1,
         "pair_index": 0}


def test_phases_perception_action_insurance_and_back(ctx):
    rec = run_graph(world=WORLD, fail_at=5, restore_at=12, timeout=60, context=ctx)
    assert rec.phase_sequence == ["PERCEPTION", "ACTION", "INSURANCE", "ACTION", "SUCCEEDED"]
    ticks = {to: tick for tick, frm, to, _ in rec.phases if frm != to}
    assert ticks["INSURANCE"] == 5
    assert [t for t, f, to, _ in rec.phases if f == "INSURANCE" and to == "ACTION"] == [12]
    assert rec.outcome == "SUCCEEDED"
    reasons = [r for _, _, _, r in rec.phases]
    assert any("sensor failure" in r for r in reasons) and any("restored" in r for r in reasons)


def engine_replay(fail_at: int):
    """What the graph should do, computed with the engine, planner and learner alone."""
    bm = benchmark_map(32, "sparse", 0)
    # the agent's seed 0 breaks ties; its default loop-breaking memory (and the table's shield)
    learned, meta = load_tables(str(DEFAULT_QTABLE), 0, DEFAULT_MEMORY)
    # the table's keys hold the map prior (with its memory of water, its margin round it, its
    # tie-break): the world's keys then do too
    w = HazardWorld(bm.map, FloodConfig("A"), observation_sensors(meta))
    sx, sy, gx, gy = (int(v) for v in bm.pairs[0])
    w.reset(np.random.default_rng(1), start=(sx, sy), goal=(gx, gy))
    astar = AStarPolicy(forecast=False)
    path = [w.agent]
    while not w.done:
        if w.tick < fail_at:
            a = astar.act_full(w.codes(), w.agent, w.map.safe, w.goal, None, w.tick)
        else:
            a = learned.act(w)
        w.step(a)
        path.append(w.agent)
    return path, w.status.name


@pytest.mark.parametrize("fail_at, outcome", [(12, "SUCCEEDED"), (14, "SUCCEEDED")])
def test_lockstep_is_deterministic_and_matches_the_engine(ctx, fail_at, outcome):
    """Same seed, same run, twice; and step for step what engine + A* + Q-tables (with the
    agent's loop-breaking memory) do alone, so the nodes only translate. Failing at tick 14 the
    learned policy (the shipped insurance_qtable.npz, its keys with the map prior the agent
    builds from the map, safe_zone and pose messages, its memory of water from every tick's
    proximity message) gets home either way."""
    a = run_graph(world=WORLD, fail_at=fail_at, timeout=60, context=ctx)
    b = run_graph(world=WORLD, fail_at=fail_at, timeout=60, context=ctx)
    assert a.outcome == outcome
    assert a.path == b.path and a.phases == b.phases and a.ticks == b.ticks
    path, status = engine_replay(fail_at)
    assert a.path == path and a.outcome == status


class Probe(Node):
    def __init__(self, **kw):
        super().__init__("probe", **kw)
        self.got = {}
        for name, typ, qos in (("map", OccupancyGrid, LATCHED), ("flood", OccupancyGrid, LATCHED),
                               ("safe_zone", OccupancyGrid, LATCHED),
                               ("flood_forecast", FloodForecast, LATCHED), ("proximity", ProximityGrid, STREAM),
                               ("sonar", SonarRanges, STREAM), ("pose", PoseStamped, STREAM),
                               ("hazard_regions", HazardRegions, STREAM), ("outcome", EpisodeOutcome, LATCHED),
                               ("phase", AgentPhase, LATCHED)):
            self.create_subscription(typ, name, self._cb(name), qos)

    def _cb(self, name):
        return lambda m: self.got.setdefault(name, []).append(m)


def spin_until(executor, cond, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond():
        executor.spin_once(timeout_sec=0.05)
    return cond()


def test_topics_carry_correctly_sized_data(ctx):
    ex = SingleThreadedExecutor(context=ctx)
    probe = Probe(context=ctx)
    station = StationNode(context=ctx)
    world = WorldNode(context=ctx, parameter_overrides=params({**WORLD, "size": 64, "flood_type": "C",
                                                               "lockstep": True}))
    for n in (probe, station, world):
        ex.add_node(n)
    try:
        need = {"map", "flood", "safe_zone", "flood_forecast", "proximity", "sonar", "pose",
                "hazard_regions", "outcome"}
        assert spin_until(ex, lambda: need <= probe.got.keys()), need - probe.got.keys()
        g = probe.got
        m = g["map"][-1]
        assert (m.info.width, m.info.height, len(m.data)) == (64, 64, 4096)
        obst = convert.grid_mask(m)
        assert np.array_equal(obst, benchmark_map(64, "sparse", 0).map.obstacles)  # north up, un-flipped
        assert convert.grid_array(g["safe_zone"][-1])[:, :4].min() == 100
        assert len(g["flood"][-1].data) == 4096
        fc = g["flood_forecast"][-1]
        assert (fc.width, fc.height, len(fc.arrival)) == (64, 64, 4096)
        p = g["proximity"][-1]
        assert p.size == 8 and len(p.cells) == 64 and set(bytes(p.cells)) <= {0, 1, 2}
        s = g["sonar"][-1]
        assert all(1 <= v <= s.max_range == 8 for v in (s.north, s.east, s.south, s.west))
        r = g["hazard_regions"][-1]
        assert r.regions_per_side == 2 and len(r.regions) == 4 and set(bytes(r.regions)) <= {0, 1, 2}
        x, y = convert.pose_cell(g["pose"][-1], 64, 1.0)
        sx, sy = (int(v) for v in benchmark_map(64, "sparse", 0).pairs[0][:2])
        assert (x, y) == (sx, sy)
        assert g["outcome"][-1].status == EpisodeOutcome.RUNNING

        # the reset service: a new episode from another pair, without restarting
        cli = probe.create_client(ResetEpisode, "reset")
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(ResetEpisode.Request(seed=7, map_index=-1, pair_index=3, flood_type="E"))
        assert spin_until(ex, fut.done)
        res = fut.result()
        assert res.success and res.episode == 2, res.message
        assert (res.start_x, res.start_y) == tuple(int(v) for v in benchmark_map(64, "sparse", 0).pairs[3][:2])
        assert spin_until(ex, lambda: any(o.episode == 2 for o in g["outcome"]))
        keep = cli.call_async(ResetEpisode.Request(seed=9))  # defaults keep pair 3, flood E
        assert spin_until(ex, keep.done)
        k = keep.result()
        assert k.success and k.episode == 3 and (k.start_x, k.start_y) == (res.start_x, res.start_y)
        assert world.p("flood_type") == "E" and world.p("seed") == 9
        bad = cli.call_async(ResetEpisode.Request(seed=-1, map_index=-1, pair_index=-1, flood_type="Q"))
        assert spin_until(ex, bad.done)
        assert not bad.result().success and "flood_type must be one of" in bad.result().message
    finally:
        for n in (probe, station, world):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


def test_bad_world_parameter_is_refused_in_process(ctx):
    from rclpy.exceptions import InvalidParameterValueException
    with pytest.raises(InvalidParameterValueException, match="flood_type must be one of"):
        WorldNode(context=ctx, parameter_overrides=params({"flood_type": "Z"}))


# --- separate processes from the installed executables, as `ros2 run` starts them ----------

def exe(pkg, name):
    p = INSTALL / pkg / "lib" / pkg / name
    assert p.exists(), f"{p} missing: build the workspace (scripts/setup.sh)"
    return str(p)


def start(pkg, name, *ros_args, stderr=subprocess.PIPE):
    """An installed node executable with ``-p`` parameters ``ros_args``; its stderr piped (or
    to ``stderr``, a file a test can poll while the node runs)."""
    args = [exe(pkg, name)]
    if ros_args:
        args += ["--ros-args", *[a for kv in ros_args for a in ("-p", kv)]]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=stderr, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def stop(proc, sig=signal.SIGINT, timeout=15):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def test_separate_processes_switch_phases_end_and_exit_cleanly_on_sigint(ctx):
    """Real time at 10 ticks/s; the probe listens first, and the agent and station start
    before the world (which would wait for its controller anyway)."""
    ex = SingleThreadedExecutor(context=ctx)
    probe = Probe(context=ctx)
    fail = probe.create_publisher(SensorFailure, "sensor_failure", STREAM)
    ex.add_node(probe)
    procs = [start("segway_agent", "agent"), start("hazard_sim", "station")]
    spin_until(ex, lambda: False, timeout=1.0)
    procs.insert(0, start("hazard_sim", "world", "tick_rate:=10.0", "seed:=1", "pair_index:=0"))
    try:
        def phase_seen(p):
            return any(m.phase == p for m in probe.got.get("phase", []))
        assert spin_until(ex, lambda: phase_seen(AgentPhase.ACTION), timeout=30), probe.got.get("phase")
        fail.publish(SensorFailure(failed=True, reason="test"))
        assert spin_until(ex, lambda: phase_seen(AgentPhase.INSURANCE), timeout=20)
        assert spin_until(ex, lambda: phase_seen(AgentPhase.SUCCEEDED) or phase_seen(AgentPhase.FAILED),
                          timeout=60)
        # The agent ends on the world's outcome, but the probe hears the world and the agent on
        # separate DDS paths: the agent's phase may reach it before the world's outcome does
        # (CI saw only the tick-0 RUNNING outcome at this point once). So wait for the outcome.
        ends = (EpisodeOutcome.SUCCEEDED, EpisodeOutcome.FAILED)

        def ended():
            return bool(probe.got.get("outcome")) and probe.got["outcome"][-1].status in ends
        assert spin_until(ex, ended, timeout=10), [(m.tick, m.status) for m in probe.got.get("outcome", [])]
        end = AgentPhase.SUCCEEDED if probe.got["outcome"][-1].status == EpisodeOutcome.SUCCEEDED \
            else AgentPhase.FAILED
        assert phase_seen(end), [m.phase for m in probe.got["phase"]]
    finally:
        ex.remove_node(probe)
        probe.destroy_node()
        ex.shutdown()
        results = [stop(p) for p in procs]
    for (rc, out, err), name in zip(results, ("world", "agent", "station")):
        assert rc == 0, f"{name} exited {rc}: {err[-2000:]}"
        assert "Traceback" not in err, f"{name}: {err[-2000:]}"


@pytest.mark.parametrize("pkg, name, arg, words", [
    ("hazard_sim", "world", "size:=4", ["size"]),
    ("hazard_sim", "world", "flood_type:=Z", ["flood_type must be one of"]),
    ("hazard_sim", "world", "map_file:=/nonexistent.map", ["map_file", "/nonexistent.map"]),
    ("hazard_sim", "station", "regions:=0", ["regions"]),
    ("segway_agent", "agent", "qtable:=/nonexistent.npz", ["no such Q-table file", "/nonexistent.npz"]),
    ("segway_agent", "agent", "boarding_ticks:=-1", ["boarding_ticks"]),
    ("hazard_sim", "world", "frame_id:=''", ["frame_id must not be empty"]),
    ("hazard_sim", "world", "frame_id:=", ["bad ROS arguments", "frame_id"]),
])
def test_bad_parameters_are_refused_with_a_clear_message(pkg, name, arg, words):
    p = start(pkg, name, arg)
    try:
        out, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail(f"{name} {arg} kept running")
    assert p.returncode == 2, err
    for w in words:
        assert w in err, err
    assert "Traceback" not in err


def test_realtime_world_ticks_on_its_own_once_started_and_validates_runtime_changes(ctx):
    """Once its controller answered (here anyone: controller ''), the real-time world ticks on
    its own, with no further command."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from hazard_msgs.msg import FloodState, MoveCommand

    ex = SingleThreadedExecutor(context=ctx)
    world = WorldNode(context=ctx, parameter_overrides=params({**WORLD, "lockstep": False, "controller": "",
                                                               "tick_rate": 40.0, "publish_clock": True}))
    probe = Node("rt_probe", context=ctx)
    ticks, clocks = [], []
    probe.create_subscription(FloodState, "flood_state", lambda m: ticks.append(m.tick), STREAM)
    probe.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec + m.clock.nanosec * 1e-9), STREAM)
    cmd = probe.create_publisher(MoveCommand, "cmd_move", STREAM)
    for n in (world, probe):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: ticks and probe.count_subscribers("cmd_move") > 0, timeout=20)
        cmd.publish(MoveCommand(action=MoveCommand.STAY, tick=0))
        assert spin_until(ex, lambda: len(ticks) >= 8 and ticks[-1] >= 7, timeout=20)
        assert ticks == sorted(ticks)
        assert clocks and clocks[-1] == pytest.approx(ticks[-1] / 40.0, abs=1 / 40.0 + 1e-9)
        bad = world.set_parameters([Parameter("flood_type", value="Z")])[0]
        assert not bad.successful and "flood_type must be one of" in bad.reason
        ok = world.set_parameters([Parameter("tick_rate", value=80.0)])[0]
        assert ok.successful and world.timer.timer_period_ns == int(1e9 / 80.0)
    finally:
        for n in (world, probe):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


def start_ns(ns, pkg, name, *kv):
    args = [exe(pkg, name), "--ros-args", "-r", f"__ns:=/{ns}"]
    for a in kv:
        args += ["-p", a]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def test_two_graphs_side_by_side_under_namespaces(ctx):
    """Real time at 5 ticks/s, so the episode outlasts start-up and the failure lands mid-way."""
    ex = SingleThreadedExecutor(context=ctx)
    probe = Node("ns_probe", context=ctx)
    phases = {"robot1": [], "robot2": []}
    for ns in phases:
        probe.create_subscription(AgentPhase, f"/{ns}/phase", lambda m, ns=ns: phases[ns].append(m.phase), LATCHED_LOG)
    fail = probe.create_publisher(SensorFailure, "/robot1/sensor_failure", STREAM)
    ex.add_node(probe)
    procs = []
    for ns in phases:
        procs += [start_ns(ns, "hazard_sim", "station"), start_ns(ns, "segway_agent", "agent")]
    spin_until(ex, lambda: False, timeout=1.0)
    for ns in phases:
        procs.append(start_ns(ns, "hazard_sim", "world", "tick_rate:=5.0", "seed:=1", "pair_index:=0"))
    try:
        # six processes start on a shared machine: allow them a minute to reach ACTION
        assert spin_until(ex, lambda: all(AgentPhase.ACTION in p for p in phases.values()), timeout=60), phases
        assert spin_until(ex, lambda: fail.get_subscription_count() > 0, timeout=30)  # robot1's agent
        fail.publish(SensorFailure(failed=True, reason="only robot1"))
        terminal = (AgentPhase.SUCCEEDED, AgentPhase.FAILED)
        # each graph's first episode ended (not both at once: the worlds loop, and a terminal
        # phase lasts loop_delay = 3 s, so two ends a few seconds apart never overlap)
        assert spin_until(ex, lambda: all(any(x in terminal for x in p) for p in phases.values()),
                          timeout=60), phases

        def first_episode(p):
            return p[:next(i for i, x in enumerate(p) if x in terminal) + 1]
        r1, r2 = first_episode(phases["robot1"]), first_episode(phases["robot2"])
        assert AgentPhase.INSURANCE in r1, phases
        assert AgentPhase.INSURANCE not in phases["robot2"], phases  # its own graph, untouched
        assert r2[-1] == AgentPhase.SUCCEEDED, phases  # A* all the way
    finally:
        ex.remove_node(probe)
        probe.destroy_node()
        ex.shutdown()
        for p in procs:
            p.send_signal(signal.SIGINT)
        errs = [p.communicate(timeout=15)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), [
        (p.args[0], p.returncode, e[-2000:]) for p, e in zip(procs, errs) if p.returncode != 0]


def test_main_job_runs_as_installed(tmp_path):
    """`ros2 run segway_agent demo` (the README's main job) from the installed executable."""
    gif = tmp_path / "demo.gif"
    res = subprocess.run([exe("segway_agent", "demo"), "--gif", str(gif), "--show-every", "10"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout
    assert "phase timeline:" in out and "ACTION -> INSURANCE" in out
    assert "outcome: SUCCEEDED" in out and f"wrote {gif}" in out
    assert out.count("tick ") >= 4 and "R" in out  # the ASCII view was shown as it ran
    from PIL import Image
    assert Image.open(gif).n_frames > 10
