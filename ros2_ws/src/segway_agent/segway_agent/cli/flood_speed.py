"""``flood_speed``: success rate against flood speed, per flood type and method.

    python -m segway_agent.cli.flood_speed --size 32 --out docs/flood-speed

The report gives no flood speeds, and a flood's speed decides how hard it is: a front slower than
the robot (one cell per tick) can be outrun by heading away from it, one as fast cannot. For every
flood type and every speed in ``--speeds`` [cells/tick] (the ping radius growth ``dr`` of A, B, C,
E, the front speed ``dd`` of D) this trains the learners from scratch on the 10 benchmark maps of
the size and density (``--iterations``), then evaluates them greedily, with A* (forecast) and A*
on the hazard it sees now, on the same pairs (``--split``, validation by default: this is a study,
not the scored benchmark). Learner and scenario options are those of ``train``. Writes
``flood_speed.csv`` (one row per flood, speed and method: success rate and Wilson 95 % interval)
and ``flood_speed.png`` (one panel per flood type, the defaults marked), rewriting both after
every point, so an interrupted run keeps what it finished.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import time
from dataclasses import replace
from pathlib import Path

from hazard_sim import runs, scenario
from hazard_sim.clierrors import check_output_folder, float_range, out_path
from hazard_sim.clierrors import main as cli_main
from hazard_sim.fileio import atomic_write_bytes, atomic_write_text
from hazard_sim.scenario import DEFAULT_SPEED, FLOOD_TYPES

from ..evaluation import SPLITS, evaluate
from ..policies import LearnedPolicy, make_policy
from ..training import DEFAULT_LEARNER, TrainConfig, train
from .options import (add_memory_argument, TRAINING_SKIP, add_learner_arguments, add_scenario_arguments,
                      learner_config_of, scenario_of)

METHODS = ("a*", "a*-now", "double-q", "q-learning")
LEARNED = {"double-q": "double_q", "q-learning": "q"}
COLS = ["size", "density", "flood", "speed", "method", "success_rate", "ci95_low", "ci95_high",
        "successes", "episodes", "seconds"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="flood_speed", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floods", nargs="+", choices=list(FLOOD_TYPES), default=list(FLOOD_TYPES))
    ap.add_argument("--speeds", type=float_range(0.0, scenario.SETTINGS["flood_speed"].high,
                                                 low_open=True),
                    nargs="+", default=[0.25, 0.5, 0.75, 1.0, 1.25],
                    help="flood speeds to study [cells/tick], each > 0")
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    runs.add_argument(ap, runs.ITERATIONS, "flood_speed", help="training iterations per point")
    runs.add_argument(ap, runs.PAIRS, "flood_speed", help="pairs per map to evaluate, 1-100")
    ap.add_argument("--split", choices=SPLITS, default="validation")
    add_memory_argument(ap, tool="flood_speed", help="learned policies' loop-breaking memory "
                                                     "[steps] (0: greedy; default %(default)s)")
    runs.add_argument(ap, runs.SEED)
    ap.add_argument("--out", type=out_path, default=Path("results/flood-speed"))
    add_scenario_arguments(ap, skip=TRAINING_SKIP + ("flood_type", "flood_speed"))
    add_learner_arguments(ap, DEFAULT_LEARNER)
    return ap


def plot(rows: list[dict], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floods = [f for f in FLOOD_TYPES if any(r["flood"] == f for r in rows)]
    fig, axes = plt.subplots(1, len(floods), figsize=(3.2 * len(floods), 3.4), dpi=100,
                             sharey=True, squeeze=False)
    for ax, flood in zip(axes[0], floods):
        for m in METHODS:
            pts = sorted((r["speed"], r["success_rate"]) for r in rows
                         if r["flood"] == flood and r["method"] == m)
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, label=m)
        ax.axvline(DEFAULT_SPEED[flood], color="grey", ls=":", lw=1)
        ax.set_title(f"{flood}: {FLOOD_TYPES[flood]}", fontsize=10)
        ax.set_xlabel("speed [cells/tick]")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success rate")
    axes[0][-1].legend(fontsize=8, loc="lower left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def write(rows: list[dict], out: Path, title: str) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLS, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.4g}" if isinstance(r[k], float) else r[k]) for k in COLS})
    atomic_write_text(out / "flood_speed.csv", buf.getvalue())
    plot(rows, out / "flood_speed.png", title)


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 a bad argument, file or OS error (one line), 130 on Ctrl-C
    (143 on SIGTERM) with the points finished so far written: the one error path of the tools
    (:func:`hazard_sim.clierrors.main`)."""
    return cli_main(build_parser(), argv, _main,
                    lambda a: f"interrupted: {a.out / 'flood_speed.csv'} holds the points "
                              f"finished so far")


def _main(args) -> int:
    base = TrainConfig(scenario=scenario_of(args), iterations=args.iterations,
                       learner_config=learner_config_of(args, DEFAULT_LEARNER), seed=args.seed)
    check_output_folder(args.out, "--out")
    args.out.mkdir(parents=True, exist_ok=True)
    lc = base.learner_config
    title = (f"{base.size}x{base.size} {base.density}, {args.split} pairs ({args.pairs} per map); "
             f"learners: {args.iterations} iterations, backoff {lc.backoff}, station "
             f"{'on' if base.scenario.station else 'off'}, memory {args.memory}")
    rows: list[dict] = []
    t_all = time.perf_counter()
    for flood in args.floods:
        for speed in args.speeds:
            sc = base.scenario.with_(flood_type=flood, flood_speed=speed)
            for method in args.methods:
                t0 = time.perf_counter()
                if method in LEARNED:
                    cfg = replace(base, scenario=sc, learner=LEARNED[method])
                    lr = train(cfg, progress=False).learner
                    ev = evaluate(lambda: LearnedPolicy(lr, memory=args.memory), sc,
                                  pairs=args.pairs, seed=args.seed, split=args.split)
                else:
                    ev = evaluate(lambda: make_policy(method, seed=args.seed), sc,
                                  pairs=args.pairs, seed=args.seed, split=args.split)
                lo, hi = ev.ci95
                rows.append({"size": base.size, "density": base.density, "flood": flood,
                             "speed": speed, "method": method, "success_rate": ev.rate,
                             "ci95_low": lo, "ci95_high": hi, "successes": ev.successes,
                             "episodes": ev.episodes, "seconds": time.perf_counter() - t0})
                print(f"{flood} speed {speed:g}: {method} {ev.rate:.0%}", flush=True)
                write(rows, args.out, title)
    print(f"wrote {args.out / 'flood_speed.csv'} and {args.out / 'flood_speed.png'} "
          f"in {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
