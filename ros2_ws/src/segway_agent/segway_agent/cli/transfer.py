r"""``transfer``: train the one Insurance policy on generated training maps, score policies on
generated maps they never saw (see :mod:`segway_agent.transfer` for the protocol).

    python -m segway_agent.cli.transfer train --out runs/insurance-s0 --seed 0
    python -m segway_agent.cli.transfer score --qtable runs/insurance-s*/qtable.npz \\
        --split validation --out runs/validation.csv
    python -m segway_agent.cli.transfer score --qtable ... --split test --baselines --out test.csv

``train`` writes ``qtable.npz`` (the deployed table: only the ``--deploy-levels`` back-off
levels), ``full_qtable.npz`` with ``--keep-full`` (every level), ``config.json`` and
``curve.csv`` (training success per block). ``score`` plays every ``--qtable`` (with the
deployed ``--memory``) and, with ``--baselines``, A* and A*-now on the same episodes, on
``--maps`` maps of the split per cell, and writes one CSV row per (cell, method, table).
Validation maps choose the design; test maps are for the final numbers only.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from functools import partial
from pathlib import Path
from typing import Callable

from hazard_sim import build
from hazard_sim import runs, scenario
from hazard_sim.clierrors import CliError, int_range
from hazard_sim.clierrors import main as cli_main
from hazard_sim.fileio import atomic_write_text
from hazard_sim.generator import STYLES, map_set_map
from hazard_sim.scenario import Scenario
from hazard_sim.sensors import HOME_LEVELS

from ..policies import DEFAULT_MEMORY, AStarPolicy, Policy, deployed_policy, deploys_shield
from ..qtable import load_learner, observation_meta, save_learner
from ..training import table_scenario
from ..transfer import (FLOODS, INSURANCE_QTABLE, TransferConfig, deployable, evaluate_maps,
                        train_transfer)
from .options import add_learner_arguments, add_memory_argument, learner_config_of

SIZES = (32, 64, 128, 256)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="transfer", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = TransferConfig()
    t = sub.add_parser("train", help="train the transfer policy on generated training maps")
    t.add_argument("--out", type=Path, required=True, help="output folder")
    runs.add_argument(t, runs.SEED)
    t.add_argument("--learner", choices=("double_q", "q"), default=d.learner)
    t.add_argument("--deploy-levels", type=int_range(0, 3), nargs="+", default=list(d.deploy_levels),
                   help="back-off levels the deployed table keeps (0 = the exact key)")
    t.add_argument("--sizes", type=int, nargs="+", default=list(d.sizes), choices=SIZES)
    t.add_argument("--densities", nargs="+", default=list(d.densities), choices=("sparse", "dense"))
    t.add_argument("--styles", nargs="+", default=list(d.styles), choices=STYLES)
    t.add_argument("--floods", nargs="+", default=list(d.floods), choices=FLOODS)
    t.add_argument("--blocks", type=int_range(1, 100_000), default=d.blocks)
    t.add_argument("--maps-per-block", type=int_range(1, 1000), default=d.maps_per_block)
    runs.add_argument(t, runs.ITERATIONS, "transfer", help="episodes per map and flood in its block")
    t.add_argument("--shield", action=argparse.BooleanOptionalAction, default=d.shield,
                   help="the table is deployed with the safety shield (never a move the window "
                        f"shows blocked or wet; policies.LearnedPolicy; default {d.shield})")
    t.add_argument("--keep-full", action="store_true", help="also save every level's tables")
    add_learner_arguments(t, d.learner_config)
    # the sensors (--home: the map prior, --window ...) and rewards; size, density and flood
    # come from each block
    scenario.add_arguments(t, groups=("sensors", "rewards"), defaults={
        n: getattr(d.scenario, n) for n in scenario.names("sensors") + scenario.names("rewards")})
    s = sub.add_parser("score", help="score Q-tables (and baselines) on generated maps")
    s.add_argument("--qtable", type=Path, nargs="*", default=None,
                   help="Q-table files to score (default: the shipped Insurance table, unless "
                        "--baselines alone asks for the baselines only; --qtable with no file: "
                        "none)")
    s.add_argument("--baselines", action="store_true", help="also A* and A*-now")
    s.add_argument("--split", choices=("validation", "test"), default="validation")
    s.add_argument("--style", choices=STYLES, default="blocks")
    s.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128], choices=SIZES)
    s.add_argument("--densities", nargs="+", default=["sparse", "dense"], choices=("sparse", "dense"))
    s.add_argument("--floods", nargs="+", default=list(FLOODS), choices=FLOODS)
    runs.add_argument(s, runs.MAPS, help="map indices of the split, per cell (as evaluate "
                      "--map-set unseen reads them)")
    runs.add_argument(s, runs.PAIRS, "transfer")
    add_memory_argument(s, help="the policy's loop-breaking memory [steps] (default "
                                f"{DEFAULT_MEMORY}, what the agent node deploys)")
    runs.add_argument(s, runs.SEED, help="seed of the episodes' flood draws")
    s.add_argument("--out", type=Path, help="write the rows as CSV here")
    m = sub.add_parser("table", help="the results table: report protocol beside the shipped "
                                     "policy on unseen maps, with A* and A*-now")
    m.add_argument("--scores", type=Path, nargs="+", required=True,
                   help="score CSVs (one per training seed) of the test split, baselines in one")
    m.add_argument("--benchmark", type=Path, default=Path("docs/benchmark-full/results.csv"),
                   help="the report protocol's committed results (benchmark results.csv)")
    m.add_argument("--out", type=Path, required=True, help="markdown table; a .csv beside it")
    return ap


def _table(args) -> int:
    import statistics

    def key(r):
        return (int(r["size"]), r["density"], r["flood"])

    learned: dict = {}
    base: dict = {}
    for p in args.scores:
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                if r["method"].startswith("insurance"):
                    learned.setdefault(key(r), []).append(float(r["success_rate"]))
                else:
                    base[(key(r), r["method"])] = float(r["success_rate"])
    report = {}
    with open(args.benchmark, newline="") as f:
        for r in csv.DictReader(f):
            if r["method"] == "double-q+mem" and r.get("split", "standard") == "standard":
                report[key(r)] = float(r["success_rate"])
    rows = []
    for k in sorted(learned, key=lambda k: (k[1] != "sparse", k[0], k[2])):
        v = learned[k]
        rows.append({"size": k[0], "density": k[1], "flood": k[2],
                     "report_protocol_own_maps": report.get(k),
                     "insurance_unseen_mean": statistics.mean(v),
                     "insurance_unseen_min": min(v), "insurance_unseen_max": max(v),
                     "seeds": len(v), "astar_unseen": base.get((k, "a*")),
                     "astar_now_unseen": base.get((k, "a*-now"))})

    def pct(x):
        return "" if x is None else f"{100 * x:.0f}"
    lines = ["| size | density | flood | report protocol, own maps (double-q+mem) | "
             "shipped policy, unseen maps (+mem, seed range) | a* unseen | a*-now unseen |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['size']} | {r['density']} | {r['flood']} | "
                     f"{pct(r['report_protocol_own_maps'])} | {pct(r['insurance_unseen_mean'])} "
                     f"({pct(r['insurance_unseen_min'])}-{pct(r['insurance_unseen_max'])}) | "
                     f"{pct(r['astar_unseen'])} | {pct(r['astar_now_unseen'])} |")
    atomic_write_text(args.out, "\n".join(lines) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(args.out.with_suffix(".csv"), buf.getvalue())
    print("\n".join(lines))
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli_main(build_parser(), argv, _main, lambda a: "interrupted: nothing written")


def _train(args) -> int:
    d = TransferConfig()
    if args.backoff in HOME_LEVELS and not args.home:
        raise CliError(f"--backoff {args.backoff} reads the map prior: add --home true")
    lc = learner_config_of(args, d.learner_config)
    from ..kernel import LEARNER_SETTINGS as KERNEL_RUNS, settings_of
    for name, value in settings_of(lc).items():
        allowed = KERNEL_RUNS.get(name)
        if allowed is not None and value not in allowed:
            raise CliError(f"transfer train runs on the compiled kernel, which runs {name} "
                           f"{' or '.join(map(repr, allowed))} only, got {value!r}")
    cfg = TransferConfig(sizes=tuple(args.sizes), densities=tuple(args.densities),
                         styles=tuple(args.styles), floods=tuple(args.floods), blocks=args.blocks,
                         maps_per_block=args.maps_per_block, iterations=args.iterations,
                         learner=args.learner, learner_config=lc,
                         scenario=scenario.from_args(args, d.scenario),
                         deploy_levels=tuple(args.deploy_levels), shield=args.shield,
                         seed=args.seed)
    res = train_transfer(cfg, progress=True)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    record = {"config": {"scenario": cfg.scenario.to_dict(), "transfer": cfg.to_dict()},
              "deploy": {"shield": cfg.shield},
              "summary": {"episodes": res.episodes, "maps": res.map_count, "seconds": round(res.seconds, 1),
                          "training_success": res.successes / res.episodes,
                          "states_per_level": res.learner.states_per_level()}}
    obs = observation_meta(build.sensor_config(cfg.scenario))
    save_learner(deployable(res.learner, cfg.deploy_levels), out / "qtable.npz", obs, record)
    if args.keep_full:
        save_learner(res.learner, out / "full_qtable.npz", obs, record)
    atomic_write_text(out / "config.json", json.dumps(record, indent=2) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(res.curve[0]))
    w.writeheader()
    w.writerows(res.curve)
    atomic_write_text(out / "curve.csv", buf.getvalue())
    print(f"wrote {out}: {res.episodes} episodes on {res.map_count} training maps in {res.seconds:.0f} s")
    return 0


FIELDS = ["split", "style", "size", "density", "flood", "method", "table", "success_rate",
          "successes", "episodes", "maps", "pairs"]


def _score(args) -> int:
    qtables = args.qtable
    if qtables is None:  # a bare `score` scores the shipped policy, not nothing
        qtables = [] if args.baselines else [INSURANCE_QTABLE]
    tables = []
    for p in qtables:
        lr, meta = load_learner(p)
        tables.append((str(p), lr, table_scenario(meta), meta))
    rows = []
    for size in args.sizes:
        for density in args.densities:
            maps = [map_set_map(args.split, size, density, i, args.style) for i in args.maps]
            for flood in args.floods:
                methods: list[tuple[str, str, Scenario, Callable[[], Policy]]] = []
                for name, lr, sc, meta in tables:
                    label = ("insurance" + (f"+mem{args.memory}" if args.memory else "")
                             + ("+shield" if deploys_shield(meta) else ""))
                    methods.append((label, name, sc, partial(deployed_policy, lr, meta,
                                                             args.memory)))
                if args.baselines:
                    base = tables[0][2] if tables else TransferConfig().scenario
                    methods.append(("a*", "", base, lambda: AStarPolicy(forecast=True)))
                    methods.append(("a*-now", "", base, lambda: AStarPolicy(forecast=False)))
                for method, name, cell_sc, make in methods:
                    cell = cell_sc.with_(size=size, density=density, flood_type=flood)
                    ev = evaluate_maps(make, cell, maps, pairs=args.pairs, seed=args.seed)
                    row = {"split": args.split, "style": args.style, "size": size,
                           "density": density, "flood": flood, "method": method, "table": name,
                           "success_rate": round(ev.rate, 4), "successes": ev.successes,
                           "episodes": ev.episodes, "maps": len(maps), "pairs": args.pairs}
                    rows.append(row)
                    print(f"{size} {density} {flood} {method} {name}: {ev.rate:.3f}", flush=True)
    if args.out:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
        atomic_write_text(args.out, buf.getvalue())
    return 0


def _main(args) -> int:
    return {"train": _train, "score": _score, "table": _table}[args.cmd](args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
