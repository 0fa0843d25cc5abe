"""``premise``: does Q-learning overestimate here, and does Double Q-learning fix it?

The report motivates Double Q-learning (van Hasselt 2010) by Q-learning's overestimation of
action values. This measures it on the report protocol (per cell, trained on the cell's ten
benchmark maps with the cell's searched settings, ``train``'s defaults; scored on their
standard pairs): for every start state of the pairs,

* the **learned value** of the start state: Q-learning ``max_a Q(s0, a)``; Double-Q the mean of
  its two estimators at the greedy action, ``(QA(s0, a*) + QB(s0, a*)) / 2`` with
  ``a* = argmax (QA + QB)`` (the back-off row the policy reads, as it acts);
* the **return** the greedy policy (no memory, no exploration) then obtains from that start,
  discounted with the learner's gamma, with the training rewards (success, failure, progress
  term): ``sum_t gamma^t r_t``.

``bias = value - return``: positive is overestimation. One CSV row per (cell, learner, seed).

    python -m segway_agent.cli.premise --out docs/insurance-transfer/premise.csv
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

import numpy as np

from hazard_sim import build, runs
from hazard_sim.clierrors import main as cli_main
from hazard_sim.fileio import atomic_write_text
from hazard_sim.generator import benchmark_map
from hazard_sim.scenario import Scenario
from hazard_sim.world import Status

from ..evaluation import episode_rng
from ..settings import DEFAULT_SETTINGS, apply_settings, load_settings
from ..training import TrainConfig, train

# the cells the report states a Double-Q success rate for (docs/reported-success-rates.csv)
REPORT_CELLS = ("32:sparse:A", "32:sparse:D", "32:sparse:E", "64:sparse:A", "64:sparse:C",
                "128:sparse:A", "128:sparse:B", "128:sparse:C")


def start_value(learner, key: bytes) -> float:
    """The learned value of ``key`` (module docstring)."""
    if learner.kind == "q":
        return float(max(learner.values(key)))
    ks = learner.level_keys(key)
    qa, qb = learner._row(0, ks), learner._row(1, ks)
    q = [a + b for a, b in zip(qa, qb)]
    a = int(np.argmax(q))
    return 0.5 * (qa[a] + qb[a])


def measure(cfg: TrainConfig, pairs: int) -> dict:
    """Train ``cfg`` and compare values with greedy returns on its maps' standard pairs."""
    res = train(cfg, progress=False)
    lr = res.learner
    sc = cfg.scenario
    gamma = lr.config.gamma
    values, returns, wins = [], [], []
    for i in cfg.maps:
        bm = benchmark_map(sc.size, sc.density, i)
        world = build.world(sc, bm.map)
        for j in range(pairs):
            sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
            world.reset(episode_rng(0, sc.size, sc.density, sc.flood_type, i, j),
                        start=(sx, sy), goal=(gx, gy))
            values.append(start_value(lr, world.key()))
            g, disc = 0.0, 1.0
            while not world.done:
                r = world.step(lr.act(world.key(), explore=False))[0]
                g += disc * r
                disc *= gamma
            returns.append(g)
            wins.append(world.status == Status.SUCCEEDED)
    va, ga = np.array(values), np.array(returns)
    return {"value": float(va.mean()), "return": float(ga.mean()),
            "bias": float((va - ga).mean()), "bias_sd": float((va - ga).std()),
            "greedy_success": float(np.mean(wins)), "episodes": len(va), "states": res.n_states}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="premise", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", nargs="+", default=list(REPORT_CELLS), help="SIZE:DENSITY:FLOOD")
    ap.add_argument("--learners", nargs="+", default=["double_q", "q"], choices=("double_q", "q"))
    runs.add_argument(ap, runs.SEEDS, "premise")
    runs.add_argument(ap, runs.ITERATIONS, "premise")
    runs.add_argument(ap, runs.PAIRS, "premise", help="standard pairs per map, 1-100")
    ap.add_argument("--out", type=Path)
    return ap


FIELDS = ["size", "density", "flood", "learner", "seed", "value", "return", "bias", "bias_sd",
          "greedy_success", "episodes", "states"]


def _main(args) -> int:
    groups = load_settings(DEFAULT_SETTINGS)
    rows = []
    for cell in args.cells:
        size, density, flood = cell.split(":")
        sc = Scenario(size=int(size), density=density, flood_type=flood)
        for learner in args.learners:
            for seed in args.seeds:
                cfg = apply_settings(TrainConfig(scenario=sc, iterations=args.iterations,
                                                 learner=learner, seed=seed), groups)
                row = {"size": int(size), "density": density, "flood": flood, "learner": learner,
                       "seed": seed, **measure(cfg, args.pairs)}
                rows.append(row)
                print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                               for k, v in row.items()), flush=True)
    if args.out:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
        atomic_write_text(args.out, buf.getvalue())
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli_main(build_parser(), argv, _main, lambda a: "interrupted: nothing written")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
