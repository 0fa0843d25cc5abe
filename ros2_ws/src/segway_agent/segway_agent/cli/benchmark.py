"""``benchmark``: the report's experiment over sizes x densities x flood types.

    ros2 run segway_agent benchmark --profile quick --workers 2 --out results/quick
    python -m segway_agent.cli.benchmark --profile full --out results/full

For every cell (size, density, flood) it trains Double-Q and Q-learning from scratch on the 10
benchmark maps (the historic success rate per epoch is the convergence curve), then evaluates
every method on the same standard pairs: the two learned greedy policies (partial observation
only), A* with the flood forecast (the full-observation ceiling), A* on the hazard it sees now
(``a*-now``), and random moves.

``--map-file a.map b.yaml`` replaces the benchmark maps by that map set (any format, see
docs/maps.md): one cell per flood, density column ``maps``, every method trained and scored on
those maps' standard pairs (drawn from each map's pools, seeded by its content).

Profiles: ``quick`` (200 iterations, 20 pairs per map: minutes on 2 cores) and ``full`` (the
report's 1000 iterations, all 100 pairs per map). ``--iterations`` / ``--pairs`` override.

Each task (one method on one cell) writes ``cells/<task>.json`` when done and training runs
checkpoint under ``runs/<task>-<signature>/``, so an interrupted benchmark resumes where it
stopped; a finished task is reused only if everything that determines it (sizes, pairs,
iterations, seed, hyperparameters) is the same. Outputs:
``results.csv`` / ``results.json`` (success rate, Wilson 95 % interval, per method and cell),
``curves.csv`` (historic success per epoch), ``results.md`` (the table next to the report's
numbers), ``convergence_<size>.png`` (the report's figures: sparse and dense side by side, one
curve per flood type, Double-Q) and ``benchmark.json`` (what was run, how long it took).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from hazard_sim import runs
from hazard_sim.clierrors import CliError, check_output_folder, error_message, int_range, out_path
from hazard_sim.clierrors import main as cli_main
from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.generator import BENCHMARK_SIZES
from hazard_sim.fileio import (atomic_write_bytes, atomic_write_text, folder_lock,
                               remove_stale_temporaries)
from hazard_sim.scenario import arg_type
from hazard_sim.schemas import SchemaError, read_json

from ..backends import BACKENDS, TaskFailed, make_backend
from ..evaluation import evaluate
from ..policies import ALIASES, DEFAULT_MEMORY, LearnedPolicy, make_policy
from ..schemas import MAP_SET, load_cell_cache
from ..settings import DEFAULT_SETTINGS, NONE as NO_SETTINGS, apply_settings, load_settings
from ..training import DEFAULT_LEARNER, TrainConfig, map_cases, train
from .options import (add_memory_argument, MAX_PAIRS, TRAINING_SKIP, add_kernel_argument, add_learner_arguments,
                      add_scenario_arguments, kernel_of, learner_config_of, map_files_of,
                      scenario_of, settings_cell)

PROFILES = {"quick": {"iterations": 200, "pairs": 20}, "full": {"iterations": 1000, "pairs": 100}}
LEARNED = {"double-q": "double_q", "q-learning": "q"}
BASELINES = ("a*", "a*-now", "random")
METHODS = tuple(LEARNED) + BASELINES
LEARNED_TITLE = {"double-q": "Double Q-learning", "q-learning": "Q-learning"}
DENSITY_ORDER = ("sparse", "dense")
FILES = MAP_SET  # the density column of the cells of a --map-file benchmark: the map set
ROW_ORDER = DENSITY_ORDER + (FILES,)
CHECKPOINT_SECONDS = 60.0  # a training task checkpoints at most this often (and at its end)


def task_id(size: int, density: str, flood: str, method: str, seed: int | None = None) -> str:
    """A task's file name: the cell, the method and (learned methods) the training seed."""
    return f"{size}-{density}-{flood}-{method.replace('*', 'star')}" + (
        "" if seed is None else f"-s{seed}")


def task_name(task: dict) -> str:
    return task_id(task["size"], task["density"], task["flood"], task["method"], task.get("seed"))


def task_signature(task: dict) -> str:
    """What determines a task's result; a finished task is reused only if it matches."""
    keep = {k: task.get(k) for k in ("size", "density", "flood", "method", "pairs", "train",
                                     "split", "eval_seed", "memory")}
    if "map_keys" in task:  # a map set's content digests: an edited map file is a new task
        keep["map_keys"] = task["map_keys"]
    if task["method"] not in LEARNED:  # baselines do not depend on how learners train
        keep["train"] = {k: v for k, v in task["train"].items()
                         if k not in ("iterations", "epoch", "learner", "learner_config", "seed")}
        keep.pop("memory")
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def run_task(task: dict) -> dict:
    """One method on one cell (a learned method: one training seed), in a worker: a process of
    the pool or a Ray worker; its training checkpoints go under ``task["runs"]`` on the worker's
    machine. Learned methods give two rows when ``memory`` > 0: the greedy policy
    (``double-q``) and the same tables with loop-breaking memory (``double-q+mem``)."""
    t0 = time.perf_counter()
    size, density, flood, method = task["size"], task["density"], task["flood"], task["method"]
    base: TrainConfig = TrainConfig.from_dict(task["train"])
    if base.map_files:  # the map set's cells: its own size and density, only the flood varies
        cfg = replace(base, scenario=base.scenario.with_(flood_type=flood))
    else:
        cfg = replace(base, scenario=base.scenario.with_(size=size, density=density, flood_type=flood))
    maps = map_cases(cfg) if cfg.map_files else cfg.maps
    split, eval_seed = task.get("split", "standard"), task.get("eval_seed", cfg.seed)
    row = {"size": size, "density": density, "flood": flood, "method": method, "split": split}
    curve, rows = [], []
    if method in LEARNED:
        cfg = replace(cfg, learner=LEARNED[method], seed=task.get("seed", cfg.seed))
        row["seed"] = cfg.seed
        run_dir = Path(task["runs"]) / f"{task_name(task)}-{task_signature(task)[:8]}"
        # checkpoint by the clock: a kernel run takes seconds, a Python one minutes
        # wait=False: the run's last checkpoint and qtable.npz compress beside the evaluation
        res = train(cfg, run_dir, checkpoint_every=0, checkpoint_seconds=CHECKPOINT_SECONDS,
                    progress=False, kernel=task.get("kernel"), wait=False)
        try:
            t_train = time.perf_counter() - t0
            curve = res.curve
            row["states"] = res.n_states
            row["final_epoch_success"] = res.final_epoch_success
            memories = [0] + ([task["memory"]] if task.get("memory") else [])
            for mem in memories:
                t1 = time.perf_counter()
                ev = evaluate(lambda: LearnedPolicy(res.learner, memory=mem), cfg.scenario,
                              maps=maps, pairs=task["pairs"], seed=eval_seed, split=split,
                              kernel=task.get("kernel"))
                r = dict(row, **ev.to_dict(), method=method + ("+mem" if mem else ""), memory=mem)
                r["seconds"] = t_train + time.perf_counter() - t1
                rows.append(r)
        finally:
            res.wait_for_writes()  # the task is done when its files are
    else:
        ev = evaluate(lambda: make_policy(method, seed=eval_seed), cfg.scenario, maps=maps,
                      pairs=task["pairs"], seed=eval_seed, split=split)
        rows.append(dict(row, **ev.to_dict(), seconds=time.perf_counter() - t0))
    # the driver writes it (cells/<task>.json) as it arrives: the same wherever the task ran
    return {"row": rows[0], "rows": rows, "curve": curve, "signature": task_signature(task)}


def build_tasks(args, train_cfg: TrainConfig, out: Path) -> list[dict]:
    """One task per cell and baseline, one per cell, learned method and training seed
    (``args.seeds``, default ``[args.seed]``). Episodes are always drawn with ``args.seed``, so
    every seed and method faces the same ones."""
    seeds = list(dict.fromkeys(getattr(args, "seeds", None) or [train_cfg.seed]))
    groups = getattr(args, "groups", None) or {}
    file_cell = None
    if train_cfg.map_files:  # one cell per flood: the map set of --map-file
        cases = map_cases(train_cfg)
        file_cell = settings_cell(groups, cases, quiet=getattr(args, "quiet_notes", False))
        cells = [(train_cfg.scenario.size, FILES, flood) for flood in args.floods]
    else:
        cells = parse_cells(getattr(args, "cells", None)) or [
            (size, density, flood) for size in args.sizes for density in args.densities
            for flood in args.floods]
    missing = sorted({(c[0], c[1]) for c in cells if c[1] != FILES} - set(groups)) if groups else []
    if missing and not getattr(args, "quiet_notes", False):
        print("note: no settings group for " + ", ".join(f"{s}x{s} {d}" for s, d in missing)
              + " maps; those cells use the global defaults", file=sys.stderr)
    tasks = []
    # biggest first, so the pool's last tasks are short ones
    for size, density, flood in sorted(cells, key=lambda c: -c[0]):
        cfg = apply_settings(train_cfg, groups if density != FILES or file_cell else {},
                             getattr(args, "explicit", frozenset()),
                             cell=file_cell if density == FILES else (size, density))
        for method in args.methods:
            common = {"size": size, "density": density, "flood": flood, "method": method,
                      "pairs": args.pairs, "train": cfg.to_dict(),
                      "split": getattr(args, "split", "standard"),
                      "eval_seed": train_cfg.seed,
                      "runs": str(out / "runs"), "cells": str(out / "cells"),
                      "kernel": kernel_of(args)}
            if density == FILES:
                common["map_keys"] = [list(c.key) for c in cases]
            if method in LEARNED:
                for seed in seeds:
                    tasks.append(dict(common, seed=seed,
                                      memory=getattr(args, "memory", 0)))
            else:
                tasks.append(common)
    return tasks


def parse_cells(specs) -> list[tuple[int, str, str]]:
    """``["32-sparse-A", ...]`` as cells; ``["report"]``: the cells whose success rate the
    report states (``docs/reported-success-rates.csv``, kind ``stated``)."""
    if not specs:
        return []
    cells = []
    for spec in specs:
        if spec == "report":
            rep = load_reported(default_reported())
            if not rep:
                raise ValueError("--cells report: docs/reported-success-rates.csv not found")
            cells += [c for c, (v, kind, _) in rep.items() if v is not None and kind == "stated"]
        else:
            cells.append(spec if isinstance(spec, tuple) else cell_spec(spec))
    return list(dict.fromkeys(cells))


def cell_spec(spec: str):
    """``SIZE-DENSITY-FLOOD`` -> ``(size, density, flood)``; ``report`` stays as it is."""
    if spec == "report":
        return spec
    parts = spec.split("-")
    if len(parts) != 3 or not parts[0].isdigit() or parts[1] not in DENSITY_ORDER \
            or parts[2] not in FLOOD_TYPES:
        raise argparse.ArgumentTypeError(
            f"expected SIZE-DENSITY-FLOOD such as 32-sparse-A, or report; got {spec!r}")
    return (int(parts[0]), parts[1], parts[2])


def _t975(df: int) -> float:
    """Student's t 97.5 % quantile (df >= 1), for a 95 % interval of a mean over seeds."""
    table = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
             9: 2.262, 10: 2.228, 15: 2.131, 20: 2.086, 30: 2.042}
    if df in table:
        return table[df]
    return next((table[k] for k in sorted(table) if k >= df), 1.96)


def aggregate(rows: list[dict]) -> list[dict]:
    """One row per cell and method: the mean success rate over training seeds and its 95 %
    interval across seeds (Student's t; with one seed, the Wilson interval of its episodes),
    the mean training-time (historic, final epoch) success, and the seeds."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["size"], r["density"], r["flood"], r["method"]), []).append(r)
    out = []
    for key, rs in groups.items():
        rs = sorted(rs, key=lambda r: r.get("seed", -1))
        rates = [r["success_rate"] for r in rs]
        n = len(rates)
        mean = sum(rates) / n
        if n > 1:
            sd = math.sqrt(sum((v - mean) ** 2 for v in rates) / (n - 1))
            h = _t975(n - 1) * sd / math.sqrt(n)
            lo, hi = max(0.0, mean - h), min(1.0, mean + h)
        else:
            sd, lo, hi = 0.0, rs[0]["ci95_low"], rs[0]["ci95_high"]
        hist = [r["final_epoch_success"] for r in rs if r.get("final_epoch_success") is not None]
        out.append({"size": key[0], "density": key[1], "flood": key[2], "method": key[3],
                    "split": rs[0].get("split", "standard"), "seeds": n,
                    "success_rate": mean, "ci95_low": lo, "ci95_high": hi, "seed_sd": sd,
                    "successes": sum(r["successes"] for r in rs),
                    "episodes": sum(r["episodes"] for r in rs),
                    "mean_ticks": _nanmean([r["mean_ticks"] for r in rs]),
                    "final_epoch_success": (sum(hist) / len(hist)) if hist else None,
                    # the same number under the name a reader needs: exploring and still learning
                    "training_time_success": (sum(hist) / len(hist)) if hist else None,
                    "states": (sum(r["states"] for r in rs if "states" in r) / n)
                    if "states" in rs[0] else None,
                    "seconds": sum(r["seconds"] for r in rs),
                    "per_seed": " ".join(f"{v:.3f}" for v in rates)})
    return out


def _nanmean(vals) -> float:
    good = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return sum(good) / len(good) if good else float("nan")


def load_reported(path: Path | None) -> dict:
    """The report's success rates: {(size, density, flood): (value or None, kind, text)}."""
    if path is None or not path.exists():
        return {}
    out = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            v = float(r["reported_success"]) if r["reported_success"] else None
            out[(int(r["size"]), r["density"], r["flood"])] = (v, r["kind"], r["report_says"])
    return out


def default_reported() -> Path | None:
    here = Path(__file__).resolve()
    for base in [Path.cwd(), *here.parents]:
        p = base / "docs" / "reported-success-rates.csv"
        if p.exists():
            return p
    return None


def _method_order(m: str) -> tuple:
    base = m.split("+")[0]
    return (METHODS.index(base) if base in METHODS else len(METHODS), m)


def _rows_of(results: list[dict]) -> list[dict]:
    return [r for res in results for r in res.get("rows", [res["row"]])]


def write_outputs(out: Path, results: list[dict], meta: dict, reported: dict) -> list[Path]:
    def order(r):
        return (r["size"], ROW_ORDER.index(r["density"]), r["flood"], _method_order(r["method"]),
                r.get("seed", -1))
    per_seed = sorted(_rows_of(results), key=order)
    rows = sorted(aggregate(per_seed), key=order)
    cols = ["size", "density", "flood", "method", "success_rate", "ci95_low", "ci95_high", "seeds",
            "seed_sd", "split", "successes", "episodes", "mean_ticks", "training_time_success",
            "final_epoch_success", "states", "per_seed"]
    # no timings in results.csv: the file is bit-identical on a rerun and on every backend
    # (task seconds are in results_by_seed.csv and results.json)
    written = [_write_csv(out / "results.csv", rows, cols)]
    seed_cols = ["size", "density", "flood", "method", "split", "seed", "memory", "success_rate",
                 "ci95_low", "ci95_high", "successes", "episodes", "mean_ticks",
                 "final_epoch_success", "states", "seconds"]
    written.append(_write_csv(out / "results_by_seed.csv", per_seed, seed_cols))
    buf = io.StringIO()
    cw = csv.writer(buf)
    cw.writerow(["size", "density", "flood", "method", "seed", "epoch", "iterations",
                 "success_rate"])
    for res in sorted(results, key=lambda res: order(res["row"])):  # not arrival order
        r = res["row"]
        for c in res["curve"]:
            cw.writerow([r["size"], r["density"], r["flood"], r["method"], r.get("seed", ""),
                         c["epoch"], c["iterations"], f"{c['success_rate']:.4f}"])
    written.append(atomic_write_text(out / "curves.csv", buf.getvalue()))
    written.append(atomic_write_text(out / "results.json",
                                     json.dumps({"meta": meta, "rows": rows, "per_seed": per_seed},
                                                indent=1) + "\n"))
    written.append(atomic_write_text(out / "results.md", markdown_table(rows, reported, meta)))
    written += plot_convergence(out, results)
    return written


def _write_csv(path: Path, rows: list[dict], cols: list[str]) -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.4g}" if isinstance(r.get(k), float) else
                        ("" if r.get(k) is None else r.get(k, ""))) for k in cols})
    return atomic_write_text(path, buf.getvalue())


def _pct(v) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.0f}"


def markdown_table(rows: list[dict], reported: dict, meta: dict) -> str:
    """Success rates [%]: mean over training seeds, with the 95 % interval across seeds in
    brackets when there are several."""
    by = {(r["size"], r["density"], r["flood"], r["method"]): r for r in rows}
    cells = sorted({(r["size"], r["density"], r["flood"]) for r in rows},
                   key=lambda c: (c[0], ROW_ORDER.index(c[1]), c[2]))
    methods = sorted({k[3] for k in by}, key=_method_order)
    seeds = meta.get("seeds") or [meta.get("seed", 0)]
    split = meta.get("split", "standard")
    maps = (f"the {len(meta['map_files'])} maps of --map-file ({', '.join(meta['map_names'])}), "
            f"density column '{FILES}'" if meta.get("map_files") else "10 maps per cell")
    lines = [f"Success rate [%] on the {split} pairs ({meta['pairs']} per map, {maps}; "
             f"learners trained {meta['iterations']} iterations, greedy, no learning; mean over "
             f"{len(seeds)} training seed(s) {', '.join(map(str, seeds))}"
             + (", 95 % interval across seeds in brackets" if len(seeds) > 1 else "")
             + "). `+mem`: the same tables with loop-breaking memory. Report: the Double-Q number "
             "the report states, or its relative remark.", "",
             "| size | density | flood | report | " + " | ".join(methods) + " |",
             "| --- | --- | --- | --- | " + " | ".join("---" for _ in methods) + " |"]
    for c in cells:
        rep = reported.get(c)
        if rep is None:
            rtxt = ""
        elif rep[0] is not None:
            rtxt = _pct(rep[0])
        else:
            rtxt = "(" + rep[2].replace("|", "/")[:60] + ")"
        vals = []
        for m in methods:
            r = by.get((*c, m))
            if r is None:
                vals.append("")
            elif r.get("seeds", 1) > 1:
                vals.append(f"{_pct(r['success_rate'])} ({_pct(r['ci95_low'])}-{_pct(r['ci95_high'])})")
            else:
                vals.append(_pct(r["success_rate"]))
        lines.append(f"| {c[0]} | {c[1]} | {c[2]} | {rtxt} | " + " | ".join(vals) + " |")
    hist = [r for r in rows if r.get("final_epoch_success") is not None and "+" not in r["method"]]
    if hist:
        lines += ["", "Training-time (historic) success [%] of the last epoch, exploring and still "
                  "learning on a reward that uses the distance the robot does not observe: not "
                  "the Insurance phase's rate.", "",
                  "| size | density | flood | "
                  + " | ".join(sorted({r["method"] for r in hist}, key=_method_order)) + " |"]
        hm = sorted({r["method"] for r in hist}, key=_method_order)
        lines.append("| --- | --- | --- | " + " | ".join("---" for _ in hm) + " |")
        for c in cells:
            vals = [_pct(by[(*c, m)]["final_epoch_success"]) if (*c, m) in by else "" for m in hm]
            lines.append(f"| {c[0]} | {c[1]} | {c[2]} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def plot_convergence(out: Path, results: list[dict], method: str = "double-q") -> list[Path]:
    """``convergence_<size>.png``: the historic success per epoch, mean over training seeds with
    a band from the lowest to the highest seed, one curve per flood type."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict = {}
    for res in results:
        r = res["row"]
        if r["method"] == method and res["curve"]:
            curves.setdefault((r["size"], r["density"], r["flood"]), []).append(res["curve"])
    written = []
    for size in sorted({k[0] for k in curves}):
        densities = [d for d in ROW_ORDER if any(k[:2] == (size, d) for k in curves)]
        fig, axes = plt.subplots(1, len(densities), figsize=(max(8.0, 5 * len(densities)), 3.6),
                                 dpi=100, sharey=True, squeeze=False)
        panels = list(axes[0])
        n_seeds = 1
        for ax, density in zip(panels, densities):
            for flood in FLOOD_TYPES:
                cs = curves.get((size, density, flood))
                if not cs:
                    continue
                n_seeds = max(n_seeds, len(cs))
                n_ep = min(len(c) for c in cs)
                ep = [cs[0][i]["epoch"] for i in range(n_ep)]
                vals = [[c[i]["success_rate"] for c in cs] for i in range(n_ep)]
                mean = [sum(v) / len(v) for v in vals]
                line, = ax.plot(ep, mean, marker="o", ms=3, label=f"{flood}: {FLOOD_TYPES[flood]}")
                if len(cs) > 1:
                    ax.fill_between(ep, [min(v) for v in vals], [max(v) for v in vals],
                                    color=line.get_color(), alpha=0.2, lw=0)
            ax.set_title(f"{size}x{size}, the --map-file maps" if density == FILES else
                         f"{size}x{size}, {'fewer' if density == 'sparse' else 'more'} obstacles ({density})")
            ax.set_xlabel("epoch (50 iterations over all maps)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        panels[0].set_ylabel("historic (training-time) success rate")
        from matplotlib.ticker import MaxNLocator
        for ax in panels:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        for ax in panels[::-1]:
            if ax.get_lines():
                ax.legend(loc="lower right", fontsize=8)
                break
        band = f"; mean of {n_seeds} seeds, band: lowest to highest" if n_seeds > 1 else ""
        fig.suptitle(f"{LEARNED_TITLE.get(method, method)} convergence, {size}x{size} maps{band}",
                     fontsize=10)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        plt.close(fig)
        written.append(atomic_write_bytes(out / f"convergence_{size}.png", buf.getvalue()))
    return written


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="benchmark", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", choices=sorted(PROFILES), default="quick")
    ap.add_argument("--sizes", type=arg_type("size"), nargs="+", default=list(BENCHMARK_SIZES),
                    help=f"map sides [cells] (default {' '.join(map(str, BENCHMARK_SIZES))})")
    ap.add_argument("--densities", nargs="+", choices=DENSITY_ORDER, default=list(DENSITY_ORDER))
    ap.add_argument("--floods", nargs="+", choices=list(FLOOD_TYPES), default=list(FLOOD_TYPES))
    ap.add_argument("--methods", nargs="+", choices=METHODS + tuple(ALIASES), default=list(METHODS),
                    help="methods to run (astar / astar-now are shell-safe names for a* / a*-now)")
    runs.add_argument(ap, runs.ITERATIONS, default=None,
                      help="training iterations (default: the profile's)")
    runs.add_argument(ap, runs.PAIRS, default=None,
                      help=f"pairs per map to evaluate, 1-{MAX_PAIRS} (default: the profile's)")
    runs.add_argument(ap, runs.SEED, help="seed of the evaluation episodes (and the training "
                                          "seed without --seeds)")
    runs.add_argument(ap, runs.SEEDS, default=None,
                      help="training seeds: every learned method trains once per seed; results "
                           "give the mean and a 95 % interval across seeds (default: --seed)")
    ap.add_argument("--split", choices=("standard", "validation"), default="standard",
                    help="evaluate on the standard pairs (final numbers) or on the validation "
                         "pairs (for every design and tuning decision)")
    ap.add_argument("--cells", nargs="+", metavar="CELL", type=cell_spec,
                    help="cells to run instead of sizes x densities x floods: SIZE-DENSITY-FLOOD "
                         "(32-sparse-A), or 'report' for the cells the report states a rate for")
    add_memory_argument(
        ap, help="also evaluate the learned tables with loop-breaking memory of this many "
                 f"steps (rows double-q+mem, q-learning+mem; 0 = greedy only; default "
                 f"{DEFAULT_MEMORY}, what the agent node deploys)")
    ap.add_argument("--workers", type=int_range(1, 256), default=os.cpu_count() or 1,
                    help="worker processes (default: all cores)")
    ap.add_argument("--settings", default=str(DEFAULT_SETTINGS), metavar="FILE|none",
                    help="learner settings and rewards per size and density, searched on "
                         "validation pairs (tune's best.json; default: the shipped "
                         "data/tuned-settings.json, every group); options given here win; "
                         "'none': the global defaults everywhere")
    ap.add_argument("--backend", choices=BACKENDS, default="process",
                    help="where tasks run: process (a local pool of --workers processes; the "
                         "default) or ray (a local Ray with --workers CPUs on 127.0.0.1, or the "
                         "cluster at --address; needs requirements-sweeps.txt)")
    ap.add_argument("--address", help="with --backend ray: join the Ray cluster at HOST:PORT")
    ap.add_argument("--out", type=out_path, default=Path("results"))
    ap.add_argument("--reported", type=Path, help="the report's numbers (default docs/reported-success-rates.csv)")
    ap.add_argument("--quiet", action="store_true")
    add_kernel_argument(ap)
    # every scenario setting but the three the benchmark sweeps over
    add_scenario_arguments(ap, skip=TRAINING_SKIP + ("size", "density", "flood_type"))
    add_learner_arguments(ap, DEFAULT_LEARNER)
    return ap


def settings_label(settings, out: Path) -> str:
    """``--settings`` as ``benchmark.json`` records it, with no path of the machine that ran it:
    ``none``; the shipped file as ``segway_agent/data/tuned-settings.json``; any other file
    relative to the results folder ``out``."""
    if str(settings) == NO_SETTINGS:
        return NO_SETTINGS
    path = Path(settings).resolve()
    if path == DEFAULT_SETTINGS.resolve():
        return "segway_agent/data/tuned-settings.json"
    return Path(os.path.relpath(path, Path(out).resolve())).as_posix()


def _cell_file(out: Path, t: dict) -> Path:
    return out / "cells" / f"{task_name(t)}.json"


def _row_methods(t: dict) -> list[str]:
    """The methods of a task's result rows, in order (see :func:`run_task`)."""
    mem = t["method"] in LEARNED and t.get("memory")
    return [t["method"]] + ([t["method"] + "+mem"] if mem else [])


def _finished_on_disk(out: Path, tasks: list[dict], strict: bool = True) -> list[dict]:
    """The results of ``tasks`` already in ``out/cells`` (same signature), read from disk and
    validated (:class:`segway_agent.schemas.CellCache`, its rows against the task). A cache
    of another configuration (signature) is run again; one that is not a valid cache is
    refused (``strict``; a ``SchemaError`` naming the file and the field) or skipped."""
    done = []
    for t in tasks:
        f = _cell_file(out, t)
        if not f.exists():
            continue
        try:
            prev = read_json(f, "benchmark cell cache", allow_nan=True)
            if isinstance(prev, dict) and prev.get("signature") == task_signature(t):
                done.append(load_cell_cache(prev, str(f), (t["size"], t["density"], t["flood"]),
                                            _row_methods(t)))
        except SchemaError as exc:
            if strict:
                raise SchemaError(f"{exc}; remove the file to run the task again") from None
    return done


def _run(todo: list[dict], args, out: Path, finished) -> None:
    """Run ``todo`` on the chosen backend; each result is written to ``cells/`` here, on the
    driver, as it arrives (atomically), then handed to ``finished``. Any exception (Ctrl-C,
    SIGTERM, a failed task) stops the workers promptly (see :mod:`segway_agent.backends`)."""
    workers = max(1, min(args.workers, len(todo))) if args.backend == "process" else args.workers
    try:
        with make_backend(args.backend, workers, args.address) as be:
            for i, res in be.imap(run_task, todo):
                atomic_write_text(_cell_file(out, todo[i]), json.dumps(res, indent=1) + "\n")
                finished(res)
    except TaskFailed as exc:
        t = todo[exc.index]
        msg = error_message(exc.error)
        if msg is None:
            raise exc.error from None
        raise CliError(f"task {task_name(t)}: "
                       f"{msg}") from None


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 a bad argument, file or OS error or a failed task (one line),
    130 on Ctrl-C (143 on SIGTERM). Interrupted or failed, it stops within seconds and every
    finished task stays in ``cells/`` (the same command resumes)."""
    state: dict = {}

    def interrupted(args) -> str:
        tasks = state.get("tasks")
        if tasks is None:
            return "interrupted before any task started"
        kept = len(_finished_on_disk(args.out, tasks, strict=False))
        return (f"interrupted: {kept} of {len(tasks)} tasks are finished and kept in "
                f"{args.out / 'cells'} (training in progress keeps its last checkpoint in "
                f"{args.out / 'runs'}); re-run the same command to resume")

    def failed_note(args, msg: str) -> str:
        tasks = state.get("tasks")
        if tasks is None:
            return msg
        kept = len(_finished_on_disk(args.out, tasks, strict=False))
        return f"{msg} ({kept} of {len(tasks)} tasks finished and kept; the same command resumes)"

    def body(args) -> int:
        try:
            check_output_folder(args.out, "--out")
            with folder_lock(args.out, "benchmark"):  # the only writer of --out
                return _main(args, state)
        except CliError as exc:
            raise CliError(failed_note(args, str(exc))) from None

    return cli_main(build_parser(), argv, body, interrupted)


def _main(args, state: dict) -> int:
    args.methods = list(dict.fromkeys(ALIASES.get(m, m) for m in args.methods))
    prof = PROFILES[args.profile]
    args.iterations = args.iterations if args.iterations is not None else prof["iterations"]
    args.pairs = args.pairs if args.pairs is not None else prof["pairs"]
    base = TrainConfig(scenario=scenario_of(args), iterations=args.iterations,
                       learner_config=learner_config_of(args, DEFAULT_LEARNER), seed=args.seed,
                       map_files=map_files_of(args))
    map_names: list[str] = []
    given = sorted({"sizes", "densities", "cells"} & set(getattr(args, "explicit", ())))
    if base.map_files and given:
        raise CliError(f"--{given[0]} chooses benchmark cells; with --map-file the cells are the "
                       f"map set's, one per flood (drop one of the two)")
    if base.map_files:  # read now: a bad file is refused before any work
        cases = map_cases(base)
        map_names = [c.name for c in cases]
        base = replace(base, scenario=base.scenario.with_(
            size=max(c.size for c in cases), density=cases[0].density))
    for size in args.sizes:  # every cell's configuration is valid before a worker starts
        for flood in args.floods:
            base.scenario.with_(size=size, flood_type=flood)
    out = args.out
    check_output_folder(out, "--out")
    if args.reported is not None and not args.reported.exists():
        raise CliError(f"--reported {args.reported}: no such file")
    reported_file = args.reported or default_reported()
    try:  # read now: a bad file is refused before the work, not after it
        reported = load_reported(reported_file)
    except (KeyError, ValueError, TypeError) as exc:
        raise CliError(f"{reported_file}: not a report success-rate table (size, density, "
                       f"flood, reported_success, kind, report_says): {exc!r}") from None
    (out / "cells").mkdir(parents=True, exist_ok=True)
    for folder in (out, out / "cells"):
        remove_stale_temporaries(folder)
    try:
        args.groups = load_settings(args.settings)
    except ValueError as exc:
        raise CliError(f"--settings {exc}") from None
    tasks = build_tasks(args, base, out)
    done, todo = [], []
    for t in tasks:
        prev = _finished_on_disk(out, [t])
        (done.extend(prev) if prev else todo.append(t))
    state["tasks"] = tasks
    print(f"benchmark: {len(tasks)} tasks ({len(done)} already done), profile {args.profile}: "
          f"{args.iterations} iterations, {args.pairs} pairs per map, {args.workers} workers -> {out}",
          flush=True)
    t0 = time.perf_counter()
    if todo and kernel_of(args) is not False and any(t["method"] in LEARNED for t in todo):
        from ..kernel import available, warm_up
        if available():  # compile (or load) once here, not in every worker at once
            w = warm_up()
            how = "loaded from the disk cache" if w["cached"] else "compiled (cached on disk)"
            print(f"kernel: {how} in {w['seconds']:.1f} s", flush=True)
    results = list(done)
    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), initial=len(done), unit="task", dynamic_ncols=True)

    def finished(res: dict) -> None:
        results.append(res)
        if bar is not None:
            r = res["row"]
            bar.set_postfix_str(f"{task_id(r['size'], r['density'], r['flood'], r['method'], r.get('seed'))} "
                                f"{r['success_rate']:.0%}")
            bar.update(1)

    try:
        if todo:
            _run(todo, args, out, finished)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    meta = {"profile": args.profile, "iterations": args.iterations, "pairs": args.pairs,
            "workers": args.workers, "seed": args.seed, "wall_seconds": wall,
            "seeds": args.seeds or [args.seed], "split": args.split, "memory": args.memory,
            "settings": settings_label(args.settings, out),
            **({"map_files": list(base.map_files), "map_names": map_names} if base.map_files else {}),
            "task_seconds": sum(r["row"]["seconds"] for r in results),
            "train": base.to_dict()}
    atomic_write_text(out / "benchmark.json", json.dumps(meta, indent=1) + "\n")
    for p in write_outputs(out, results, meta, reported):
        print(f"wrote {p}")
    print(f"done in {wall:.0f} s wall ({meta['task_seconds']:.0f} s of work on {args.workers} workers)")
    print((out / "results.md").read_text())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
