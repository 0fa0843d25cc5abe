"""``train``: train Double-Q (or Q) on one benchmark cell and write the Q-tables.

    ros2 run segway_agent train --size 32 --density sparse --flood A --out runs/32-sparse-A
    python -m segway_agent.cli.train --size 64 --flood E --iterations 1000 --seed 1 --out runs/x

Re-running with the same ``--out`` resumes from the last checkpoint (``--no-resume`` refuses
to touch an existing run instead). At the end it evaluates the greedy policy on the standard
pairs and prints the success rate.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.generator import DENSITIES
from hazard_sim.fileio import atomic_write_text
from hazard_sim.sensors import SensorConfig
from hazard_sim.world import Rewards

from ..evaluation import evaluate
from ..learners import LEARNERS, EpsilonSchedule, LearnerConfig
from ..policies import LearnedPolicy
from ..qtable import QTableError
from ..training import DEFAULT_LEARNER, DEFAULT_REWARDS, TrainConfig, train


def add_learning_args(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("learner")
    d = DEFAULT_LEARNER
    g.add_argument("--alpha", type=float, default=d.alpha, help=f"learning rate (default {d.alpha})")
    g.add_argument("--alpha-visits", type=float, default=d.alpha_visits,
                   help="omega for alpha / n(s,a)**omega (default 0: constant alpha)")
    g.add_argument("--gamma", type=float, default=d.gamma, help=f"discount (default {d.gamma})")
    g.add_argument("--q-init", type=float, default=d.q_init, help="initial Q value (default 0)")
    g.add_argument("--bounded", action="store_true", help="the report's bounded TD step (eq. 3)")
    g.add_argument("--update-rule", choices=("random", "alternate"), default="random",
                   help="Double-Q table choice: coin (van Hasselt) or alternate (the report)")
    g.add_argument("--eps-start", type=float, default=d.epsilon.start)
    g.add_argument("--eps-decay", type=float, default=d.epsilon.decay,
                   help=f"epsilon factor per episode (default {d.epsilon.decay})")
    g.add_argument("--eps-floor", type=float, default=d.epsilon.floor)
    g = ap.add_argument_group("world")
    g.add_argument("--window", type=int, default=SensorConfig.window, help="proximity window side")
    g.add_argument("--regions", type=int, default=SensorConfig.regions, help="station k (k x k)")
    g.add_argument("--sonar-range", type=int, default=SensorConfig.sonar_range)
    g.add_argument("--forecast", type=int, default=SensorConfig.forecast, help="station horizon [ticks]")
    g.add_argument("--progress", type=float, default=DEFAULT_REWARDS["progress"],
                   help="potential-based shaping per cell closer to safety (default "
                        f"{DEFAULT_REWARDS['progress']}; 0 = the report's sparse reward)")


def learner_config(args) -> LearnerConfig:
    return LearnerConfig(alpha=args.alpha, alpha_visits=args.alpha_visits, gamma=args.gamma,
                         q_init=args.q_init, bounded=args.bounded, update_rule=args.update_rule,
                         epsilon=EpsilonSchedule(args.eps_start, args.eps_decay, args.eps_floor))


def sensors_of(args) -> SensorConfig:
    return SensorConfig(window=args.window, sonar_range=args.sonar_range, regions=args.regions,
                        forecast=args.forecast)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--density", choices=sorted(DENSITIES), default="sparse")
    ap.add_argument("--flood", choices=list(FLOOD_TYPES), default="A")
    ap.add_argument("--maps", type=int, nargs="+", default=list(range(10)),
                    help="benchmark map indices to train on (default: all 10)")
    ap.add_argument("--learner", choices=sorted(LEARNERS), default="double_q")
    ap.add_argument("--iterations", type=int, default=1000,
                    help="iterations, each one episode per map (default 1000, as the report)")
    ap.add_argument("--epoch", type=int, default=50, help="iterations per epoch (default 50)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, help="episode step limit (default 2 * (w + h))")
    ap.add_argument("--out", type=Path, required=True, help="output folder (resumed if it exists)")
    ap.add_argument("--checkpoint-every", type=int, default=50, help="iterations (default 50)")
    ap.add_argument("--no-resume", action="store_true", help="refuse to resume an existing run")
    ap.add_argument("--eval-pairs", type=int, default=100,
                    help="standard pairs per map for the final greedy evaluation (0 = skip)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    add_learning_args(ap)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = TrainConfig(size=args.size, density=args.density, flood=args.flood,
                          maps=tuple(args.maps), iterations=args.iterations, epoch=args.epoch,
                          learner=args.learner, learner_config=learner_config(args),
                          sensors=sensors_of(args), rewards=Rewards(progress=args.progress),
                          max_steps=args.max_steps, seed=args.seed)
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
        ev = evaluate(lambda: LearnedPolicy(res.learner), cfg.size, cfg.density, cfg.flood,
                      sensors=cfg.sensors, rewards=cfg.rewards, maps=cfg.maps,
                      pairs=args.eval_pairs, seed=cfg.seed, max_steps=cfg.max_steps)
        lo, hi = ev.ci95
        print(f"greedy policy on {ev.episodes} standard pairs: success {ev.rate:.1%} "
              f"(95% CI {lo:.1%}-{hi:.1%})")
        atomic_write_text(args.out / "evaluation.json", json.dumps(ev.to_dict(), indent=2) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
