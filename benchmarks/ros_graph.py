#!/usr/bin/env python3
"""ROS graph speed: ticks per second of the whole graph (world, station, agent over real DDS
topics on loopback) in lockstep, per map size, and the delay from a /sensor_failure publish to
the agent's phase change (wall time and ticks), and a /sensor_failure storm (a second node
publishing 1000 msg/s, half of them with future ticks, at an agent whose graph runs in real time):
messages handled per second, pending schedule and transition history after it. All nodes on one
executor in one process (one core). Prints figures only.

    source scripts/activate.sh && python benchmarks/ros_graph.py [--episodes 3] [--storm-only]

``--processes`` instead runs the graph as ``ros2 launch`` runs it: the world, the station and
the agent as three processes (the installed executables, their default parameters but
``lockstep:=true``, the size, flood A, the seed and pair), free to use every core, and a probe
in this process that times the world's ``flood_state`` per tick; the same steady-state figure.
The agent starts once the probe hears the world's tick 0, so every tick from 1 is timed
(``ROS_GRAPH_DEBUG=1`` prints what an episode the probe saw too little of received).

    source scripts/activate.sh && python benchmarks/ros_graph.py --processes --sizes 256
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

import rclpy  # noqa: E402

from segway_agent.nodes.graph import run_graph  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--episodes", type=int, default=3, help="episodes (pairs) per size")
    ap.add_argument("--storm-only", action="store_true", help="only the /sensor_failure storm")
    ap.add_argument("--storm-seconds", type=float, default=5.0)
    ap.add_argument("--processes", action="store_true",
                    help="world, station and agent as three processes (as ros2 launch runs them)")
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="with --processes: the longest an episode may take [s]")
    args = ap.parse_args()
    if args.processes:
        return processes(args.sizes, args.episodes, args.timeout)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    print(f"# ros_graph: ROS 2 Jazzy rclpy (PyPI wheels), rmw {os.environ.get('RMW_IMPLEMENTATION', 'default')}, "
          f"one core, lockstep, flood A, A* in the Action phase")
    print(f"{'size':>5} {'episodes':>8} {'ticks':>6} {'ticks/s':>8}   (steady state, start-up excluded)")
    try:
        storm(ctx, args.storm_seconds)
        if args.storm_only:
            return 0
        for size in args.sizes:
            ticks = secs = 0.0
            for pair in range(args.episodes):
                rec = run_graph(world={"size": size, "flood_type": "A", "seed": pair, "pair_index": pair},
                                timeout=600, context=ctx)
                t = rec.tick_times  # start-up excluded: first to last complete tick
                ticks += len(t) - 1
                secs += t[-1] - t[0]
            print(f"{size:>5} {args.episodes:>8} {int(ticks):>6} {ticks / secs:>8.0f}", flush=True)
        delays, tick_lag = [], []
        for pair in range(max(3, args.episodes)):
            rec = run_graph(world={"size": 32, "flood_type": "A", "seed": pair, "pair_index": pair},
                            fail_at=5, immediate=True, timeout=120, context=ctx)
            pub_tick, t_pub = rec.failure_published_at[0]
            t_phase = next(t for name, t in rec.phase_received_at if name == "INSURANCE")
            phase_tick = next(tk for tk, _, to, _ in rec.phases if to == "INSURANCE")
            delays.append((t_phase - t_pub) * 1000)
            tick_lag.append(phase_tick - pub_tick)
        print(f"sensor_failure -> phase INSURANCE: median {statistics.median(delays):.1f} ms, "
              f"max {max(delays):.1f} ms; phase changed {max(tick_lag)} tick(s) after the tick "
              f"of the publish at most ({len(delays)} runs, lockstep 32x32)")
    finally:
        rclpy.try_shutdown(context=ctx)
    return 0


def storm(ctx, seconds: float, rate: float = 1000.0) -> None:
    """An operator gone wild: 1000 SensorFailure msg/s at the agent of a running graph."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from hazard_msgs.msg import SensorFailure
    from hazard_sim.nodes.common.qos import STREAM
    from hazard_sim.nodes.station import StationNode
    from hazard_sim.nodes.world import WorldNode
    from segway_agent.nodes.agent import MAX_SCHEDULED, AgentNode
    from segway_agent.nodes.graph import params
    from segway_agent.phases import HISTORY

    ex = SingleThreadedExecutor(context=ctx)
    agent = AgentNode(context=ctx)
    handled = [0]
    inner = agent._on_failure

    def counting(msg):
        handled[0] += 1
        inner(msg)
    list(agent.subscriptions)[-1].callback = counting  # sensor_failure: the last one created
    nodes = [agent, StationNode(context=ctx),
             WorldNode(context=ctx, parameter_overrides=params({"tick_rate": 10.0, "flood_type": "A",
                                                                "flood_speed": 0.01, "loop_delay": 0.5})),
             Node("storm", context=ctx)]
    pub = nodes[-1].create_publisher(SensorFailure, "sensor_failure", STREAM)
    for n in nodes:
        ex.add_node(n)
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        sent, t0 = 0, time.monotonic()
        ticks0 = 0
        seen = [0]
        state_cb = next(s for s in agent.subscriptions if s.topic_name.endswith("flood_state"))
        inner_state = state_cb.callback

        def counting_ticks(msg):
            seen[0] += 1
            inner_state(msg)
        state_cb.callback = counting_ticks
        while time.monotonic() - t0 < seconds:
            due = int((time.monotonic() - t0) * rate)
            while sent < due:
                pub.publish(SensorFailure(failed=bool(sent % 2), tick=(1000 + sent) if sent % 4 == 0 else 0))
                sent += 1
            ex.spin_once(timeout_sec=0.0005)
        for _ in range(200):
            ex.spin_once(timeout_sec=0.005)
        print(f"sensor_failure storm: {sent} sent in {seconds:g} s ({rate:.0f}/s), the agent handled "
              f"{handled[0]} ({100 * handled[0] / max(sent, 1):.0f} %); world ticks meanwhile "
              f"{seen[0] - ticks0} flood_state messages (10/s expected); pending schedule "
              f"{len(agent.scheduled)} (cap {MAX_SCHEDULED}), phase history "
              f"{len(agent.machine.history)} transitions (cap {HISTORY})", flush=True)
    finally:
        for n in nodes:
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


def _signal_group(proc, sig) -> None:
    """Send ``sig`` to ``proc``'s process group (it was started in a session of its own)."""
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def processes(sizes, episodes: int, timeout: float = 600.0) -> int:
    """The graph as three processes (see the module docstring); prints ticks/s per size.
    ``timeout``: the longest an episode may take [s]."""
    import pathlib
    import signal
    import subprocess
    import tempfile
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    from hazard_msgs.msg import EpisodeOutcome, FloodState
    from hazard_sim.nodes.common.qos import LATCHED_LOG, STREAM

    install = pathlib.Path(__file__).resolve().parents[1] / "ros2_ws" / "install"
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    print(f"# ros_graph --processes: ROS 2 Jazzy rclpy (PyPI wheels), rmw "
          f"{os.environ.get('RMW_IMPLEMENTATION', 'default')}, world / station / agent as three "
          f"processes on {cores} cores, lockstep, flood A, A* in the Action phase")
    print(f"{'size':>5} {'episodes':>8} {'ticks':>6} {'ticks/s':>8}   (steady state, start-up excluded)")
    probe = Node("ros_graph_probe", context=ctx)
    times: dict[int, float] = {}
    outcomes: list = []
    deep = QoSProfile(depth=1000, history=STREAM.history, reliability=STREAM.reliability,
                      durability=STREAM.durability)  # a probe that falls behind drops nothing
    probe.create_subscription(FloodState, "flood_state",
                              lambda m: times.setdefault(m.tick, time.perf_counter()), deep)
    probe.create_subscription(EpisodeOutcome, "outcome",
                              lambda m: outcomes.append(m) if m.status != EpisodeOutcome.RUNNING else None,
                              LATCHED_LOG)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)

    def episode(size: int, pair: int):
        """(ticks, seconds) from the first to the last tick the probe received, or None when
        those span less than four fifths of the episode (the world steps once the agent is
        there; the probe may be matched later). The nodes run in their own process groups, their stderr in files
        shown if the episode does not end."""
        times.clear()
        outcomes.clear()
        world = [f"size:={size}", "flood_type:=A", f"seed:={pair}", f"pair_index:={pair}",
                 "lockstep:=true", "loop:=false"]
        procs, logs = [], []

        def launch(pkg, name, kvs):
            logs.append(tempfile.TemporaryFile("w+"))
            procs.append(subprocess.Popen(
                [str(install / pkg / "lib" / pkg / name), "--ros-args",
                 *[a for kv in kvs for a in ("-p", kv)]],
                stdout=subprocess.DEVNULL, stderr=logs[-1], start_new_session=True))

        try:
            # the world first: it re-sends tick 0 until its controller is there, so once the
            # probe hears it, the probe sees every tick the agent then drives
            launch("hazard_sim", "station", [])
            launch("hazard_sim", "world", world)
            end = time.monotonic() + timeout
            while not times and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            launch("segway_agent", "agent", [])
            while not outcomes and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
        finally:
            for p in procs:
                _signal_group(p, signal.SIGINT)
            for p in procs:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    _signal_group(p, signal.SIGKILL)
                    p.wait()
        if not outcomes:
            tails = []
            for name, log in zip(("station", "world", "agent"), logs):
                log.seek(0)
                tails.append(f"--- {name} stderr (end) ---\n{log.read()[-1500:]}")
            raise RuntimeError(f"no outcome within {timeout:g} s at size {size}, pair {pair}\n"
                               + "\n".join(tails))
        for log in logs:
            log.close()
        last = outcomes[-1].tick
        if last < 2:
            raise RuntimeError(f"the episode at size {size}, pair {pair} ended at tick {last}: too "
                               f"short to time")
        ks = [k for k in sorted(times) if 1 <= k <= last]
        if len(ks) < 2 or ks[-1] - ks[0] < 0.8 * last:  # matched late: too little of it seen
            if os.environ.get("ROS_GRAPH_DEBUG"):
                print(f"# size {size} pair {pair}: {len(ks)} ticks received of {last}, "
                      f"{ks[:3]} .. {ks[-3:]}", flush=True)
            return None
        return ks[-1] - ks[0], times[ks[-1]] - times[ks[0]]

    try:
        for size in sizes:
            ticks = secs = 0.0
            for pair in range(episodes):
                for _ in range(3):
                    got = episode(size, pair)
                    if got is not None:
                        break
                else:
                    raise RuntimeError(f"the probe missed most ticks three times at size {size}, pair {pair}")
                ticks += got[0]
                secs += got[1]
            print(f"{size:>5} {episodes:>8} {int(ticks):>6} {ticks / secs:>8.0f}", flush=True)
    finally:
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
