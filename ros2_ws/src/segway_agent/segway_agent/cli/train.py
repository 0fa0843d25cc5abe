"""``train``: train Double-Q (or Q) on one benchmark cell and write the Q-tables.

    ros2 run segway_agent train --size 32 --density sparse --flood-type A --out runs/32-sparse-A
    python -m segway_agent.cli.train --size 64 --flood-type E --iterations 1000 --seed 1 --out runs/x
    python -m segway_agent.cli.train --map-file a.map b.yaml --flood-type A --out runs/files

``--map-file`` trains on those maps (a map set, any format; see docs/maps.md) instead of the
benchmark's; the settings group is the one nearest their size and density (a note says which).

Re-running with the same ``--out`` resumes from the last checkpoint (``--no-resume`` refuses
to touch an existing run instead). Checkpoints are written by the clock (``--checkpoint-seconds``,
default every 30 s), at the end, and on Ctrl-C (exit 130) or SIGTERM (143): the running chunk of
episodes finishes (well under a second), the checkpoint is written, and the tool says which
iteration it holds. At the end it evaluates the greedy policy on the standard
pairs and prints the success rate.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hazard_sim import runs
from hazard_sim.clierrors import CliError, check_output_folder, float_range, int_range, out_path
from hazard_sim.clierrors import main as cli_main
from hazard_sim.fileio import atomic_write_text, folder_lock, remove_stale_temporaries

from ..evaluation import evaluate
from ..learners import LEARNERS
from ..policies import DEFAULT_MEMORY, LearnedPolicy
from ..qtable import QTableError, read_meta
from ..settings import DEFAULT_SETTINGS, apply_settings, load_settings
from ..training import CHECKPOINT_SECONDS, DEFAULT_LEARNER, TrainConfig, train
from .options import (add_memory_argument, add_kernel_argument, add_learner_arguments,
                      add_scenario_arguments, kernel_of, learner_config_of, map_files_of,
                      map_set_of, scenario_of, settings_cell)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    runs.add_argument(ap, runs.MAPS, help="benchmark map indices to train on, 0-9 (not with "
                                          "--map-file)")
    ap.add_argument("--learner", choices=sorted(LEARNERS), default="double_q")
    runs.add_argument(ap, runs.ITERATIONS)
    runs.add_argument(ap, runs.EPOCH)
    runs.add_argument(ap, runs.SEED)
    ap.add_argument("--out", type=out_path, required=True, help="output folder (resumed if it exists)")
    ap.add_argument("--checkpoint-seconds", type=float_range(0.0), default=CHECKPOINT_SECONDS,
                    help="wall time [s] between checkpoints (default %(default)g; 0 = only at "
                         "the end and on Ctrl-C / SIGTERM)")
    ap.add_argument("--checkpoint-every", type=int_range(0, note="0 = not by count"),
                    default=0, help="also checkpoint every this many iterations (default 0: by "
                                    "the clock only)")
    ap.add_argument("--no-resume", action="store_true", help="refuse to resume an existing run")
    add_memory_argument(
        ap, help="the final evaluation also runs the policy with this loop-breaking "
                 f"memory [steps] (default {DEFAULT_MEMORY}, as the agent node deploys it;"
                 " 0 = greedy only)")
    runs.add_argument(ap, runs.EVAL_PAIRS)
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--settings", default=str(DEFAULT_SETTINGS), metavar="FILE|none",
                    help="learner settings and rewards per size and density, searched on "
                         "validation pairs (default: the shipped data/tuned-settings.json, the "
                         "benchmark's); options given here win; 'none': the global defaults")
    add_kernel_argument(ap)
    add_scenario_arguments(ap)
    add_learner_arguments(ap, DEFAULT_LEARNER)
    return ap


def _interrupted(out: Path, iterations: int) -> str:
    """What an interrupted run kept, read from the checkpoint on disk."""
    ck = out / "checkpoint.npz"
    try:
        done = int(read_meta(ck)["training"]["iteration"])
    except (QTableError, KeyError, TypeError, ValueError):
        return (f"interrupted before the first checkpoint: nothing kept in {out}; re-running "
                f"the same command starts over")
    return (f"interrupted: {ck} holds iteration {done} of {iterations}; re-run the same command "
            f"to resume from there")


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 a bad argument, file or OS error (one line), 130 on Ctrl-C
    (143 on SIGTERM) with the last checkpoint kept."""
    return cli_main(build_parser(), argv, _locked_main,
                    lambda a: _interrupted(a.out, a.iterations))


def _locked_main(args) -> int:
    """:func:`_main` as the only writer of ``--out`` (a second run there is refused)."""
    check_output_folder(args.out, "--out")
    with folder_lock(args.out, "train"):
        return _main(args)


def _main(args) -> int:
    cfg = TrainConfig(scenario=scenario_of(args), maps=tuple(args.maps),
                      map_files=map_files_of(args),
                      iterations=args.iterations, epoch=args.epoch, learner=args.learner,
                      learner_config=learner_config_of(args, DEFAULT_LEARNER), seed=args.seed)
    cases = map_set_of(args, cfg.scenario) if cfg.map_files else None  # a bad file: refused now
    try:
        groups = load_settings(args.settings)
        cell = settings_cell(groups, cases) if cases else None
        if cases and cell is None:
            groups = {}
        if not cases and groups and (cfg.size, cfg.density) not in groups:
            print(f"note: {args.settings} has no settings group for {cfg.size}x{cfg.size} "
                  f"{cfg.density} maps; using the global defaults", file=sys.stderr)
        cfg = apply_settings(cfg, groups, getattr(args, "explicit", ()), cell=cell)
    except ValueError as exc:
        raise CliError(f"--settings {exc}") from None
    check_output_folder(args.out, "--out")
    if args.no_resume and (args.out / "config.json").exists():
        raise CliError(f"{args.out} already holds a run (drop --no-resume to resume it)")
    remove_stale_temporaries(args.out)
    res = train(cfg, args.out, checkpoint_every=args.checkpoint_every,
                checkpoint_seconds=args.checkpoint_seconds or None,
                resume=not args.no_resume, progress=not args.quiet, kernel=kernel_of(args),
                wait=False)  # the archives compress while the evaluation below runs
    try:
        status = _report(args, cfg, res, cases)
    finally:
        res.wait_for_writes()
    print(f"wrote {args.out / 'qtable.npz'}, {args.out / 'curve.csv'}, {args.out / 'curve.png'}"
          + (f", {args.out / 'evaluation.json'}" if args.eval_pairs > 0 else ""))
    return status


def _report(args, cfg: TrainConfig, res, cases) -> int:
    where = (", ".join(c.name for c in cases) if cases else f"{cfg.size}x{cfg.size} {cfg.density}")
    print(f"trained {cfg.learner} on {where} flood {cfg.flood}: "
          f"{len(res.successes)} episodes, last epoch success {res.final_epoch_success:.1%}, "
          f"{res.n_states} states")
    if args.eval_pairs > 0:
        report = {}
        for mem in dict.fromkeys([0, args.memory]):  # greedy, then as the agent deploys it
            ev = evaluate(lambda: LearnedPolicy(res.learner, memory=mem), cfg.scenario,
                          maps=cases or cfg.maps, pairs=args.eval_pairs, seed=cfg.seed,
                          kernel=kernel_of(args))
            lo, hi = ev.ci95
            what = "greedy policy" if not mem else f"policy with memory {mem}"
            print(f"{what} on {ev.episodes} standard pairs: success {ev.rate:.1%} "
                  f"(95% CI {lo:.1%}-{hi:.1%})")
            report["greedy" if not mem else f"memory{mem}"] = ev.to_dict()
        atomic_write_text(args.out / "evaluation.json", json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
