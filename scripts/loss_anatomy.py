#!/usr/bin/env python3
"""Why episodes are lost: every lost episode of a policy on generated validation maps, with the
tick it ended, how it ended and whether the robot still had a way home.

For each lost episode (failed or timed out) the script replays it on the engine
(``HazardWorld``, the same maps, pairs and flood draws as ``transfer score``) and reports:

* ``end_tick``: the tick the episode ended;
* ``cut_tick``: the first tick at which no free path led from the robot's cell to the safe zone
  through the water of that tick (``gridgraph.bfs_distance``; water never recedes, so once cut
  off the robot stays cut off). A failed episode ends on a wet cell, so it is at most
  ``end_tick``; empty only for a timed-out episode whose way home was open to the end. One
  approximation: the search counts water as closed for the diagonal no-squeeze rule, where the
  engine counts only obstacles, so a diagonal step between two wet cells is not a way here
  (the replays checked had none);
* ``d0``: the start cell's free-path distance [moves] to the safe zone on the static map (the
  fewest ticks any robot needs);
* ``prior_first_move`` / ``first_move``: the map prior's first move at the start (sensor
  setting ``home``) and the policy's (``N``, ``NE``, ... ``NW``);
* ``kind``: ``tick 1`` (lost at the first flooded tick: the flood started on the robot's cell or
  entered it with the robot's first move), ``cut off`` (``cut_tick`` before the end), ``caught``
  (the way home was open one tick before the water reached the robot) or ``timed out``.

    python scripts/loss_anatomy.py --size 32 --density dense --flood D \\
        --out docs/insurance-transfer/loss-anatomy-32-dense-D.csv
    python scripts/loss_anatomy.py --size 256 --density dense --flood E --style streets \\
        --pairs 10 --out docs/insurance-transfer/loss-anatomy-streets256-dense-E.csv

The policy is the shipped Insurance table (``--qtable`` another; ``--policy astar-now`` the
baseline on the same episodes); memory 32 and the shield as deployed. Validation maps only: the
script is for understanding the design, never for scoring it.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from hazard_sim import build
from hazard_sim.fileio import atomic_write_csv
from hazard_sim.gridgraph import bfs_distance
from hazard_sim.core import NO_WAY
from hazard_sim.world import ACTION_NAMES, Status
from segway_agent.policies import DEFAULT_MEMORY, AStarPolicy, deployed_policy
from segway_agent.qtable import load_learner
from segway_agent.training import table_scenario
from segway_agent.transfer import INSURANCE_QTABLE, TransferConfig, episode_rng, map_set


def _name(a: int) -> str:
    return "none" if a == NO_WAY else ACTION_NAMES[a]


def cut_off(gmap, arrival: np.ndarray, cell: tuple[int, int], tick: int) -> bool:
    """Whether no free path leads from ``cell`` ``(x, y)`` to the safe zone through the water of
    ``tick`` (cells with ``arrival <= tick``) and the obstacles."""
    closed = gmap.obstacles | (arrival <= tick)
    x, y = cell
    if closed[y, x]:
        return True
    return not np.isfinite(bfs_distance(closed, gmap.safe & ~closed)[y, x])


def first_cut(gmap, arrival: np.ndarray, path: list[tuple[int, int]]) -> int | None:
    """The first tick ``t`` at which the robot at ``path[t]`` is cut off, or ``None``. Being cut
    off is monotone in time (water never recedes, and a cut-off robot can only move inside its
    dry region), so a binary search finds it."""
    end = len(path) - 1
    if not cut_off(gmap, arrival, path[end], end):
        return None
    lo, hi = 0, end  # cut at hi; find the first
    while lo < hi:
        mid = (lo + hi) // 2
        if cut_off(gmap, arrival, path[mid], mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--density", choices=("sparse", "dense"), default="dense")
    ap.add_argument("--flood", choices=tuple("ABCDE"), default="D")
    ap.add_argument("--style", choices=("blocks", "streets"), default="blocks")
    ap.add_argument("--maps", type=int, default=10)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--policy", choices=("insurance", "astar-now"), default="insurance")
    ap.add_argument("--qtable", type=Path, default=INSURANCE_QTABLE)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if args.policy == "insurance":
        learner, meta = load_learner(args.qtable)
        base = table_scenario(meta)  # the scenario the table was trained under

        def make():
            return deployed_policy(learner, meta, DEFAULT_MEMORY)
    else:
        base = TransferConfig().scenario

        def make():
            return AStarPolicy(forecast=False)
    cell = base.with_(size=args.size, density=args.density, flood_type=args.flood)
    kind = build.flood_config(cell).kind
    rows, kinds, episodes = [], Counter(), 0
    for bm in map_set("validation", args.size, args.density, args.maps, args.style):
        world = build.world(cell, bm.map)
        policy = make()
        home = bfs_distance(bm.map.obstacles, bm.map.safe & ~bm.map.obstacles)  # static, per map
        for j in range(min(args.pairs, len(bm.pairs))):
            sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
            world.reset(episode_rng(0, bm, kind, j), start=(sx, sy), goal=(gx, gy))
            policy.reset(world)
            d0 = home[sy, sx]
            prior, _ = world.home_plan() if cell.home else (NO_WAY, 0)
            path, moves = [world.agent], []
            while not world.done:
                moves.append(policy.act(world))
                world.step(moves[-1])
                path.append(world.agent)
            episodes += 1
            status = Status(world.status)
            if status == Status.SUCCEEDED:
                continue
            cut = first_cut(bm.map, world.arrival, path)
            if world.tick <= 1:
                what = "tick 1"
            elif cut is not None and cut < world.tick:
                what = "cut off"
            elif status == Status.TIMED_OUT:
                what = "timed out"
            else:
                what = "caught"
            kinds[what] += 1
            rows.append({"policy": args.policy, "map": bm.label, "pair": j, "style": args.style,
                         "size": args.size, "density": args.density, "flood": args.flood,
                         "status": status.name.lower(), "end_tick": world.tick,
                         "cut_tick": "" if cut is None else cut, "d0": int(d0), "kind": what,
                         "prior_first_move": _name(prior), "first_move": _name(moves[0])})
    lost = len(rows)
    print(f"{args.policy} on {args.maps} validation {args.style} maps x {args.pairs} pairs, "
          f"{args.size} {args.density} {args.flood}: {lost} of {episodes} lost: "
          + ", ".join(f"{k} {v}" for k, v in kinds.most_common()))
    first = Counter((r["prior_first_move"] == r["first_move"]) for r in rows if r["kind"] == "tick 1")
    if first:
        print(f"lost at tick 1: the first move was the map prior's in {first[True]}, "
              f"the policy chose another in {first[False]}")
    cuts = [(r["cut_tick"], r["d0"]) for r in rows if r["kind"] == "cut off"]
    if cuts:
        ratio = np.array([c / d for c, d in cuts])
        print(f"cut off at {np.median([c for c, _ in cuts]):.0f} ticks (median), "
              f"{np.median(ratio):.2f} x the start's static distance home "
              f"(quartiles {np.quantile(ratio, 0.25):.2f}-{np.quantile(ratio, 0.75):.2f})")
    if args.out and rows:
        atomic_write_csv(args.out, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
