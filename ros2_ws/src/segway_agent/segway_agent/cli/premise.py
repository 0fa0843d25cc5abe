"""``premise``: does Q-learning overestimate here, and does Double Q-learning fix it?

The report motivates Double Q-learning (van Hasselt 2010) by Q-learning's overestimation of
action values. This measures it on the report protocol (per cell, trained on the cell's ten
benchmark maps with the cell's searched settings; scored on their standard pairs): for every
start state of the pairs,

* the **learned value** of the start state: Q-learning ``max_a Q(s0, a)``; Double-Q the mean of
  its two estimators at the greedy action, ``(QA(s0, a*) + QB(s0, a*)) / 2`` with
  ``a* = argmax (QA + QB)`` (the back-off row the policy reads, as it acts);
* the **return** the greedy policy (no memory, no exploration) then obtains from that start,
  discounted with the learner's gamma, with the training rewards (success, failure, progress
  term): ``sum_t gamma^t r_t``.

``bias = value - return``: positive is overestimation. One CSV row per (cell, learner, seed).

Settings (``--tuning``): ``own`` (default) trains each learner with the groups searched for it,
Double-Q with ``data/tuned-settings.json`` (``train``'s defaults), Q-learning with
``data/tuned-settings-q.json`` (``tune --learner q``, the same budget); ``double_q`` trains both
with the Double-Q groups (the first comparison, ``premise.csv``). Each learner's return is
discounted with its own gamma and counts its own rewards, so value and return compare within a
row; greedy success compares across learners. ``--table CSV`` prints the per-cell means of a
written CSV and a two-proportion test of greedy success (Double-Q against Q-learning).

    python -m segway_agent.cli.premise --out docs/insurance-transfer/premise-own-tuning.csv
    python -m segway_agent.cli.premise --tuning double_q --out docs/insurance-transfer/premise.csv
    python -m segway_agent.cli.premise --table docs/insurance-transfer/premise-own-tuning.csv
"""

from __future__ import annotations

import argparse
import csv
import io
import math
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
from ..settings import DEFAULT_SETTINGS, Q_SETTINGS, apply_settings, load_settings
from ..training import TrainConfig, train

# the cells the report states a Double-Q success rate for (docs/reported-success-rates.csv)
REPORT_CELLS = ("32:sparse:A", "32:sparse:D", "32:sparse:E", "64:sparse:A", "64:sparse:C",
                "128:sparse:A", "128:sparse:B", "128:sparse:C")

# --tuning: the settings file each learner trains with
TUNINGS = {"own": {"double_q": DEFAULT_SETTINGS, "q": Q_SETTINGS},
           "double_q": {"double_q": DEFAULT_SETTINGS, "q": DEFAULT_SETTINGS}}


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
    ap.add_argument("--tuning", choices=sorted(TUNINGS), default="own",
                    help="own (default): each learner with the settings searched for it; "
                         "double_q: both with Double-Q's (the first comparison)")
    ap.add_argument("--learners", nargs="+", default=["double_q", "q"], choices=("double_q", "q"))
    runs.add_argument(ap, runs.SEEDS, "premise")
    runs.add_argument(ap, runs.ITERATIONS, "premise")
    runs.add_argument(ap, runs.PAIRS, "premise", help="standard pairs per map, 1-100")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--table", type=Path, metavar="CSV",
                    help="print the per-cell table of a CSV this tool wrote, and exit")
    return ap


FIELDS = ["size", "density", "flood", "learner", "seed", "value", "return", "bias", "bias_sd",
          "greedy_success", "episodes", "states"]


def two_proportion_p(wins_a: int, n_a: int, wins_b: int, n_b: int) -> float:
    """Two-sided p-value of the pooled two-proportion z-test of ``wins_a / n_a`` against
    ``wins_b / n_b`` (1.0 when both are all wins or all losses)."""
    pooled = (wins_a + wins_b) / (n_a + n_b)
    se = math.sqrt(pooled * (1 - pooled) * (1 / n_a + 1 / n_b))
    if se == 0:
        return 1.0
    z = (wins_a / n_a - wins_b / n_b) / se
    return math.erfc(abs(z) / math.sqrt(2))


def table(rows: list[dict]) -> str:
    """Markdown: per cell, each learner's value, greedy return, bias (means over seeds) and
    greedy success (pooled, with the seeds' range), and the two-sided p of the two-proportion
    test of greedy success, Double-Q against Q-learning, on the pooled episodes."""
    cells: dict = {}
    for r in rows:
        cells.setdefault((int(r["size"]), r["density"], r["flood"]), {}).setdefault(
            r["learner"], []).append(r)
    out = ["| cell | DQ value | DQ return | DQ bias | Q value | Q return | Q bias "
           "| greedy success DQ / Q % (seed range) | p |", "|" + " --- |" * 9]
    for (size, density, flood), by in cells.items():
        cols, wins = [], {}
        for learner in ("double_q", "q"):
            rs = by.get(learner, [])
            if not rs:
                cols += ["", "", ""]
                continue
            cols += [f"{np.mean([float(r[k]) for r in rs]):+.2f}" if k == "bias"
                     else f"{np.mean([float(r[k]) for r in rs]):.2f}"
                     for k in ("value", "return", "bias")]
            n = sum(int(r["episodes"]) for r in rs)
            w = sum(round(float(r["greedy_success"]) * int(r["episodes"])) for r in rs)
            rates = [100 * float(r["greedy_success"]) for r in rs]
            wins[learner] = (w, n, f"{100 * w / n:.1f} ({min(rates):.1f}-{max(rates):.1f})")
        success = " / ".join(wins[k][2] for k in ("double_q", "q") if k in wins)
        p = (f"{two_proportion_p(*wins['double_q'][:2], *wins['q'][:2]):.2g}"
             if len(wins) == 2 else "")
        out.append(f"| {size} {density} {flood} | " + " | ".join(cols) + f" | {success} | {p} |")
    return "\n".join(out)


def _groups(tuning: str, cells: list[str], learners: list[str]) -> dict:
    """``{learner: settings groups}`` for ``tuning``; a cell a learner's file has no group for
    is a ``ValueError``."""
    out = {}
    for learner in learners:
        path = TUNINGS[tuning][learner]
        groups = load_settings(path)
        for cell in cells:
            size, density, _ = cell.split(":")
            if (int(size), density) not in groups:
                raise ValueError(f"--tuning {tuning}: {path.name} has no {size} {density} group "
                                 f"for {learner}")
        out[learner] = groups
    return out


def _main(args) -> int:
    if args.table:
        with open(args.table, newline="") as fh:
            print(table(list(csv.DictReader(fh))))
        return 0
    try:
        groups = _groups(args.tuning, args.cells, args.learners)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = []
    for cell in args.cells:
        size, density, flood = cell.split(":")
        sc = Scenario(size=int(size), density=density, flood_type=flood)
        for learner in args.learners:
            for seed in args.seeds:
                cfg = apply_settings(TrainConfig(scenario=sc, iterations=args.iterations,
                                                 learner=learner, seed=seed), groups[learner])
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
