#!/usr/bin/env python3
"""Training speed: steps per second of the training loop (env step + key + epsilon-greedy action
+ table update) on one core, per map size and learner; then the wall-clock speed-up of the
``benchmark`` tool with 1 and N worker processes on the same task set. Prints figures only.

    .venv/bin/python benchmarks/training_speed.py [--episodes 3000] [--workers 2]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np

from hazard_sim import FloodConfig, HazardWorld, benchmark_map
from dataclasses import replace

from hazard_sim.scenario import Scenario
from segway_agent.training import DEFAULT_LEARNER, TrainConfig, new_learner, run_training_episode


def training_rate(size: int, kind: str, flood: str, episodes: int, backoff: str = "none",
                  station: bool = True) -> tuple[float, int]:
    cfg = TrainConfig(scenario=Scenario(size=size, station=station), learner=kind,
                      learner_config=replace(DEFAULT_LEARNER, backoff=backoff))
    learner = new_learner(cfg)
    maps = [benchmark_map(size, "sparse", i) for i in range(10)]
    worlds = [HazardWorld(b.map, FloodConfig(flood), cfg.sensors, cfg.rewards) for b in maps]
    rng = np.random.default_rng(0)
    steps = 0
    t0 = time.perf_counter()
    for e in range(episodes):
        b, w = maps[e % 10], worlds[e % 10]
        sx, sy, gx, gy = (int(v) for v in b.pairs[rng.integers(100)])
        w.reset(rng, start=(sx, sy), goal=(gx, gy))
        run_training_episode(w, learner)
        steps += w.tick
    return steps / (time.perf_counter() - t0), learner.n_states


def benchmark_wall(workers: int, out: str) -> float:
    from segway_agent.cli.benchmark import main as bench

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        bench(["--sizes", "32", "64", "--floods", "A", "C", "D", "--methods", "double-q", "q-learning",
               "--iterations", "60", "--pairs", "10", "--workers", str(workers), "--out", out,
               "--quiet"])
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=3000)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--skip-speedup", action="store_true")
    ap.add_argument("--backoff", default="none", help="the learners' back-off levels")
    ap.add_argument("--station", type=int, default=1, help="1: key with the station, 0: without")
    args = ap.parse_args()
    print(f"# training_speed: python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, {os.cpu_count()} cores")
    if hasattr(os, "sched_setaffinity"):
        cores = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(cores)})
    print(f"# backoff {args.backoff}, station {bool(args.station)}")
    print(f"{'size':>5} {'learner':>9} {'flood':>5} {'train steps/s':>14} {'states':>8}")
    for size in args.sizes:
        for kind in ("double_q", "q"):
            for flood in ("A", "E"):
                rate, states = training_rate(size, kind, flood, args.episodes, args.backoff,
                                             bool(args.station))
                print(f"{size:>5} {kind:>9} {flood:>5} {rate:>14,.0f} {states:>8,}", flush=True)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
    if not args.skip_speedup:
        tmp = tempfile.mkdtemp(prefix="bench-speedup-")
        try:
            w1 = benchmark_wall(1, os.path.join(tmp, "w1"))
            wn = benchmark_wall(args.workers, os.path.join(tmp, f"w{args.workers}"))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        print(f"benchmark (12 training tasks): 1 worker {w1:.1f} s, {args.workers} workers "
              f"{wn:.1f} s: speed-up {w1 / wn:.2f}x (ideal {args.workers}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
