"""The graph as a ROS user drives it (issue 8): the README's commands at the defaults, a world
that waits for its controller, Ctrl-C under launch, restarts, parameters that mean what they say,
launch coverage, who commands the robot, bounded failure storms, and the smaller items; plus
Path, RViz, sim time and MCAP recording.

The real ``ros2`` CLI and ``launch`` are not on PyPI, so what matters is emulated with rclpy and
separate processes started from the installed executables: ``ros2 topic pub --once`` is a
process that discovers, publishes once and exits; launch's Ctrl-C is SIGINT to the process group
followed by a forwarded SIGINT to each node."""

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
import xml.dom.minidom

import pytest

try:
    import rclpy  # noqa: F401  (whether rclpy is there; the ctx fixture uses it)
    from rclpy.node import Node

    import hazard_msgs.msg  # noqa: F401
except ImportError as exc:  # pragma: no cover - only without the ROS set-up
    if os.environ.get("HAZARD_REQUIRE_ROS") == "1":
        raise
    pytest.skip(f"ROS 2 not set up ({exc}): run scripts/test.sh", allow_module_level=True)

import yaml
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hazard_msgs.msg import (AgentPhase, EpisodeOutcome, FloodState, MoveCommand, SensorFailure)
from hazard_msgs.srv import ResetEpisode
from hazard_sim import scenario
from hazard_sim.nodes.common.qos import LATCHED, LATCHED_LOG, STREAM
from hazard_sim.nodes.station import StationNode
from hazard_sim.nodes.world import WorldNode
from segway_agent.nodes import declarations
from segway_agent.nodes.agent import MAX_SCHEDULED, AgentNode
from segway_agent.nodes.graph import params, run_graph
from segway_agent.nodes.recorder import TOPICS, read_bag
from segway_agent.phases import HISTORY, Phase, PhaseMachine

from test_ros_graph import INSTALL, ROOT, exe, spin_until, start

PKG = ROOT / "ros2_ws" / "src"
P = AgentPhase


class Graph:
    """Nodes on one executor in this process (a probe, or whole nodes)."""

    def __init__(self, ctx, *nodes):
        self.ex = SingleThreadedExecutor(context=ctx)
        self.nodes = list(nodes)
        for n in nodes:
            self.ex.add_node(n)

    def spin(self, cond, timeout=20.0):
        return spin_until(self.ex, cond, timeout)

    def close(self):
        for n in self.nodes:
            self.ex.remove_node(n)
            n.destroy_node()
        self.ex.shutdown()


class PhaseProbe(Node):
    def __init__(self, ctx, name="user_probe", ns=""):
        super().__init__(name, context=ctx)
        self.phases, self.outcomes, self.states = [], [], []
        self.create_subscription(AgentPhase, f"{ns}phase", self.phases.append, LATCHED_LOG)
        self.create_subscription(EpisodeOutcome, f"{ns}outcome", self.outcomes.append,
                                 LATCHED_LOG)
        self.create_subscription(FloodState, f"{ns}flood_state", self.states.append, STREAM)

    def seen(self, phase, after=0):
        """A transition into ``phase`` (notes with the phase unchanged, such as "the world is
        silent", do not count)."""
        return any(m.phase == phase and m.previous != phase for m in self.phases[after:])


def pub_once(failed: bool):
    """What ``ros2 topic pub --once /sensor_failure ...`` does: a new process, a new node, wait
    for a matching subscription, publish once, exit."""
    code = textwrap.dedent(f"""
        import time, rclpy
        from hazard_msgs.msg import SensorFailure
        rclpy.init()
        n = rclpy.create_node("_ros2cli_pub_once")
        p = n.create_publisher(SensorFailure, "/sensor_failure", 10)
        end = time.monotonic() + 30
        while p.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(n, timeout_sec=0.1)
        p.publish(SensorFailure(failed={failed}))
        time.sleep(0.3)
        n.destroy_node(); rclpy.shutdown()
    """)
    return subprocess.run([sys.executable, "-c", code], timeout=60, capture_output=True, text=True)


def stop_all(procs, timeout=20):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    out = []
    for p in procs:
        try:
            o, e = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            o, e = p.communicate()
        out.append((p.returncode, o, e))
    return out


# --- 1, 2: the README's commands at the defaults; a world that waits for its controller -------

def test_readme_commands_at_the_defaults_reach_insurance_and_back(ctx):
    """Three `ros2 run` processes at the defaults, then a person's `ros2 topic pub --once`,
    typed after the first episode already ended (before: 'sensor failure noted in phase
    SUCCEEDED', and nothing else ever happened). /phase must go to INSURANCE, and back to
    ACTION on {failed: false}."""
    probe = PhaseProbe(ctx)
    g = Graph(ctx, probe)
    procs = [start("hazard_sim", "world"), start("hazard_sim", "station"),
             start("segway_agent", "agent")]
    try:
        assert g.spin(lambda: probe.seen(P.SUCCEEDED) or probe.seen(P.FAILED), timeout=60), \
            [m.reason for m in probe.phases]
        assert pub_once(True).returncode == 0
        n = len(probe.phases)
        assert g.spin(lambda: probe.seen(P.INSURANCE, n), timeout=30), [m.reason for m in probe.phases[n:]]
        assert pub_once(False).returncode == 0
        ins = max(i for i, m in enumerate(probe.phases) if m.phase == P.INSURANCE)
        assert g.spin(lambda: probe.seen(P.ACTION, ins), timeout=30), [m.reason for m in probe.phases[ins:]]
    finally:
        g.close()
        results = stop_all(procs)
    for rc, _, err in results:
        assert rc == 0 and "Traceback" not in err, err[-1500:]


def test_realtime_world_waits_for_its_controller_then_ticks(ctx):
    """Started alone, the real-time world holds tick 0 (and says so on /outcome); the episode
    starts when the agent is there (before: 66 ticks had passed when the agent joined)."""
    probe = PhaseProbe(ctx)
    world = WorldNode(context=ctx, parameter_overrides=params({"tick_rate": 40.0}))
    g = Graph(ctx, probe, world)
    try:
        g.spin(lambda: False, timeout=1.5)  # 60 ticks' worth
        assert probe.states and {m.tick for m in probe.states} == {0}
        assert probe.outcomes[-1].status == EpisodeOutcome.RUNNING
        assert "waiting for the controller /agent" in probe.outcomes[-1].reason
        for n in (StationNode(context=ctx), AgentNode(context=ctx)):
            g.nodes.append(n)
            g.ex.add_node(n)
        assert g.spin(lambda: probe.seen(P.ACTION) and probe.states[-1].tick >= 3, timeout=20)
        assert g.spin(lambda: probe.outcomes[-1].reason == "running", timeout=5)
        action_at = next(m.tick for m in probe.phases if m.phase == P.ACTION)
        assert action_at == 0  # the agent saw the episode from its first tick
    finally:
        g.close()


def test_loop_restarts_the_episode_and_a_late_failure_applies_to_the_next(ctx):
    """Lockstep at launch speed (an episode in ~0.1 s): a failure that arrives after the end is
    remembered, and the next episode (after loop_delay) runs on Insurance from its start."""
    probe = PhaseProbe(ctx)
    op = Node("operator", context=ctx)
    fail = op.create_publisher(SensorFailure, "sensor_failure", STREAM)
    nodes = [StationNode(context=ctx), AgentNode(context=ctx),
             WorldNode(context=ctx, parameter_overrides=params({"lockstep": True, "loop_delay": 1.0}))]
    g = Graph(ctx, probe, op, *nodes)
    try:
        assert g.spin(lambda: probe.seen(P.SUCCEEDED), timeout=30)
        fail.publish(SensorFailure(failed=True))
        n = len(probe.phases)
        assert g.spin(lambda: probe.seen(P.INSURANCE, n), timeout=20)
        ins = next(m for m in probe.phases[n:] if m.phase == P.INSURANCE)
        assert ins.previous == P.PERCEPTION and ins.tick == 0 and "already failed" in ins.reason
        assert g.spin(lambda: len({(o.run_id, o.episode) for o in probe.outcomes}) >= 2, timeout=10)
    finally:
        g.close()


# --- 3: Ctrl-C under ros2 launch -------------------------------------------------------------

def _group(pkg, name, pgid=None, *ros_args):
    args = [exe(pkg, name)]
    if ros_args:
        args += ["--ros-args", *[a for kv in ros_args for a in ("-p", kv)]]
    # one process group in this session, as launch's children are (Popen(process_group=) is 3.11+)
    kw = {"preexec_fn": os.setpgrp if pgid is None else (lambda: os.setpgid(0, pgid))}
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, **kw)


@pytest.mark.parametrize("forward_after", [0.02, 0.3])
def test_double_sigint_as_under_launch_exits_every_node_cleanly(ctx, forward_after):
    """A terminal's Ctrl-C reaches the whole process group; launch then forwards another SIGINT
    to each node while it cleans up (or already exits). Every node: exit 0, no traceback
    (before: KeyboardInterrupt in destroy_node, 'exit code -2')."""
    probe = PhaseProbe(ctx)
    g = Graph(ctx, probe)
    first = _group("hazard_sim", "world")
    pgid = os.getpgid(first.pid)
    procs = [first]
    try:
        procs += [_group("hazard_sim", "station", pgid), _group("segway_agent", "agent", pgid)]
        assert g.spin(lambda: probe.seen(P.ACTION), timeout=40)
    except BaseException:
        stop_all(procs)
        raise
    finally:
        g.close()
    os.killpg(pgid, signal.SIGINT)
    time.sleep(forward_after)
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p, name in zip(procs, ("world", "station", "agent")):
        _, err = p.communicate(timeout=20)
        assert p.returncode == 0, f"{name} exited {p.returncode}: {err[-1500:]}"
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, f"{name}: {err[-1500:]}"


HANGING_NODE = """
import sys, time
from rclpy.node import Node
from hazard_sim.nodes.common import runner

class Hangs(Node):
    def __init__(self):
        super().__init__("hangs")
        self.create_timer(0.05, lambda: print("spinning", flush=True))

    def destroy_node(self):  # a DDS tear-down that never returns
        time.sleep(600)

runner.CLEANUP_LIMIT = 1.0
sys.exit(runner.spin_node(Hangs, "hangs"))
"""


def _ctrl_c_a_spinning_node(code: str):
    """Run ``code`` (a node that prints "spinning"), SIGINT it once it spins; its exit code,
    stderr and the seconds from the signal to its exit."""
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "spinning", p.stderr.read()
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=30)
        return p.returncode, err, time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()


def test_a_node_whose_clean_up_hangs_still_exits_0_soon_after_ctrl_c():
    """Seen once in CI: a world node still running 15 s after SIGINT (six nodes stopping at
    once, loaded machine). The process now exits ``CLEANUP_LIMIT`` after the signal anyway,
    with exit code 0 and where it stood (before: it waited for the tear-down forever)."""
    code, err, took = _ctrl_c_a_spinning_node(HANGING_NODE)
    assert code == 0, err[-1500:]
    assert took < 10
    assert "clean-up did not finish in 1 s; exiting anyway" in err
    assert "destroy_node" in err  # the stack of the thread that hung


HANGING_WITH_THE_GIL = HANGING_NODE.replace(
    "time.sleep(600)", "__import__('ctypes').PyDLL(None).sleep(600)  # libc sleep, GIL held")


def test_a_clean_up_that_hangs_holding_the_gil_still_exits_0():
    """Seen in CI: rclpy's destroy_node blocked inside the DDS tear-down while holding the GIL,
    so the Python watchdog thread never ran and faulthandler's exited with 1 after 10 s. A
    native timer now exits with 0: faulthandler prints the stacks, the timer ends it."""
    code, err, took = _ctrl_c_a_spinning_node(HANGING_WITH_THE_GIL)
    assert code == 0, err[-1500:]
    assert took < 10
    assert "Timeout" in err and "destroy_node" in err, err[-1500:]  # where it stood


# --- 4: a node of the graph restarting ------------------------------------------------------

def test_world_restarted_under_a_running_agent(ctx):
    """Real time, restarted in mid-episode, then lockstep, restarted after its episode ended:
    the agent starts over each time (before: stuck in the old phase; lockstep hung at tick 0)."""
    probe = PhaseProbe(ctx)
    g = Graph(ctx, probe)
    others = [start("hazard_sim", "station"), start("segway_agent", "agent")]
    try:
        w = start("hazard_sim", "world", "tick_rate:=5.0", "loop:=false")
        assert g.spin(lambda: probe.seen(P.ACTION) and probe.states and probe.states[-1].tick >= 3, 40)
        stop_all([w])
        n = len(probe.phases)
        w = start("hazard_sim", "world", "tick_rate:=5.0", "loop:=false")
        assert g.spin(lambda: probe.seen(P.ACTION, n), timeout=40), [m.reason for m in probe.phases[n:]]
        assert any("world restarted" in m.reason for m in probe.phases[n:]), [m.reason for m in probe.phases[n:]]
        assert g.spin(lambda: probe.seen(P.SUCCEEDED, n) or probe.seen(P.FAILED, n), timeout=60)
        stop_all([w])
        n = len(probe.phases)
        w = start("hazard_sim", "world", "lockstep:=true", "loop:=false")
        assert g.spin(lambda: probe.seen(P.SUCCEEDED, n) or probe.seen(P.FAILED, n), timeout=40), \
            [m.reason for m in probe.phases[n:]]
        assert g.spin(lambda: len({o.run_id for o in probe.outcomes}) == 3, timeout=30), \
            sorted({o.run_id for o in probe.outcomes})
    finally:
        g.close()
        results = stop_all([*others, w])
    for rc, _, err in results:
        assert rc == 0 and "Traceback" not in err, err[-1500:]


# --- 5: parameters take effect (and say when) or are refused; /reset is atomic --------------

def test_runtime_parameters_take_effect(ctx):
    probe = Node("param_probe", context=ctx)
    maps, clocks = [], []
    probe.create_subscription(OccupancyGrid, "map", maps.append, LATCHED)
    probe.create_subscription(Clock, "/clock", clocks.append, STREAM)
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True}))
    station = StationNode(context=ctx)
    agent = AgentNode(context=ctx)
    g = Graph(ctx, probe, world, station, agent)
    try:
        assert g.spin(lambda: maps)
        assert world.set_parameters([Parameter("resolution", value=0.5),
                                     Parameter("frame_id", value="city")])[0].successful
        assert g.spin(lambda: maps[-1].info.resolution == 0.5 and maps[-1].header.frame_id == "city")
        assert world.set_parameters([Parameter("publish_clock", value=True)])[0].successful
        assert g.spin(lambda: clocks, timeout=5)  # the heartbeat re-sends tick 0 with its clock
        assert station.set_parameters([Parameter("rate", value=2.0)])[0].successful
        assert station.timer.timer_period_ns == int(1e9 / 2.0)
        ok = agent.set_parameters([Parameter("boarding_ticks", value=3),
                                   Parameter("astar_margin", value=2)])[0]
        assert ok.successful and agent.machine.boarding_ticks == 3 and agent.astar.margin == 2
        assert agent.set_parameters([Parameter("seed", value=7)])[0].successful
        assert agent.learner_policy.learner.rng.getstate() == random.Random(7).getstate()
        bad = agent.set_parameters([Parameter("qtable", value="/nonexistent.npz")])[0]
        assert not bad.successful and "/nonexistent.npz" in bad.reason
        assert agent.get_parameter("qtable").value == ""
        assert not world.set_parameters([Parameter("frame_id", value="")])[0].successful
        # an int for a float parameter, as `ros2 param set /world tick_rate 5` sends it
        assert world.set_parameters([Parameter("tick_rate", value=5)])[0].successful
        assert world.get_parameter("tick_rate").value == 5.0
    finally:
        g.close()


def test_refused_reset_changes_nothing(ctx):
    """{seed: 9, map_index: 4, flood_type: 'Q'} is refused, and seed and map_index stay
    (before: both changed)."""
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True, "seed": 3}))
    probe = Node("reset_probe", context=ctx)
    g = Graph(ctx, world, probe)
    try:
        cli = probe.create_client(ResetEpisode, "reset")
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(ResetEpisode.Request(seed=9, map_index=4, pair_index=-2, flood_type="Q"))
        assert g.spin(fut.done)
        assert not fut.result().success and "nothing changed" in fut.result().message
        assert (world.p("seed"), world.p("map_index"), world.p("flood_type")) == (3, 0, "A")
        assert world.episode == 1
    finally:
        g.close()


# --- 6: launch covers the nodes; one params file --------------------------------------------

def _declared(node_cls, ctx):
    n = node_cls(context=ctx)
    try:
        return {name: n.describe_parameter(name) for name in n._parameters 
                if name not in ("use_sim_time", "start_type_description_service")}
    finally:
        n.destroy_node()


def test_declarations_are_what_the_nodes_declare_and_come_from_the_scenario(ctx):
    for name, cls in (("world", WorldNode), ("station", StationNode), ("agent", AgentNode)):
        got = _declared(cls, ctx)
        assert set(got) == {s.name for s in declarations.GRAPH[name]}, name
        for s in declarations.GRAPH[name]:
            assert got[s.name].description == s.describe()
            if s.name in scenario.SETTINGS:
                assert s == scenario.SETTINGS[s.name]  # same name, default, range, help
    world = {s.name for s in declarations.GRAPH["world"]}
    assert set(scenario.names("flood")) | set(scenario.names("map")) | {"max_steps"} <= world
    assert {"regions", "forecast"} <= {s.name for s in declarations.GRAPH["station"]}
    assert not {"window", "regions", "sonar_range", "forecast"} & {s.name for s in declarations.AGENT}
    assert not set(scenario.names("rewards")) & world


def test_every_parameter_is_a_launch_argument_with_the_nodes_default():
    reach = {(node, s.name) for node, s in declarations.LAUNCH_ARGUMENTS.values()}
    assert reach == {(node, s.name) for node, ss in declarations.GRAPH.items() for s in ss}
    assert declarations.LAUNCH_ARGUMENTS["agent_seed"][0] == "agent"
    assert declarations.launch_value("tick_rate", "5") == 5.0  # the node's 2.0 stays the default
    assert declarations.launch_value("flood_speed", "0.7") == 0.7
    assert declarations.launch_value("lockstep", "true") is True
    assert declarations.launch_overrides({"size": "64", "seed": ""}) == \
        {"world": {"size": 64}, "station": {}, "agent": {}}
    with pytest.raises(ValueError, match="size must be in"):
        declarations.launch_value("size", "4")
    with pytest.raises(ValueError, match=r"tick_rate must be a number \[Hz\], got 'fast'"):  # the CLI's words
        declarations.launch_value("tick_rate", "fast")
    why = declarations.unknown_arguments({"flod_type": "E", "size": "32", "namespace": ""})
    assert "'flod_type'" in why and "did you mean 'flood_type'" in why
    assert declarations.unknown_arguments({"size": "32", "use_rviz": "false"}) is None


def test_launch_file_uses_the_declarations_params_file_and_ends_on_a_node_exit():
    """`launch` is not installable here: its logic lives in segway_agent.nodes.declarations
    (tested above); the file itself must use it, declare no value of its own, and shut the
    launch down when a node exits."""
    src = (PKG / "segway_agent/launch/relocation.launch.py").read_text()
    for needed in ("from segway_agent.nodes.declarations import", "LAUNCH_ARGUMENTS",
                   "unknown_arguments", "launch_overrides", "on_exit=Shutdown(", "params_file",
                   "use_rviz", "use_sim_time", '"rviz", "relocation.rviz"', "relocation.yaml"):
        assert needed in src, needed
    assert "tick_rate" not in src and "5.0" not in src
    share = INSTALL / "segway_agent/share/segway_agent"
    for f in ("launch/relocation.launch.py", "config/relocation.yaml", "rviz/relocation.rviz"):
        assert (share / f).exists(), f


def test_committed_params_file_is_what_the_declarations_give():
    path = PKG / "segway_agent/config/relocation.yaml"
    assert path.read_text() == declarations.params_file(), \
        "regenerate: python -m segway_agent.nodes.declarations --write"
    data = yaml.safe_load(path.read_text())
    for node, settings in declarations.GRAPH.items():
        assert data[f"/**/{node}"]["ros__parameters"] == {s.name: s.default for s in settings}


def test_params_file_is_loaded_by_a_node_process(tmp_path):
    text = declarations.params_file().replace("tick_rate: 2.0", "tick_rate: 4.0")
    f = tmp_path / "p.yaml"
    f.write_text(text)
    code = textwrap.dedent(f"""
        import sys, rclpy
        from hazard_sim.nodes.world import WorldNode
        rclpy.init(args=["w", "--ros-args", "--params-file", {str(f)!r}])
        n = WorldNode()
        print(n.get_parameter("tick_rate").value, n.get_parameter("flood_type").value)
        n.destroy_node(); rclpy.shutdown()
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["4.0", "A"]


def test_a_node_exiting_on_a_bad_value_exits_at_once():
    """What makes launch's on_exit=Shutdown end the graph: a refused value ends the process."""
    p = start("hazard_sim", "world", "size:=4")
    _, err = p.communicate(timeout=30)
    assert p.returncode == 2 and "size" in err


# --- 7: who commands the robot --------------------------------------------------------------

def test_only_the_controller_drives_the_robot(ctx):
    """In lockstep a tick-0 command from anyone advanced the world; in real time a second
    publisher overrode the agent. Now the world obeys its controller only."""
    world = WorldNode(context=ctx, parameter_overrides=params({"lockstep": True}))
    rogue = Node("rogue", context=ctx)
    ticks = []
    rogue.create_subscription(FloodState, "flood_state", lambda m: ticks.append(m.tick), STREAM)
    pub = rogue.create_publisher(MoveCommand, "cmd_move", STREAM)
    g = Graph(ctx, world, rogue)
    try:
        assert g.spin(lambda: ticks and rogue.count_subscribers("cmd_move"))
        for _ in range(20):
            pub.publish(MoveCommand(action=MoveCommand.W, tick=0))
            pub.publish(MoveCommand(action=MoveCommand.W, tick=0, controller="/rogue"))
        g.spin(lambda: False, timeout=1.0)
        assert world.world.tick == 0 and set(ticks) == {0}
        pub.publish(MoveCommand(action=MoveCommand.STAY, tick=0, controller="/agent"))
        g.spin(lambda: False, timeout=0.5)
        assert world.world.tick == 0  # the field is not the graph's word (issue 19)
    finally:
        g.close()


# --- 8: /sensor_failure storms stay bounded -------------------------------------------------

def test_failure_storm_is_bounded(ctx):
    agent = AgentNode(context=ctx)
    try:
        agent.max_steps = 128
        for i in range(5000):
            agent._on_failure(SensorFailure(failed=bool(i % 2), tick=1 + i % 100))
        assert len(agent.scheduled) == MAX_SCHEDULED
        assert [e[0] for e in agent.scheduled] == sorted(e[0] for e in agent.scheduled)
        agent.scheduled.clear()
        agent._on_failure(SensorFailure(failed=True, tick=129))
        assert agent.scheduled == []  # past the step limit: refused
        m = PhaseMachine()
        m.phase = Phase.ACTION
        for i in range(3 * HISTORY):
            m.on_sensor_failure(i % 2 == 0, i)
        assert len(m.history) == HISTORY
    finally:
        agent.destroy_node()


# --- 9: the smaller items -------------------------------------------------------------------

def test_node_help_prints_and_does_not_start():
    for pkg, name in (("hazard_sim", "world"), ("hazard_sim", "station"), ("segway_agent", "agent")):
        t = time.monotonic()
        res = subprocess.run([exe(pkg, name), "--help"], capture_output=True, text=True, timeout=30)
        assert res.returncode == 0 and "Parameters (--ros-args -p name:=value)" in res.stdout, name
        assert "[INFO]" not in res.stdout + res.stderr  # no node came up
        assert time.monotonic() - t < 20


def test_int_for_a_float_parameter_is_accepted(ctx):
    w = WorldNode(context=ctx, parameter_overrides=[Parameter("tick_rate", value=5)])
    try:
        assert w.get_parameter("tick_rate").value == 5.0
        assert w.get_parameter("tick_rate").type_ == Parameter.Type.DOUBLE
    finally:
        w.destroy_node()


def test_demo_takes_ros_args_and_scenario_options(tmp_path):
    res = subprocess.run([exe("segway_agent", "demo"), "--gif", str(tmp_path / "d.gif"),
                          "--show-every", "50", "--flood-type", "B", "--flood-speed", "0.25",
                          "--ros-args", "-r", "__ns:=/demo_ns", "--log-level", "warn"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "outcome:" in res.stdout
    bad = subprocess.run([exe("segway_agent", "demo"), "--flood-speed", "500"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "argument --flood-speed: must be in [0, 100]" in bad.stderr


def test_demo_ctrl_c_exits_0_with_the_timeline_so_far(tmp_path):
    p = subprocess.Popen([exe("segway_agent", "demo"), "--realtime", "--tick-rate", "4",
                          "--gif", str(tmp_path / "d.gif"), "--show-every", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 60
        buf = ""
        while "tick    2" not in buf and time.monotonic() < deadline:
            buf += p.stdout.readline()
        os.killpg(p.pid, signal.SIGINT)
        time.sleep(0.05)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err[-2000:]
    assert "interrupted at tick" in out and "phase timeline:" in out
    assert "Traceback" not in err


# --- Path, RViz, sim time, MCAP -------------------------------------------------------------

def test_demo_records_an_mcap_bag_that_reads_back(tmp_path):
    """`demo --record`: every topic, decoded from the schemas stored in the file (the way
    `ros2 bag` and Foxglove read it), with the plan and trail as nav_msgs/Path."""
    bag = tmp_path / "episode.mcap"
    res = subprocess.run([exe("segway_agent", "demo"), "--gif", str(tmp_path / "d.gif"),
                          "--show-every", "50", "--record", str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert f"wrote {bag}" in res.stdout
    from mcap.reader import make_reader
    with open(bag, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    msgs = {}
    for topic, msg, _ in read_bag(bag):
        msgs.setdefault(topic, []).append(msg)
    assert {"/map", "/flood", "/pose", "/phase", "/cmd_move", "/trail", "/plan", "/outcome",
            "/proximity", "/sonar", "/hazard_regions", "/sensor_failure"} <= set(msgs)
    assert [m.phase for m in msgs["/phase"]] == [P.PERCEPTION, P.ACTION, P.INSURANCE, P.SUCCEEDED]
    last = msgs["/outcome"][-1]
    # the default demo: the shipped insurance_qtable.npz, which never saw this map, gets home in
    # 31 ticks on its map prior (the per-cell default_qtable.npz, trained on it, took 30)
    assert last.status == EpisodeOutcome.SUCCEEDED and last.tick == 31
    trail = msgs["/trail"][-1]
    assert len(trail.poses) == msgs["/outcome"][-1].tick + 1 and trail.header.frame_id == "map"
    plan = next(m for m in msgs["/plan"] if m.poses)
    assert plan.poses[-1].pose.position.x < 2.0  # ends in the safe zone (the two west columns)
    assert all(m.controller == "/agent" for m in msgs["/cmd_move"])
    assert len(msgs["/map"][0].data) == 32 * 32


def test_use_sim_time_stamps_everything_in_ticks(ctx, tmp_path):
    bag = tmp_path / "sim.mcap"
    rec = run_graph(world={"publish_clock": True, "tick_rate": 10.0},
                    agent={"use_sim_time": True}, station={"use_sim_time": True},
                    fail_at=5, timeout=60, context=ctx, record=str(bag))
    assert rec.outcome in ("SUCCEEDED", "FAILED")
    stamps = {}
    for topic, msg, _ in read_bag(bag):
        if hasattr(msg, "header"):
            stamps.setdefault(topic, []).append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    # one sim clock (issue 19): every stamp is at most the last /clock; a running episode's
    # ticks are 1 / tick_rate apart on it
    clocks = [m for t, m, _ in read_bag(bag) if t == "/flood_state"]
    limit = max(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in clocks) + 1e-6
    for topic in ("/pose", "/flood", "/hazard_regions", "/phase", "/cmd_move", "/plan"):
        assert stamps[topic] and max(stamps[topic]) <= limit, (topic, stamps[topic][-3:])
    t = {m.tick: m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in clocks}
    assert all(abs(t[k + 1] - t[k] - 0.1) < 1e-6 for k in range(1, rec.ticks - 1)), t


def test_rviz_config_shows_what_the_graph_publishes():
    cfg = yaml.safe_load((PKG / "segway_agent/rviz/relocation.rviz").read_text())
    vm = cfg["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "map"
    kinds = {"rviz_default_plugins/Map": "nav_msgs/msg/OccupancyGrid",
             "rviz_default_plugins/Pose": "geometry_msgs/msg/PoseStamped",
             "rviz_default_plugins/Path": "nav_msgs/msg/Path",
             "rviz_default_plugins/MarkerArray": "visualization_msgs/msg/MarkerArray"}
    shown = {}
    for d in vm["Displays"]:
        topic = d["Topic"]["Value"].lstrip("/")
        assert TOPICS[topic][0] == kinds[d["Class"]], topic
        latched = TOPICS[topic][1]
        assert d["Topic"]["Durability Policy"] == ("Transient Local" if latched else "Volatile"), topic
        shown[topic] = d["Class"]
    assert set(shown) == {"map", "flood", "safe_zone", "pose", "goal", "trail", "plan", "markers",
                          "forecast_front"}


# --- issue 10, ROS side ---------------------------------------------------------------------

def test_agent_names_the_field_when_the_tables_do_not_fit_the_messages(tmp_path):
    """The agent no longer declares the observation's shape; it checks the table against what
    the messages carry, and names the field (polled in its stderr while it runs)."""
    log = tmp_path / "agent.err"
    want = ("trained with window 8", "proximity carries size 6")
    with open(log, "w") as agent_err:
        procs = [start("hazard_sim", "station"),
                 start("segway_agent", "agent", stderr=agent_err),
                 start("hazard_sim", "world", "lockstep:=true", "loop:=false", "window:=6")]
        try:
            end = time.monotonic() + 60
            while time.monotonic() < end and not all(w in log.read_text() for w in want):
                time.sleep(0.1)
        finally:
            stop_all(procs)
    err = log.read_text()
    assert all(w in err for w in want), err[-2000:]


def test_package_manifests_are_well_formed():
    for pkg in ("hazard_msgs", "hazard_sim", "segway_agent"):
        xml.dom.minidom.parse(str(PKG / pkg / "package.xml"))  # a '--' in a comment breaks colcon


def test_a_second_clock_publisher_is_named_in_a_warning(ctx):
    """/clock is global: two namespaced graphs with publish_clock:=true would both publish it.
    The README says one per domain; the world warns when it sees another."""
    worlds = [WorldNode(context=ctx, namespace=ns,
                        parameter_overrides=params({"lockstep": True, "publish_clock": True}))
              for ns in ("/robot1", "/robot2")]
    g = Graph(ctx, *worlds)
    warned = []

    class Log:
        def warning(self, text, **kw):
            warned.append(text)

        def __getattr__(self, name):
            return lambda *a, **k: None
    try:
        assert g.spin(lambda: worlds[0].count_publishers("/clock") == 2, timeout=10)
        worlds[0].get_logger = lambda: Log()
        worlds[0]._watch_graph()
        assert any("/clock is global" in w for w in warned), warned
    finally:
        g.close()


def test_realtime_world_pauses_while_its_controller_is_gone(ctx):
    probe = PhaseProbe(ctx)
    world = WorldNode(context=ctx, parameter_overrides=params({"tick_rate": 20.0, "flood_speed": 0.05,
                                                               "loop": False}))
    agent = AgentNode(context=ctx)
    g = Graph(ctx, probe, world, StationNode(context=ctx), agent)
    try:
        assert g.spin(lambda: probe.states and probe.states[-1].tick >= 3, timeout=20)
        g.ex.remove_node(agent)
        g.nodes.remove(agent)
        agent.destroy_node()
        assert g.spin(lambda: "waiting for the controller" in probe.outcomes[-1].reason, timeout=10)
        held = world.world.tick
        g.spin(lambda: False, timeout=1.0)  # 20 ticks' worth
        assert world.world.tick == held and not world.world.done
        back = AgentNode(context=ctx)
        g.nodes.append(back)
        g.ex.add_node(back)
        assert g.spin(lambda: world.world.tick > held + 2 or world.world.done, timeout=20)
    finally:
        g.close()
