#!/usr/bin/env python3
"""Paired A/B of two versions of the training kernel (``segway_agent/kernel.py``) on this host.

The host is shared and its speed swings by 2x within minutes, so two versions timed minutes
apart cannot be compared. This runs both at once as two worker processes (each its own copy of
the package with that version's ``kernel.py`` and its own numba cache), pinned to the same core,
and has them train in turns, A then B then B then A ...; each turn is ``train()`` in-process
with ``train``'s defaults (the cell's settings group) for ``--iterations`` iterations, timed by
CPU time. Each adjacent pair gives a ratio B / A, measured seconds apart; the median of those
ratios (and its quartiles) is the figure. Both versions must play the same episodes (the same
number of learner updates), or it stops.

    .venv/bin/python benchmarks/kernel_ab.py --a 913eda6 --b HEAD [--size 128 --flood E
        --iterations 1000 --rounds 24]

``--a`` / ``--b``: a git revision of this repository, or a path to a ``kernel.py``; only that
file differs between the two (every other file of the package, and ``hazard_sim``, is the
working tree's). The first turn of each worker (compiling its kernel, about a minute) is not
timed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "ros2_ws" / "src" / "segway_agent" / "segway_agent"
KERNEL = "ros2_ws/src/segway_agent/segway_agent/kernel.py"

WORKER = r"""
import os, sys, time
os.sched_setaffinity(0, {int(sys.argv[4])})
from hazard_sim.scenario import Scenario
from segway_agent.settings import DEFAULT_SETTINGS, apply_settings, load_settings
from segway_agent.training import TrainConfig, train
cfg = apply_settings(TrainConfig(scenario=Scenario(size=int(sys.argv[1]), flood_type=sys.argv[2]),
                                 iterations=int(sys.argv[3])), load_settings(DEFAULT_SETTINGS))
train(cfg, progress=False)  # compile (or load) the kernel, warm the per-map caches
print("ready", flush=True)
for _ in sys.stdin:
    t0 = time.process_time()
    res = train(cfg, progress=False)
    print(res.learner.updates, res.learner.updates / (time.process_time() - t0), flush=True)
"""


def kernel_source(spec: str) -> str:
    """The text of ``kernel.py`` at git revision ``spec``, or of the file ``spec``."""
    if os.path.isfile(spec):
        return Path(spec).read_text()
    out = subprocess.run(["git", "-C", str(ROOT), "show", f"{spec}:{KERNEL}"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"kernel_ab: {spec!r} is neither a file nor a revision with {KERNEL}")
    return out.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", required=True, help="git revision or kernel.py path (the baseline)")
    ap.add_argument("--b", required=True, help="git revision or kernel.py path (the change)")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--flood", default="E")
    ap.add_argument("--iterations", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=24, help="pairs of turns (default 24)")
    ap.add_argument("--core", type=int, default=None,
                    help="the core both workers are pinned to (default: the last allowed)")
    args = ap.parse_args()
    if args.rounds < 2:
        ap.error(f"--rounds {args.rounds}: need at least 2")
    core = args.core if args.core is not None else max(os.sched_getaffinity(0))
    sources = {"A": kernel_source(args.a), "B": kernel_source(args.b)}  # both, before any worker
    tmp = Path(tempfile.mkdtemp(prefix="kernel-ab-"))
    procs = {}
    try:
        for name in ("A", "B"):
            pkg = tmp / name / "segway_agent"
            shutil.copytree(PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__"))
            (pkg / "kernel.py").write_text(sources[name])
            env = dict(os.environ, PYTHONPATH=f"{tmp / name}{os.pathsep}"
                       f"{os.environ.get('PYTHONPATH', '')}", NUMBA_CACHE_DIR=str(tmp / f"cache-{name}"))
            procs[name] = subprocess.Popen(
                [sys.executable, "-c", WORKER, str(args.size), args.flood, str(args.iterations),
                 str(core)], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        for name, p in procs.items():
            if p.stdout.readline().strip() != "ready":
                raise SystemExit(f"kernel_ab: worker {name} failed to start")
        print(f"# kernel_ab: A = {args.a}, B = {args.b}; {args.size}x{args.size} flood "
              f"{args.flood}, {args.iterations} iterations per turn, {args.rounds} pairs, both "
              f"pinned to core {core}; steps per CPU-second", flush=True)
        rates: dict = {"A": [], "B": []}
        ratios = []
        updates = set()
        for r in range(args.rounds):
            got = {}
            for name in (("A", "B") if r % 2 == 0 else ("B", "A")):
                procs[name].stdin.write("go\n")
                procs[name].stdin.flush()
                reply = procs[name].stdout.readline().split()
                if len(reply) != 2:
                    raise SystemExit(f"kernel_ab: worker {name} stopped (exit code "
                                     f"{procs[name].poll()})")
                n, rate = reply
                updates.add(int(n))
                got[name] = float(rate)
                rates[name].append(got[name])
            if len(updates) != 1:
                raise SystemExit(f"kernel_ab: the versions played different episodes ({updates})")
            ratios.append(got["B"] / got["A"])
            print(f"pair {r + 1}: A {got['A']:,.0f}  B {got['B']:,.0f}  B/A {ratios[-1]:.3f}",
                  flush=True)
        q1, _, q3 = statistics.quantiles(ratios, n=4)
        for name in ("A", "B"):
            print(f"{name}: median {statistics.median(rates[name]):,.0f}, best "
                  f"{max(rates[name]):,.0f} steps/CPU-s")
        print(f"B / A over {len(ratios)} pairs: median {statistics.median(ratios):.3f} "
              f"(quartiles {q1:.3f} - {q3:.3f})")
    finally:
        for p in procs.values():
            if p.stdin:
                p.stdin.close()
            p.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
