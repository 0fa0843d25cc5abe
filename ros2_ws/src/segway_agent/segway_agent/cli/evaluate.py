"""``evaluate``: success rate of a policy on a benchmark cell's standard pairs.

    ros2 run segway_agent evaluate --qtable runs/32-sparse-A/qtable.npz --flood-type B
    python -m segway_agent.cli.evaluate --policy astar --size 64 --density dense --flood-type E
    python -m segway_agent.cli.evaluate --qtable q.npz --size 32 --flood-type A --gif out/ep.gif
    python -m segway_agent.cli.evaluate --policy astar-now --map-file Berlin_1_256.map --pairs 100

``--map-file`` (one or more files: the project's text format, MovingAI ``.map``, ROS map_server
``.yaml``) plays those maps instead of the benchmark's, on their standard pairs (drawn from the
map's pools, seeded by its content; see docs/maps.md).
    python -m segway_agent.cli.evaluate --policy insurance --map-set unseen --size 64 --flood-type D

A Q-table is checked against the world's observation configuration before it runs. Every
method faces the same episodes (see :mod:`segway_agent.evaluation`), so numbers from here,
``train`` and ``benchmark`` compare directly. ``--gif`` also records the first episode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hazard_sim import build, runs
from hazard_sim.clierrors import CliError, check_output_file
from hazard_sim.clierrors import main as cli_main
from hazard_sim.fileio import atomic_write_text
from hazard_sim.generator import map_set_map
from hazard_sim.replay import run_episode, save_episode
from hazard_sim.scenario import names

from ..evaluation import cases_of, episode_rng_of, evaluate
from ..policies import DEFAULT_MEMORY, deployed_policy, deploys_shield, make_policy
from ..qtable import QTableError, check_observation, load_learner, observation_meta
from ..training import table_scenario
from ..transfer import INSURANCE_QTABLE, evaluate_maps
from .options import (add_memory_argument, add_kernel_argument, add_scenario_arguments, kernel_of,
                      map_files_of, map_set_of, scenario_of)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="evaluate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    who = ap.add_mutually_exclusive_group(required=True)
    who.add_argument("--qtable", type=Path, help="a Q-table file (greedy policy)")
    who.add_argument("--policy", choices=("insurance", "astar", "astar-now", "random", "a*",
                                          "a*-now"),
                     help="insurance: the shipped Insurance policy (the Q-table trained once on "
                          "generated training maps, segway_agent/data/insurance_qtable.npz); or a "
                          "baseline: astar (with the forecast), astar-now, random")
    ap.add_argument("--map-set", choices=("benchmark", "unseen"), default="benchmark",
                    help="benchmark: the benchmark maps --maps (the report protocol's); unseen: "
                         "maps --maps of the generated test set (seeds 3,000,000 + index, "
                         "disjoint from the benchmark and from every training and validation "
                         "map; docs/insurance-transfer.md)")
    runs.add_argument(ap, runs.MAPS, help="map indices, 0-9: benchmark maps, or with --map-set "
                                          "unseen the generated test maps (not with --map-file)")
    runs.add_argument(ap, runs.PAIRS, help="standard pairs per map, 1-100")
    runs.add_argument(ap, runs.SEED, help="seed of the episodes' flood draws")
    ap.add_argument("--gif", type=Path, help="record the first episode as a GIF")
    ap.add_argument("--json", type=Path, help="write the result as JSON")
    add_memory_argument(
        ap, help="with --qtable: the policy's loop-breaking memory [steps] (0 = plain "
                 f"greedy; default {DEFAULT_MEMORY}, what the agent node deploys)")
    add_kernel_argument(ap)
    # with --qtable, the sensors and rewards come from the table's own metadata
    add_scenario_arguments(ap)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 a bad argument, file or OS error (one line), 130 on Ctrl-C
    (143 on SIGTERM; nothing is written before the end, so nothing is half-written)."""
    return cli_main(build_parser(), argv, _main,
                    lambda a: "interrupted: nothing written (evaluate writes only when it is "
                              "done; re-run the command)")


def _main(args) -> int:
    for path, option in ((args.json, "--json"), (args.gif, "--gif")):
        if path is not None:  # refused now, not after every episode has run
            check_output_file(path, option)
    sc = scenario_of(args)
    if args.policy == "insurance":
        args.qtable = INSURANCE_QTABLE
    if args.qtable is not None:
        learner, meta = load_learner(args.qtable)
        try:
            trained = table_scenario(meta)
        except (TypeError, ValueError) as exc:
            raise QTableError(f"{args.qtable}: bad training record in its metadata ({exc})") from None
        # the table fixes what it observes (sensors) and what it was trained for (rewards)
        sc = sc.with_(**{n: getattr(trained, n) for n in names("sensors") + names("rewards")})
        check_observation(meta, observation_meta(build.sensor_config(sc)), args.qtable)

        def make():
            return deployed_policy(learner, meta, args.memory)
        name = f"{meta['learner']} from {args.qtable}" + (f" (memory {args.memory}"
                                                          if args.memory else " (greedy") + \
            (", shield)" if deploys_shield(meta) else ")")
    else:
        def make():
            return make_policy(args.policy, seed=args.seed)
        name = {"astar": "a*", "astar-now": "a*-now"}.get(args.policy, args.policy)
    if args.map_set == "unseen":
        if map_files_of(args):
            raise CliError("--map-set unseen and --map-file are two map sources: give one")
        maps = [map_set_map("test", sc.size, sc.density, i) for i in args.maps]
        ev = evaluate_maps(make, sc, maps, pairs=args.pairs, seed=args.seed,
                           kernel=kernel_of(args))
        where = f"{sc.size}x{sc.size} {sc.density} (unseen test maps)"
    else:
        maps = map_set_of(args, sc) if map_files_of(args) else list(args.maps)
        ev = evaluate(make, sc, maps=maps, pairs=args.pairs, seed=args.seed,
                      kernel=kernel_of(args))
        where = (", ".join(m.name for m in maps) if map_files_of(args)
                 else f"{sc.size}x{sc.size} {sc.density}")
    lo, hi = ev.ci95
    print(f"{name} on {where}, flood {sc.flood_type}: success "
          f"{ev.rate:.1%} (95% CI {lo:.1%}-{hi:.1%}) over {ev.episodes} episodes; {ev.outcomes}")
    if args.json:
        record = {"policy": name, **ev.to_dict()}
        if map_files_of(args):
            record["map_files"] = list(map_files_of(args))
        atomic_write_text(args.json, json.dumps(record, indent=2) + "\n")
    if args.gif:
        bm = cases_of(sc, maps[:1])[0]
        world = build.world(sc, bm.map)
        sx, sy, gx, gy = (int(v) for v in bm.pairs[0])
        world.reset(episode_rng_of(bm, args.seed, sc.flood_type, 0), start=(sx, sy), goal=(gx, gy))
        policy = make()
        policy.reset(world)
        ep = run_episode(world, policy.act, record=True)
        save_episode(ep, gif=args.gif)
        print(f"wrote {args.gif} (map {bm.name}, pair 0: {ep.status.name} after {ep.ticks} ticks)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
