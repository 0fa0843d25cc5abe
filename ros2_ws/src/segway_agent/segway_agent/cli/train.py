"""``train``: train Double-Q (or Q) on one benchmark cell and write the Q-tables.

    ros2 run segway_agent train --size 32 --density sparse --flood-type A --out runs/32-sparse-A
    python -m segway_agent.cli.train --size 64 --flood-type E --iterations 1000 --seed 1 --out runs/x

Re-running with the same ``--out`` resumes from the last checkpoint (``--no-resume`` refuses
to touch an existing run instead). At the end it evaluates the greedy policy on the standard
pairs and prints the success rate.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hazard_sim.fileio import atomic_write_text

from ..evaluation import evaluate
from ..learners import LEARNERS
from ..policies import LearnedPolicy
from ..qtable import QTableError
from ..training import DEFAULT_LEARNER, TrainConfig, train
from .options import add_learner_arguments, add_scenario_arguments, learner_config_of, scenario_of


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--maps", type=int, nargs="+", default=list(range(10)),
                    help="benchmark map indices to train on (default: all 10)")
    ap.add_argument("--learner", choices=sorted(LEARNERS), default="double_q")
    ap.add_argument("--iterations", type=int, default=1000,
                    help="iterations, each one episode per map (default 1000, as the report)")
    ap.add_argument("--epoch", type=int, default=50, help="iterations per epoch (default 50)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True, help="output folder (resumed if it exists)")
    ap.add_argument("--checkpoint-every", type=int, default=50, help="iterations (default 50)")
    ap.add_argument("--no-resume", action="store_true", help="refuse to resume an existing run")
    ap.add_argument("--eval-pairs", type=int, default=100,
                    help="standard pairs per map for the final greedy evaluation (0 = skip)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    add_scenario_arguments(ap)
    add_learner_arguments(ap, DEFAULT_LEARNER)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = TrainConfig(scenario=scenario_of(args), maps=tuple(args.maps),
                          iterations=args.iterations, epoch=args.epoch, learner=args.learner,
                          learner_config=learner_config_of(args, DEFAULT_LEARNER), seed=args.seed)
        if args.no_resume and (args.out / "config.json").exists():
            print(f"error: {args.out} already holds a run (drop --no-resume to resume it)",
                  file=sys.stderr)
            return 2
        res = train(cfg, args.out, checkpoint_every=args.checkpoint_every,
                    resume=not args.no_resume, progress=not args.quiet)
    except (ValueError, QTableError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: re-run the same command to resume from {args.out}/checkpoint.npz",
              file=sys.stderr)
        return 130
    print(f"trained {cfg.learner} on {cfg.size}x{cfg.size} {cfg.density} flood {cfg.flood}: "
          f"{len(res.successes)} episodes, last epoch success {res.final_epoch_success:.1%}, "
          f"{res.learner.n_states} states")
    print(f"wrote {args.out / 'qtable.npz'}, {args.out / 'curve.csv'}, {args.out / 'curve.png'}")
    if args.eval_pairs > 0:
        ev = evaluate(lambda: LearnedPolicy(res.learner), cfg.scenario, maps=cfg.maps,
                      pairs=args.eval_pairs, seed=cfg.seed)
        lo, hi = ev.ci95
        print(f"greedy policy on {ev.episodes} standard pairs: success {ev.rate:.1%} "
              f"(95% CI {lo:.1%}-{hi:.1%})")
        atomic_write_text(args.out / "evaluation.json", json.dumps(ev.to_dict(), indent=2) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
