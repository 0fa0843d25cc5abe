#!/usr/bin/env python3
"""City scale: map generation, training and evaluation from 32x32 to 1024x1024, in one run.

Per map size (sparse benchmark maps, the scenario's defaults otherwise), printed as measured:

* ``maps``: seconds to generate one benchmark map (cache cleared) and to build its world
  (zone distances for the progress reward, the sonar table, the move table);
* ``train``: steps/s of ``train()`` in-process on the compiled kernel, 10 maps, flood
  ``--flood`` (``--iterations`` iterations; world set-up included), and, with ``--many-maps``,
  the same number of episodes on ten maps, on those ten repeated to that many worlds (the same
  states, more map data) and on that many maps (per-map set-up paid before and reported apart),
  with the table entries each ends with;
* ``eval``: the trained greedy policy on the kernel (episodes/s) and the A* baselines ``a*``
  (forecast) and ``a*-now`` (replanning) on ``--astar-pairs`` pairs of 2 maps under flood
  ``--astar-flood`` (per-map caches warm): steps/s and success rate with whole episodes
  compiled (:mod:`segway_agent.baseline_episodes`, what ``evaluate`` runs), with the compiled
  planner in the Python episode loop, and, up to ``--reference-up-to``, with the Python
  reference planner and loop (``HAZARD_KERNEL=0``, the code before issue 17), checking the
  outcomes are equal (``--repeats``: the median of that many interleaved runs);
* MiniGrid's bare ``EmptyEnv(size).step()`` measured in the same run, and the ratios.

The machine may be shared: figures are noisy; compare the ratios measured in the same run.

    .venv/bin/python benchmarks/city_scale.py [--sizes 32 64 128 256 512 1024] [--many-maps 100]
    .venv/bin/python benchmarks/city_scale.py --sizes 128 256 --astar-only --repeats 3
    .venv/bin/python benchmarks/city_scale.py --sizes 32 64 128 256 --many-maps 100 \
        --many-maps-only --iterations 200 --repeats 3 --flood A
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

from engine_speed import minigrid_rate  # this folder's MiniGrid measurement
from hazard_sim import build, generator
from hazard_sim.scenario import Scenario
from hazard_sim.world import HazardWorld
from segway_agent import kernel
from segway_agent.evaluation import evaluate
from segway_agent.learners import make_learner
from segway_agent.policies import LearnedPolicy, make_policy
from segway_agent.settings import DEFAULT_SETTINGS, apply_settings, load_settings
from segway_agent.training import TrainConfig, learner_abstraction, train

GROUPS = load_settings(DEFAULT_SETTINGS)


def map_costs(size: int, n: int) -> tuple[float, float]:
    """Seconds per map: generation (cache cleared), then the world build."""
    sc = Scenario(size=size)
    generator._benchmark_map.cache_clear()
    t0 = time.perf_counter()
    maps = [generator.benchmark_map(size, "sparse", i) for i in range(n)]
    t1 = time.perf_counter()
    for bm in maps:
        HazardWorld(bm.map, build.flood_config(sc), build.sensor_config(sc), build.reward_config(sc),
                    sc.steps_limit)
    return (t1 - t0) / n, (time.perf_counter() - t1) / n


def config(size: int, flood: str, iterations: int) -> TrainConfig:
    return apply_settings(TrainConfig(scenario=Scenario(size=size, flood_type=flood),
                                      iterations=iterations), GROUPS)


def train_rate(cfg: TrainConfig):
    t0 = time.perf_counter()
    res = train(cfg, progress=False, kernel=True)
    return res, res.learner.updates / (time.perf_counter() - t0)


def many_maps_rate(cfg: TrainConfig, maps, episodes: int) -> tuple[float, float, int]:
    """Steps/s of kernel training on sparse maps of the size (generated here, by index in the
    benchmark's seeding): ``maps`` distinct maps (indices 0..maps-1) or a list of indices (a
    repeated index is another world of the same map), ``episodes`` episodes over them in turn;
    also the set-up [s] (maps, worlds, the kernel's packed arrays) paid once before them, and
    the learner's table entries at the end."""
    from segway_agent.kernel import TrainSession
    idx = list(range(maps)) if isinstance(maps, int) else list(maps)
    n_maps = len(idx)
    t0 = time.perf_counter()
    sc = cfg.scenario
    bms = [generator._benchmark_map(sc.size, "sparse", i) for i in idx]
    worlds = [HazardWorld(bm.map, build.flood_config(sc), build.sensor_config(sc), build.reward_config(sc),
                          sc.steps_limit) for bm in bms]
    learner = make_learner(cfg.learner, 8, cfg.learner_config, seed=0,
                           abstraction=learner_abstraction(cfg.learner_config, cfg.sensors))
    session = TrainSession(learner, worlds, [bm.pairs for bm in bms])
    setup = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    session.run_drawn([0], rng) if session.can_draw else None  # warm
    ids = [i % n_maps for i in range(episodes)]
    t1 = time.perf_counter()
    for k in range(0, episodes, 10 * n_maps):
        chunk = ids[k:k + 10 * n_maps]
        if session.can_draw:
            session.run_drawn(chunk, rng)
        else:
            starts, draws = [], []
            for m in chunk:
                sx, sy, _, _ = (int(v) for v in bms[m].pairs[rng.integers(len(bms[m].pairs))])
                starts.append((sx, sy))
                draws.append(session.wa.draw(m, rng))
            session.run(chunk, starts, draws)
    steps = session.lstate[3]
    return steps / (time.perf_counter() - t1), setup, int(session.tables.n)


def many_maps(size: int, cfg: TrainConfig, n: int, episodes: int, repeats: int) -> None:
    """Print the same ``episodes`` trained on 10 maps, on those 10 repeated to ``n`` worlds
    (the same states, ``n / 10`` times the map data), and on ``n`` distinct maps: the medians
    of ``repeats`` interleaved runs, and the table entries each run ends with."""
    kinds = {"10 maps": 10, f"the 10 repeated to {n} worlds": [i % 10 for i in range(n)],
             f"{n} maps": n}
    runs: dict = {k: [] for k in kinds}
    for _ in range(repeats):  # interleaved: a burst of load hits every kind alike
        for k, maps in kinds.items():
            runs[k].append(many_maps_rate(cfg, maps, episodes))
    med = {k: statistics.median(r[0] for r in rs) for k, rs in runs.items()}
    base = med["10 maps"]
    parts = [f"{k} {med[k]:,.0f} steps/s ({med[k] / base:.0%}; {runs[k][-1][2]:,} entries, "
             f"set-up {runs[k][-1][1]:.2f} s before)" for k in kinds]
    print(f"[{size}] {episodes} episodes, median of {repeats}: " + "; ".join(parts), flush=True)


def many_maps_rows(size: int, cfg: TrainConfig, args) -> None:
    """:func:`many_maps` for ``size``, if ``--many-maps`` asks for it at that size."""
    if args.many_maps and size <= args.many_maps_up_to:
        many_maps(size, cfg, args.many_maps, 10 * args.iterations, args.repeats)


ASTAR_MODES = {"episodes": "compiled episodes", "planner": "compiled planner, Python loop",
               "reference": "Python reference"}


def astar_run(name: str, sc: Scenario, pairs: int, mode: str):
    """(steps/s, success rate, outcomes) of an A* baseline on 2 maps (the worlds' per-map
    caches warm: the maps' set-up is not the planner's). ``mode``: ``episodes`` (whole episodes
    compiled, :mod:`segway_agent.baseline_episodes`: what ``evaluate`` runs), ``planner`` (the
    compiled planner in the Python episode loop, ``kernel=False``) or ``reference`` (the Python
    planner and loop, ``HAZARD_KERNEL=0``: the code before issue 17)."""
    evaluate(lambda: make_policy(name), sc, maps=(0, 1), pairs=1)
    os.environ["HAZARD_KERNEL"] = "0" if mode == "reference" else "1"
    try:
        t0 = time.perf_counter()
        ev = evaluate(lambda: make_policy(name), sc, maps=(0, 1), pairs=pairs,
                      kernel=False if mode == "planner" else None)
        dt = time.perf_counter() - t0
    finally:
        os.environ["HAZARD_KERNEL"] = "1"
    return ev.steps / dt, ev.rate, ev.outcomes


def train_and_evaluate(size: int, cfg: TrainConfig, args, mg) -> None:
    """The training rows (10 maps, optionally many) and the greedy evaluation of one size."""
    train_rate(config(size, args.flood, 1))  # warm the per-map caches
    res, rate = train_rate(cfg)
    ratio = f" = {rate / mg:.0f}x MiniGrid" if mg else ""
    print(f"[{size}] train (kernel, 10 maps, {args.iterations} it, "
          f"{res.learner.updates:,} steps): {rate:,.0f} steps/s{ratio}", flush=True)
    many_maps_rows(size, cfg, args)
    t0 = time.perf_counter()
    ev = evaluate(lambda: LearnedPolicy(res.learner), cfg.scenario, pairs=100)
    dt = time.perf_counter() - t0
    print(f"[{size}] evaluate greedy (kernel): {ev.episodes / dt:,.0f} episodes/s, "
          f"success {ev.rate:.1%}", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128, 256, 512, 1024])
    ap.add_argument("--flood", default="E")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--many-maps", type=int, default=0,
                    help="also train on this many maps, the same episodes as on ten")
    ap.add_argument("--many-maps-up-to", type=int, default=256)
    ap.add_argument("--many-maps-only", action="store_true",
                    help="only the --many-maps runs (10 x --iterations episodes, flood --flood)")
    ap.add_argument("--astar-pairs", type=int, default=100,
                    help="standard pairs per map, 2 maps, at 128 and below; fewer above "
                         "(x 128 / size, at least 5)")
    ap.add_argument("--astar-flood", default="A", help="flood of the A* runs (default A, the "
                    "issue's measurement)")
    ap.add_argument("--reference-up-to", type=int, default=256,
                    help="largest size at which the Python reference A* is timed too")
    ap.add_argument("--minigrid-steps", type=int, default=20_000)
    ap.add_argument("--astar-only", action="store_true",
                    help="only the maps' costs and the A* runs (no training, no greedy evaluation)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="A* and --many-maps runs: time each mode this many times, "
                         "interleaved, and print the median")
    args = ap.parse_args()
    if 0 < args.many_maps <= 10:
        ap.error(f"--many-maps is compared with ten maps: give more than 10, not {args.many_maps}")
    if kernel.numba is None:
        print("numba is not installed", file=sys.stderr)
        return 1
    kernel.warm_up()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"# city_scale: python {platform.python_version()}, numpy {np.__version__}, numba "
          f"{kernel.numba.__version__}, {os.cpu_count()} cores (shared: noisy), one core pinned; "
          f"flood {args.flood}, sparse maps")
    for size in args.sizes:
        mg = minigrid_rate(size, args.minigrid_steps)
        mg_txt = f"{mg:,.0f} steps/s" if mg else "n/a (pip install minigrid)"
        gen, build = map_costs(size, 2)
        print(f"[{size}] MiniGrid bare EmptyEnv({size}).step(): {mg_txt}", flush=True)
        print(f"[{size}] maps: generate {gen:.3f} s/map, build the world {build:.3f} s/map",
              flush=True)
        cfg = config(size, args.flood, args.iterations)
        if args.many_maps_only:
            many_maps_rows(size, cfg, args)
            continue
        if not args.astar_only:
            train_and_evaluate(size, cfg, args, mg)
        asc = cfg.scenario.with_(flood_type=args.astar_flood)
        pairs = min(args.astar_pairs, max(5, args.astar_pairs * 128 // size))
        modes = ["episodes", "planner"] + (["reference"] if size <= args.reference_up_to else [])
        for name in ("a*", "a*-now"):
            runs: dict = {m: [] for m in modes}
            for _ in range(args.repeats):  # interleaved: a burst of load hits every mode alike
                for m in modes:
                    runs[m].append(astar_run(name, asc, pairs, m))
            rate = {m: statistics.median(r[0] for r in runs[m]) for m in modes}
            outs = {m: runs[m][0][1:] for m in modes}
            for m in modes:
                assert outs[m] == outs["episodes"], f"{name}: {m} outcomes differ"
            parts = [f"{ASTAR_MODES[m]} {rate[m]:,.0f} steps/s" for m in modes]
            if mg:
                parts[0] += f" = {rate['episodes'] / mg:.0f}x MiniGrid"
            ratios = [f"{rate['episodes'] / rate[m]:.1f}x the {ASTAR_MODES[m]}" for m in modes[1:]]
            print(f"[{size}] evaluate {name}, flood {args.astar_flood}, {2 * pairs} episodes, "
                  f"median of {args.repeats}: " + "; ".join(parts) + f"; success "
                  f"{outs['episodes'][0]:.1%} in every mode (same outcomes); compiled episodes: "
                  + ", ".join(ratios), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
