"""``benchmark``: the report's experiment over sizes x densities x flood types.

    ros2 run segway_agent benchmark --profile quick --workers 2 --out results/quick
    python -m segway_agent.cli.benchmark --profile full --out results/full

For every cell (size, density, flood) it trains Double-Q and Q-learning from scratch on the 10
benchmark maps (the historic success rate per epoch is the convergence curve), then evaluates
every method on the same standard pairs: the two learned greedy policies (partial observation
only), A* with the flood forecast (the full-observation ceiling), A* on the hazard it sees now
(``a*-now``), and random moves.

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

from hazard_sim.clierrors import (SEED, CliError, check_output_folder, error_message, int_range)
from hazard_sim.clierrors import main as cli_main
from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.generator import BENCHMARK_SIZES
from hazard_sim.fileio import atomic_write_bytes, atomic_write_text, remove_stale_temporaries
from hazard_sim.scenario import arg_type

from ..backends import BACKENDS, TaskFailed, make_backend
from ..evaluation import evaluate
from ..policies import ALIASES, LearnedPolicy, make_policy
from ..training import DEFAULT_LEARNER, TrainConfig, train
from .options import (MAX_PAIRS, TRAINING_SKIP, add_learner_arguments, add_scenario_arguments,
                      learner_config_of, scenario_of)

PROFILES = {"quick": {"iterations": 200, "pairs": 20}, "full": {"iterations": 1000, "pairs": 100}}
LEARNED = {"double-q": "double_q", "q-learning": "q"}
BASELINES = ("a*", "a*-now", "random")
METHODS = tuple(LEARNED) + BASELINES
DENSITY_ORDER = ("sparse", "dense")


def task_id(size: int, density: str, flood: str, method: str) -> str:
    return f"{size}-{density}-{flood}-{method.replace('*', 'star')}"


def task_signature(task: dict) -> str:
    """What determines a task's result; a finished task is reused only if it matches."""
    keep = {k: task[k] for k in ("size", "density", "flood", "method", "pairs", "train")}
    if task["method"] not in LEARNED:  # baselines do not depend on how learners train
        keep["train"] = {k: v for k, v in task["train"].items()
                         if k not in ("iterations", "epoch", "learner", "learner_config")}
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def run_task(task: dict) -> dict:
    """One method on one cell (runs in a worker: a process of the pool or a Ray worker).
    Its training checkpoints go under ``task["runs"]`` on the worker's machine."""
    t0 = time.perf_counter()
    size, density, flood, method = task["size"], task["density"], task["flood"], task["method"]
    base: TrainConfig = TrainConfig.from_dict(task["train"])
    cfg = replace(base, scenario=base.scenario.with_(size=size, density=density, flood_type=flood))
    row = {"size": size, "density": density, "flood": flood, "method": method}
    curve = []
    if method in LEARNED:
        cfg = replace(cfg, learner=LEARNED[method])
        run_dir = Path(task["runs"]) / f"{task_id(size, density, flood, method)}-{task_signature(task)[:8]}"
        res = train(cfg, run_dir,
                    checkpoint_every=max(1, cfg.iterations // 10), progress=False)
        curve = res.curve
        ev = evaluate(lambda: LearnedPolicy(res.learner), cfg.scenario, maps=cfg.maps,
                      pairs=task["pairs"], seed=cfg.seed)
        row["states"] = res.learner.n_states
        row["final_epoch_success"] = res.final_epoch_success
    else:
        ev = evaluate(lambda: make_policy(method, seed=cfg.seed), cfg.scenario, maps=cfg.maps,
                      pairs=task["pairs"], seed=cfg.seed)
    row.update(ev.to_dict())
    row["seconds"] = time.perf_counter() - t0
    # the driver writes it (cells/<task>.json) as it arrives: the same wherever the task ran
    return {"row": row, "curve": curve, "signature": task_signature(task)}


def build_tasks(args, train_cfg: TrainConfig, out: Path) -> list[dict]:
    tasks = []
    # biggest first, so the pool's last tasks are short ones
    for size in sorted(args.sizes, reverse=True):
        for density in args.densities:
            for flood in args.floods:
                for method in args.methods:
                    tasks.append({"size": size, "density": density, "flood": flood,
                                  "method": method, "pairs": args.pairs,
                                  "train": train_cfg.to_dict(), "runs": str(out / "runs"),
                                  "cells": str(out / "cells")})
    return tasks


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


def write_outputs(out: Path, results: list[dict], meta: dict, reported: dict) -> list[Path]:
    rows = sorted((r["row"] for r in results),
                  key=lambda r: (r["size"], DENSITY_ORDER.index(r["density"]), r["flood"],
                                 METHODS.index(r["method"])))
    cols = ["size", "density", "flood", "method", "success_rate", "ci95_low", "ci95_high",
            "successes", "episodes", "mean_ticks", "final_epoch_success", "states"]
    # no timings in results.csv: the file is bit-identical on a rerun and on every backend
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.4g}" if isinstance(r.get(k), float) else r.get(k, "")) for k in cols})
    written = [atomic_write_text(out / "results.csv", buf.getvalue())]
    buf = io.StringIO()
    cw = csv.writer(buf)
    cw.writerow(["size", "density", "flood", "method", "epoch", "iterations", "success_rate"])
    for res in results:
        r = res["row"]
        for c in res["curve"]:
            cw.writerow([r["size"], r["density"], r["flood"], r["method"], c["epoch"],
                         c["iterations"], f"{c['success_rate']:.4f}"])
    written.append(atomic_write_text(out / "curves.csv", buf.getvalue()))
    written.append(atomic_write_text(out / "results.json",
                                     json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n"))
    written.append(atomic_write_text(out / "results.md", markdown_table(rows, reported, meta)))
    written += plot_convergence(out, results)
    return written


def _pct(v) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.0f}"


def markdown_table(rows: list[dict], reported: dict, meta: dict) -> str:
    by = {(r["size"], r["density"], r["flood"], r["method"]): r for r in rows}
    cells = sorted({(r["size"], r["density"], r["flood"]) for r in rows},
                   key=lambda c: (c[0], DENSITY_ORDER.index(c[1]), c[2]))
    methods = [m for m in METHODS if any(k[3] == m for k in by)]
    lines = [f"Success rate [%] on the standard pairs ({meta['pairs']} per map, 10 maps per cell; "
             f"learners trained {meta['iterations']} iterations). Report: the Double-Q number the "
             "report states, or its relative remark.", "",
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
        vals = [_pct(by[(*c, m)]["success_rate"]) if (*c, m) in by else "" for m in methods]
        lines.append(f"| {c[0]} | {c[1]} | {c[2]} | {rtxt} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def plot_convergence(out: Path, results: list[dict], method: str = "double-q") -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    sizes = sorted({r["row"]["size"] for r in results if r["row"]["method"] == method})
    for size in sizes:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=100, sharey=True)
        for ax, density in zip(axes, DENSITY_ORDER):
            for res in results:
                r = res["row"]
                if (r["size"], r["density"], r["method"]) != (size, density, method) or not res["curve"]:
                    continue
                ax.plot([c["epoch"] for c in res["curve"]], [c["success_rate"] for c in res["curve"]],
                        marker="o", ms=3, label=f"{r['flood']}: {FLOOD_TYPES[r['flood']]}")
            ax.set_title(f"{size}x{size}, {'fewer' if density == 'sparse' else 'more'} obstacles ({density})")
            ax.set_xlabel("epoch (50 iterations over all maps)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("historic success rate")
        from matplotlib.ticker import MaxNLocator
        for ax in axes:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        for ax in axes[::-1]:
            if ax.get_lines():
                ax.legend(loc="lower right", fontsize=8)
                break
        fig.suptitle(f"Double Q-learning convergence, {size}x{size} maps")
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
    ap.add_argument("--iterations", type=int_range(1),
                    help="training iterations (default: the profile's)")
    ap.add_argument("--pairs", type=int_range(1, MAX_PAIRS),
                    help=f"standard pairs per map to evaluate, 1-{MAX_PAIRS} (default: the profile's)")
    ap.add_argument("--seed", type=SEED, default=0)
    ap.add_argument("--workers", type=int_range(1, 256), default=os.cpu_count() or 1,
                    help="worker processes (default: all cores)")
    ap.add_argument("--backend", choices=BACKENDS, default="process",
                    help="where tasks run: process (a local pool of --workers processes; the "
                         "default) or ray (a local Ray with --workers CPUs on 127.0.0.1, or the "
                         "cluster at --address; needs requirements-sweeps.txt)")
    ap.add_argument("--address", help="with --backend ray: join the Ray cluster at HOST:PORT")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--reported", type=Path, help="the report's numbers (default docs/reported-success-rates.csv)")
    ap.add_argument("--quiet", action="store_true")
    # every scenario setting but the three the benchmark sweeps over
    add_scenario_arguments(ap, skip=TRAINING_SKIP + ("size", "density", "flood_type"))
    add_learner_arguments(ap, DEFAULT_LEARNER)
    return ap


def _cell_file(out: Path, t: dict) -> Path:
    return out / "cells" / f"{task_id(t['size'], t['density'], t['flood'], t['method'])}.json"


def _finished_on_disk(out: Path, tasks: list[dict]) -> list[dict]:
    """The results of ``tasks`` already in ``out/cells`` (same signature), read from disk."""
    done = []
    for t in tasks:
        f = _cell_file(out, t)
        try:
            prev = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(prev, dict) and prev.get("signature") == task_signature(t):
            done.append(prev)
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
        raise CliError(f"task {task_id(t['size'], t['density'], t['flood'], t['method'])}: "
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
        kept = len(_finished_on_disk(args.out, tasks))
        return (f"interrupted: {kept} of {len(tasks)} tasks are finished and kept in "
                f"{args.out / 'cells'} (training in progress keeps its last checkpoint in "
                f"{args.out / 'runs'}); re-run the same command to resume")

    def failed_note(args, msg: str) -> str:
        tasks = state.get("tasks")
        if tasks is None:
            return msg
        kept = len(_finished_on_disk(args.out, tasks))
        return f"{msg} ({kept} of {len(tasks)} tasks finished and kept; the same command resumes)"

    def body(args) -> int:
        try:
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
                       learner_config=learner_config_of(args, DEFAULT_LEARNER), seed=args.seed)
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
    results = list(done)
    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), initial=len(done), unit="task", dynamic_ncols=True)

    def finished(res: dict) -> None:
        results.append(res)
        if bar is not None:
            r = res["row"]
            bar.set_postfix_str(f"{task_id(r['size'], r['density'], r['flood'], r['method'])} "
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
