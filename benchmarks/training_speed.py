#!/usr/bin/env python3
"""Training speed: the compiled kernel against the Python reference, and MiniGrid's bare step.

Prints, in one run, on one core (pinned):
  * the kernel's compile cost: cold (an empty numba cache) and loaded from the disk cache;
  * per map size and flood type, training-loop steps/s of the headline configuration
    (``segway_agent.training.train`` with its defaults: Double-Q, ``near`` back-off, E = (F, S))
    on the kernel and in Python over the same first ``--iterations`` iterations (the same
    episodes: the results are identical), the ratio, and the kernel over the report's 1000
    iterations; a step is one learner update (one move of the robot); everything ``train``
    does (world set-up, draws, the kernel calls) is in the time, each path run once before on
    the same maps so that per-map caches are warm for both;
  * MiniGrid's bare ``EmptyEnv(size).step()`` at each size in the same run (if ``minigrid`` is
    installed: ``pip install minigrid``), and the kernel's ratio to it;
then, with ``--full-profile``, the wall time of ``benchmark --profile full`` (one seed, all
cores) on the kernel and, with ``--full-profile-python``, with ``--no-kernel``.

``--cli SIZE FLOOD`` instead measures the ``train`` command itself against the in-process
kernel on the same episodes (in one run): ``train`` is run as a user runs it
(a new process, its defaults: clock checkpoints, the final writes, the plot and the greedy
evaluation; not pinned to one core: its archives compress on a second thread while it
evaluates) for 200 and for ``--cli-iterations`` iterations; its *marginal* rate (the extra
steps over the extra wall time) cancels the fixed costs (start-up, compile-cache load, the
evaluation) and is compared with ``train()`` in-process, without an output folder, over the
same iterations (whole run and marginal), and with MiniGrid's bare step at that size. The four
runs and MiniGrid are measured in each of ``--cli-repeats`` interleaved rounds (so that a burst of
the host's load hits them alike); each round's figures are printed, then two summaries: the best
of the rounds (each run's fastest wall and MiniGrid's fastest rate; the marginal of two fastest
walls from different rounds is the noisiest figure, and can exceed what is possible) and the
median of the rounds (the figure to quote).

    .venv/bin/python benchmarks/training_speed.py [--iterations 100] [--full-profile]
    .venv/bin/python benchmarks/training_speed.py --cli 128 E [--cli-repeats 9]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from hazard_sim.floods import FLOOD_TYPES
from hazard_sim.scenario import Scenario
from engine_speed import minigrid_rate  # this folder's engine benchmark: the same measurement
from segway_agent import kernel
from segway_agent.settings import DEFAULT_SETTINGS, apply_settings, load_settings
from segway_agent.training import TrainConfig, train

GROUPS = load_settings(DEFAULT_SETTINGS)


def train_rate(size: int, flood: str, iterations: int, on: bool, learner: str = "double_q"):
    """Steps/s of ``train`` with the cell group's settings (what ``train`` uses by default)."""
    cfg = apply_settings(TrainConfig(scenario=Scenario(size=size, flood_type=flood),
                                     iterations=iterations, learner=learner), GROUPS)
    t0 = time.perf_counter()
    res = train(cfg, progress=False, kernel=on)
    dt = time.perf_counter() - t0
    return res.learner.updates / dt, res.learner.updates, dt


CPU: dict = {}  # (size, flood, iterations) -> CPU seconds of the last such run (all threads)


def cli_run(size: int, flood: str, iterations: int) -> tuple[float, int]:
    """Wall time [s] and learner updates of ``train`` as a user runs it (a new process, its
    defaults), into a fresh output folder."""
    tmp = tempfile.mkdtemp(prefix="train-cli-")
    out = os.path.join(tmp, "out")
    cmd = [sys.executable, "-m", "segway_agent.cli.train", "--size", str(size), "--flood-type",
           flood, "--iterations", str(iterations), "--out", out, "--quiet"]
    try:
        t0 = time.perf_counter()
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        CPU[(size, flood, iterations)] = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        with open(os.path.join(out, "summary.json")) as f:
            return wall, int(json.load(f)["updates"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def cli_benchmark(size: int, flood: str, iterations: int, repeats: int, mg_steps: int) -> None:
    """``train`` (the command) against ``train()`` in-process on the same episodes, and against
    MiniGrid's bare step, all measured in each of ``repeats`` interleaved rounds."""
    low = 200
    print(f"# the train command vs train() in-process, {size}x{size} flood {flood}, not pinned; "
          f"{repeats} interleaved rounds; marginal = (steps({iterations}) - steps({low})) / "
          f"(wall({iterations}) - wall({low})); MiniGrid measured in every round")
    train_rate(size, flood, 1, True)  # warm the per-map caches and the compiled kernel
    walls: dict = {}
    cpu: dict = {}
    steps: dict = {}
    mgs: list = []

    def inproc(n):
        c0 = time.process_time()
        st, wall = train_rate(size, flood, n, True)[1:]
        CPU[("in", n)] = time.process_time() - c0
        return wall, st

    for r in range(repeats):  # interleaved, so that a burst of load hits all of them alike
        for key, fn, ck in (("cli_low", lambda: cli_run(size, flood, low), (size, flood, low)),
                            ("cli_high", lambda: cli_run(size, flood, iterations),
                             (size, flood, iterations)),
                            ("in_low", lambda: inproc(low), ("in", low)),
                            ("in_high", lambda: inproc(iterations), ("in", iterations))):
            wall, st = fn()
            assert steps.setdefault(key, st) == st, "a run played other episodes than before"
            walls.setdefault(key, []).append(wall)
            cpu.setdefault(key, []).append(CPU[ck])
        mg = minigrid_rate(size, mg_steps)
        if mg:
            mgs.append(mg)
        w = {k: v[-1] for k, v in walls.items()}
        round_cli = (steps["cli_high"] - steps["cli_low"]) / (w["cli_high"] - w["cli_low"])
        round_in = (steps["cli_high"] - steps["cli_low"]) / (w["in_high"] - w["in_low"])
        print(f"round {r + 1}: command marginal {round_cli:,.0f} steps/s, in-process marginal "
              f"{round_in:,.0f}" + (f", MiniGrid {mg:,.0f} steps/s: {round_cli / mg:.0f}x" if mg
                                    else ""), flush=True)
    sl, sh = steps["cli_low"], steps["cli_high"]
    assert steps["in_high"] == sh and steps["in_low"] == sl, \
        "the command and train() played different episodes"
    for label, pick in (("best of the rounds (fastest wall, fastest MiniGrid)", min),
                        ("median of the rounds", statistics.median)):
        cl, ch = pick(walls["cli_low"]), pick(walls["cli_high"])
        il, ih = pick(walls["in_low"]), pick(walls["in_high"])
        cli_marginal = (sh - sl) / (ch - cl)
        in_marginal = (sh - sl) / (ih - il)
        in_whole = sh / ih
        print(f"## {label}")
        print(f"train command, {iterations} it, whole wall (start-up, evaluation, writes): "
              f"{ch:.2f} s, {sh:,} steps, {sh / ch:,.0f} steps/s")
        print(f"train command, {low} it: {cl:.2f} s; marginal rate {cli_marginal:,.0f} steps/s")
        print(f"train() in-process, {iterations} it: {ih:.2f} s, {in_whole:,.0f} steps/s; "
              f"marginal rate {in_marginal:,.0f} steps/s")
        print(f"command marginal / in-process marginal: {cli_marginal / in_marginal:.1%}; "
              f"/ in-process whole run: {cli_marginal / in_whole:.1%}")
        cc = {k: pick(v) for k, v in cpu.items()}
        cm = (sh - sl) / (cc["cli_high"] - cc["cli_low"])
        im = (sh - sl) / (cc["in_high"] - cc["in_low"])
        print(f"by CPU time (all threads; less sensitive to the other helpers' load): command "
              f"{cc['cli_high']:.2f} s at {iterations} it, {cc['cli_low']:.2f} s at {low}, "
              f"marginal {cm:,.0f} steps/CPU-s; in-process {cc['in_high']:.2f} s / "
              f"{cc['in_low']:.2f} s, marginal {im:,.0f} steps/CPU-s; command / in-process: "
              f"{cm / im:.1%}")
        if mgs:
            mg = max(mgs) if pick is min else statistics.median(mgs)
            print(f"MiniGrid bare EmptyEnv({size}).step(): {mg:,.0f} steps/s; command marginal / "
                  f"MiniGrid: {cli_marginal / mg:.0f}x; command whole wall / MiniGrid: "
                  f"{sh / ch / mg:.0f}x")
        else:
            print("MiniGrid not installed (pip install minigrid): no ratio")


def compile_cost() -> tuple[float, float]:
    """Seconds of ``kernel.warm_up()`` in a fresh process with an empty numba cache, then
    again with that cache filled."""
    tmp = tempfile.mkdtemp(prefix="numba-cache-")
    env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
    code = "from segway_agent import kernel; print(kernel.warm_up()['seconds'])"
    try:
        cold = float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                    capture_output=True, text=True).stdout.split()[-1])
        warm = float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                    capture_output=True, text=True).stdout.split()[-1])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return cold, warm


def full_profile(no_kernel: bool) -> float:
    tmp = tempfile.mkdtemp(prefix="full-profile-")
    cmd = [sys.executable, "-m", "segway_agent.cli.benchmark", "--profile", "full", "--quiet",
           "--out", os.path.join(tmp, "out")] + (["--no-kernel"] if no_kernel else [])
    try:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=100,
                    help="iterations (10 episodes each) timed on both paths (default 100)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--floods", default="".join(FLOOD_TYPES))
    ap.add_argument("--minigrid-steps", type=int, default=20_000)
    ap.add_argument("--full-profile", action="store_true",
                    help="also time benchmark --profile full on the kernel (minutes)")
    ap.add_argument("--full-profile-python", action="store_true",
                    help="and with --no-kernel (about 20 minutes on 2 cores)")
    ap.add_argument("--cli", nargs=2, metavar=("SIZE", "FLOOD"),
                    help="measure the train command instead (see above)")
    ap.add_argument("--cli-iterations", type=int, default=1000)
    ap.add_argument("--cli-repeats", type=int, default=9)
    ap.add_argument("--no-python", action="store_true",
                    help="skip the Python-loop column (slow at 256 and above)")
    args = ap.parse_args()
    if kernel.numba is None:
        print("numba is not installed: nothing to compare", file=sys.stderr)
        return 1
    if args.cli:
        print(f"# training_speed --cli: python {platform.python_version()}, numpy "
              f"{np.__version__}, numba {kernel.numba.__version__}, {os.cpu_count()} cores "
              f"(shared: figures are noisy; the MiniGrid ratio is from the same run)")
        kernel.warm_up()  # not pinned: the command compresses its archives on a second thread
        cli_benchmark(int(args.cli[0]), args.cli[1], args.cli_iterations, args.cli_repeats,
                      args.minigrid_steps)
        return 0
    print(f"# training_speed: python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {kernel.numba.__version__}, {platform.machine()}, {os.cpu_count()} cores")
    cold, warm = compile_cost()
    print(f"kernel compile: {cold:.1f} s cold (empty cache), {warm:.2f} s from the disk cache")
    kernel.warm_up()
    cores = None
    if hasattr(os, "sched_setaffinity"):
        cores = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(cores)})
    print(f"# one core; headline configuration (train's defaults); {args.iterations} iterations "
          f"on both paths, then 1000 on the kernel")
    print(f"{'size':>5} {'flood':>5} {'python steps/s':>15} {'kernel steps/s':>15} {'ratio':>6} "
          f"{'kernel, 1000 it':>16} {'minigrid bare':>14} {'kernel/minigrid':>16}")
    for size in args.sizes:
        mg = minigrid_rate(size, args.minigrid_steps)
        for flood in args.floods:
            train_rate(size, flood, 1, True)  # warm the per-map caches (zone distances)
            kr, n_kr, _ = train_rate(size, flood, args.iterations, True)
            if args.no_python:
                py_s, ratio_py = f"{'-':>15}", f"{'-':>6}"
            else:
                py, n_py, _ = train_rate(size, flood, args.iterations, False)
                assert n_py == n_kr, "the two paths played different episodes"
                py_s, ratio_py = f"{py:>15,.0f}", f"{kr / py:>5.1f}x"
            full, _, _ = train_rate(size, flood, 1000, True)
            mg_s = f"{mg:>14,.0f}" if mg else f"{'n/a':>14}"
            ratio = f"{full / mg:>15.0f}x" if mg else f"{'':>16}"
            print(f"{size:>5} {flood:>5} {py_s} {kr:>15,.0f} {ratio_py} {full:>16,.0f} "
                  f"{mg_s} {ratio}", flush=True)
    if cores is not None:
        os.sched_setaffinity(0, cores)
    if args.full_profile or args.full_profile_python:
        wall = full_profile(False)
        print(f"benchmark --profile full, one seed, {os.cpu_count()} workers: kernel {wall:.0f} s",
              flush=True)
    if args.full_profile_python:
        wall = full_profile(True)
        print(f"benchmark --profile full, one seed, {os.cpu_count()} workers: --no-kernel "
              f"{wall:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
