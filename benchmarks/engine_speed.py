#!/usr/bin/env python3
"""Engine speed: environment steps per second with random actions, on one core.

Measures, per map size and flood type, with resets counted in:
  core   HazardWorld.step() + HazardWorld.key() (what a tabular learner uses)
  gym    HazardRelocationEnv.step() unwrapped (dict observation + info with the key)
and, when ``minigrid`` is installed, the bare step() of MiniGrid's EmptyEnv at the same size,
with the ratio. Prints peak resident memory at the end. Not a test: it prints figures only.

    .venv/bin/python benchmarks/engine_speed.py [--steps 100000] [--sizes 32 64 128]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time

import numpy as np

from hazard_sim import FLOOD_TYPES, FloodConfig, HazardWorld, benchmark_map
from hazard_sim.env import HazardRelocationEnv


def core_rate(size: int, kind: str, steps: int) -> float:
    world = HazardWorld(benchmark_map(size, "sparse", 0).map, FloodConfig(kind))
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 8, steps).tolist()
    world.reset(rng)
    step, key, reset = world.step, world.key, world.reset
    t0 = time.perf_counter()
    for a in acts:
        _, term, trunc = step(a)
        key()
        if term or trunc:
            reset(rng)
    return steps / (time.perf_counter() - t0)


def gym_rate(size: int, kind: str, steps: int) -> float:
    env = HazardRelocationEnv(size=size, density="sparse", flood=kind, map_index=0)
    acts = np.random.default_rng(0).integers(0, 8, steps).tolist()
    env.reset(seed=0)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = step(a)
        if term or trunc:
            reset()
    return steps / (time.perf_counter() - t0)


def minigrid_rate(size: int, steps: int) -> float | None:
    try:
        from minigrid.envs import EmptyEnv
    except ImportError:
        return None
    env = EmptyEnv(size=size, max_steps=10**9)
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 3, steps).tolist()
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    return steps / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000, help="steps per measurement")
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--floods", default="".join(FLOOD_TYPES))
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    print(f"# engine_speed: python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, one core, {args.steps} random steps per cell, resets included")
    print(f"{'size':>5} {'flood':>5} {'core steps/s':>13} {'gym steps/s':>12}")
    core128 = []
    for size in args.sizes:
        benchmark_map(size, "sparse", 0)  # generate outside the timing
        for kind in args.floods:
            c = core_rate(size, kind, args.steps)
            g = gym_rate(size, kind, args.steps)
            if size == 128:
                core128.append((c, g))
            print(f"{size:>5} {kind:>5} {c:>13,.0f} {g:>12,.0f}", flush=True)
    mg = {size: minigrid_rate(size, min(args.steps, 20_000)) for size in args.sizes}
    if any(v is not None for v in mg.values()):
        print(f"{'size':>5} {'MiniGrid EmptyEnv steps/s':>26}")
        for size, v in mg.items():
            print(f"{size:>5} {v:>26,.0f}")
        if core128 and mg.get(128):
            worst_core = min(c for c, _ in core128)
            worst_gym = min(g for _, g in core128)
            print(f"ratio at 128x128 (slowest flood): core {worst_core / mg[128]:.1f}x, "
                  f"gym {worst_gym / mg[128]:.1f}x MiniGrid EmptyEnv")
    else:
        print("minigrid not installed: pip install minigrid to measure it in the same run")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(f"peak resident memory: {rss / 1024:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
