"""``tune``: search the learner's settings on validation pairs (Optuna), locally or on Ray.

    ros2 run segway_agent tune --size 32 --density sparse --floods A E --trials 16 --out runs/tune-32
    python -m segway_agent.cli.tune --size 64 --floods C --backend ray --workers 2 --out runs/tune-64
    python -m segway_agent.cli.tune ... --backend ray --address HEAD:6379   # an existing cluster
    python -m segway_agent.cli.tune --size 32 --floods A E --learner q --out runs/tune-q-32

A trial trains the learner (``--learner``, Double-Q by default; ``q`` searches Q-learning's
own settings) from scratch with the trial's settings on every flood of
``--floods`` (the benchmark's protocol: one episode per map per iteration, on the 10 maps of the
size and density, or on the map set of ``--map-file``) and scores its greedy policy on
**validation pairs**: (start, safe point)
pairs drawn from each map's start and safe pools, none of them one of its 100 standard pairs, so
the benchmark's table is never tuned on its own test episodes. The score is the mean success
over the floods.

Trials run in batches of ``--workers`` (asked and told in trial order), so a seed gives the same
search on every backend. Each finished trial is appended to ``trials.jsonl`` on the driver and
replayed into the study when the same command runs again (resume). Outputs: ``trials.csv`` and
``best.json``, the chosen settings as data; ``benchmark --settings best.json`` uses them.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from dataclasses import replace
from pathlib import Path

from hazard_sim import runs
from hazard_sim.clierrors import CliError, check_output_folder, error_message, int_range, out_path
from hazard_sim.clierrors import main as cli_main
from hazard_sim.fileio import atomic_write_text, folder_lock
from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.schemas import parse_json

from ..backends import BACKENDS, TaskFailed, make_backend
from ..evaluation import evaluate
from ..learners import LEARNERS
from ..policies import LearnedPolicy
from ..schemas import load_trials
from ..training import DEFAULT_LEARNER, TrainConfig, map_cases, train
from .options import add_scenario_arguments, map_files_of, map_set_of, scenario_of

# name: (low, high, log scale); learner fields by name, rewards as reward_<name>, epsilon as eps_*
SPACE = {
    "alpha": (0.05, 1.0, True),
    "gamma": (0.8, 0.995, False),
    "eps_decay": (0.98, 0.9995, False),
    "reward_progress": (0.0, 0.1, False),
    "reward_failure": (-1.0, 0.0, False),
}


def apply_params(base: TrainConfig, params: dict) -> TrainConfig:
    """``base`` with a trial's settings: learner fields, ``eps_*`` epsilon fields and
    ``reward_*`` scenario fields."""
    lc, eps, sc = {}, {}, {}
    for name, value in params.items():
        if name.startswith("eps_"):
            eps[name[4:]] = value
        elif name.startswith("reward_"):
            sc[name] = value
        else:
            lc[name] = value
    learner = replace(base.learner_config, **lc)
    if eps:
        learner = replace(learner, epsilon=replace(learner.epsilon, **eps))
    return replace(base, learner_config=learner, scenario=base.scenario.with_(**sc))


def run_trial(task: dict) -> dict:
    """One trial (in a worker): train per flood, score on validation pairs."""
    base = TrainConfig.from_dict(task["train"])
    cfg = apply_params(base, task["params"])
    per_flood = {}
    for flood in task["floods"]:
        c = replace(cfg, scenario=cfg.scenario.with_(flood_type=flood))
        res = train(c, progress=False)
        ev = evaluate(lambda: LearnedPolicy(res.learner), c.scenario, maps=map_cases(c),
                      pairs=task["pairs"], seed=c.seed, split="validation")
        per_flood[flood] = ev.rate
    score = sum(per_flood.values()) / len(per_flood)
    return {"number": task["number"], "params": task["params"], "score": score,
            "per_flood": per_flood}


def _suggest(trial, space: dict) -> dict:
    return {name: trial.suggest_float(name, lo, hi, log=log) for name, (lo, hi, log) in space.items()}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tune", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floods", nargs="+", choices=list(FLOOD_TYPES), default=["A"],
                    help="flood types a trial trains and is scored on (default A)")
    ap.add_argument("--learner", choices=sorted(LEARNERS), default="double_q",
                    help="the learner whose settings are searched (default double_q)")
    ap.add_argument("--trials", type=int_range(1), default=16, help="trials in all (default 16)")
    runs.add_argument(ap, runs.ITERATIONS, "tune", help="training iterations per trial and flood")
    runs.add_argument(ap, runs.PAIRS, "tune", help="validation pairs per map, 1-100")
    ap.add_argument("--space", nargs="+", choices=sorted(SPACE), default=sorted(SPACE),
                    help="settings to search (default all)")
    runs.add_argument(ap, runs.SEED, help="seed of the sampler and of training")
    ap.add_argument("--backend", choices=BACKENDS, default="process")
    ap.add_argument("--address", help="with --backend ray: join the cluster at HOST:PORT")
    ap.add_argument("--workers", type=int_range(1), default=2, help="trials at a time (default 2)")
    ap.add_argument("--out", type=out_path, required=True)
    add_scenario_arguments(ap, skip=("map_index", "flood_type"))
    return ap


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 a bad argument, file or OS error, a folder in use or a failed
    trial (one line), 130 on Ctrl-C (143 on SIGTERM) with the finished trials kept: the one
    error path of the tools (:func:`hazard_sim.clierrors.main`)."""
    return cli_main(build_parser(), argv, _main, _interrupted)


def _interrupted(args) -> str:
    """What an interrupted search kept, read from its log on disk."""
    log = args.out / "trials.jsonl"
    try:
        kept = max(0, len(log.read_text().splitlines()) - 1)
    except OSError:
        kept = 0
    return f"interrupted: {kept} trials kept in {log}; run the same command to resume"


def _main(args) -> int:
    try:
        import optuna
    except ImportError:
        raise CliError("tune needs Optuna: pip install -r requirements-sweeps.txt") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    base = TrainConfig(scenario=scenario_of(args), iterations=args.iterations,
                       learner=args.learner, learner_config=DEFAULT_LEARNER, seed=args.seed,
                       map_files=map_files_of(args))
    cases = map_set_of(args, base.scenario) if base.map_files else None
    if cases:  # the group best.json is for: the maps' side and nearest density
        base = replace(base, scenario=base.scenario.with_(
            size=max(c.size for c in cases), density=cases[0].density))
    check_output_folder(args.out, "--out")
    args.out.mkdir(parents=True, exist_ok=True)
    with folder_lock(args.out, "tune"):  # the only writer of --out
        return _search(args, optuna, base)


def _search(args, optuna, base: TrainConfig) -> int:
    space = {k: SPACE[k] for k in args.space}
    out: Path = args.out
    header = {"size": base.scenario.size, "density": base.scenario.density, "floods": args.floods,
              "iterations": args.iterations, "pairs": args.pairs, "seed": args.seed,
              "space": {k: list(v) for k, v in space.items()}, "train": base.to_dict()}
    log = out / "trials.jsonl"
    done: list[dict] = []
    if log.exists():
        lines = log.read_text().splitlines()
        first = parse_json(lines[0], f"{log}: line 1") if lines else None
        if first != json.loads(json.dumps(header)):
            raise CliError(f"{out} holds a search with other settings; use another --out")
        done = load_trials(lines[1:], str(log), space, args.floods)
    else:
        atomic_write_text(log, json.dumps(header) + "\n")

    sampler = optuna.samplers.TPESampler(seed=args.seed, n_startup_trials=min(8, args.trials))
    study = optuna.create_study(direction="maximize", sampler=sampler)
    dists: dict[str, optuna.distributions.BaseDistribution] = {
        k: optuna.distributions.FloatDistribution(lo, hi, log=lg) for k, (lo, hi, lg) in space.items()}
    for rec in done:  # resume: the finished trials, in order
        study.add_trial(optuna.trial.create_trial(params=rec["params"], distributions=dists,
                                                  value=rec["score"]))
    print(f"tune: {args.learner}, {args.trials} trials ({len(done)} done) on {base.scenario.size}x"
          f"{base.scenario.size} {base.scenario.density}, floods {' '.join(args.floods)}, "
          f"{args.iterations} iterations, {args.pairs} validation pairs per map, "
          f"{args.backend} backend with {args.workers} workers -> {out}")
    try:
        with make_backend(args.backend, args.workers, args.address) as be:
            while len(done) < args.trials:
                batch = [study.ask(dists) for _ in range(min(args.workers, args.trials - len(done)))]
                tasks = [{"number": len(done) + i, "params": t.params, "train": base.to_dict(),
                          "floods": args.floods, "pairs": args.pairs} for i, t in enumerate(batch)]
                results = dict(be.imap(run_trial, tasks))
                for i, trial in enumerate(batch):  # told in trial order: same search everywhere
                    rec = results[i]
                    study.tell(trial, rec["score"])
                    done.append(rec)
                    with open(log, "a") as fh:
                        fh.write(json.dumps(rec) + "\n")
                    print(f"  trial {rec['number']:3d}: score {rec['score']:.3f} "
                          + " ".join(f"{k}={v:.4g}" for k, v in rec["params"].items()))
    except TaskFailed as exc:  # a trial's expected failure is one line, a bug its traceback
        if error_message(exc.error) is None:
            raise exc.error from None
        raise CliError(f"trial {exc.index}: {error_message(exc.error)}") from None
    best = max(done, key=lambda r: (r["score"], -r["number"]))
    chosen = apply_params(base, best["params"])
    settings = {"format": "hazard-relocation-settings", "version": 1,
                "groups": [{"size": base.scenario.size, "density": base.scenario.density,
                            "learner_config": chosen.learner_config.to_dict(),
                            "rewards": {k: getattr(chosen.scenario, k) for k in best["params"]
                                        if k.startswith("reward_")},
                            "validation_score": best["score"], "trial": best["number"],
                            "search": {"learner": base.learner,
                                       **{k: header[k] for k in ("floods", "iterations", "pairs",
                                                                 "seed", "space")}}}]}
    atomic_write_text(out / "best.json", json.dumps(settings, indent=1) + "\n")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["trial", "score", *space, *(f"success_{f}" for f in args.floods)])
    for r in done:
        w.writerow([r["number"], f"{r['score']:.4f}", *(f"{r['params'][k]:.6g}" for k in space),
                    *(f"{r['per_flood'][f]:.4f}" for f in args.floods)])
    atomic_write_text(out / "trials.csv", buf.getvalue())
    print(f"best: trial {best['number']} score {best['score']:.3f} "
          + " ".join(f"{k}={v:.4g}" for k, v in best["params"].items()))
    print(f"wrote {out / 'best.json'} (benchmark --settings {out / 'best.json'}) and {out / 'trials.csv'}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
