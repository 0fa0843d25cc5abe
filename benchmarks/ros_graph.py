#!/usr/bin/env python3
"""ROS graph speed: ticks per second of the whole graph (world, station, agent over real DDS
topics on loopback) in lockstep, per map size, and the delay from a /sensor_failure publish to
the agent's phase change (wall time and ticks). All nodes on one executor in one process (one
core). Prints figures only.

    source scripts/activate.sh && python benchmarks/ros_graph.py [--episodes 3]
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
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    print(f"# ros_graph: ROS 2 Jazzy rclpy (PyPI wheels), rmw {os.environ.get('RMW_IMPLEMENTATION', 'default')}, "
          f"one core, lockstep, flood A, A* in the Action phase")
    print(f"{'size':>5} {'episodes':>8} {'ticks':>6} {'ticks/s':>8}   (steady state, start-up excluded)")
    try:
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


if __name__ == "__main__":
    sys.exit(main())
