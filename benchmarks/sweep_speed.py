"""How a sweep scales: the same benchmark task set on 1 and 2 workers, process pool and Ray.

    python benchmarks/sweep_speed.py                 # 12 training tasks on 32x32 (about 2 min)
    python benchmarks/sweep_speed.py --iterations 400

Prints the wall time of each run, the speed-up over one worker, and the cost of starting (and
stopping) a local Ray. Every run writes its own results in a temporary folder; the script checks
that their results.csv files are identical, so the figures compare the same work. It asserts
nothing about time: read the figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")


def run(argv: list[str]) -> float:
    from segway_agent.cli.benchmark import main as bench
    t0 = time.perf_counter()
    status = bench(argv)
    if status != 0:
        sys.exit(f"benchmark exited {status}")
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--no-ray", action="store_true", help="the process pool only")
    args = ap.parse_args()
    base = ["--sizes", "32", "--densities", "sparse", "dense", "--floods", "A", "C", "E",
            "--methods", "double-q", "q-learning", "--iterations", str(args.iterations),
            "--pairs", "10", "--quiet"]
    runs = [("process", 1), ("process", 2)]
    if not args.no_ray:
        runs += [("ray", 1), ("ray", 2)]
    walls, csvs = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_ray:
            from segway_agent.backends import RayBackend
            t0 = time.perf_counter()
            RayBackend(2).close()
            print(f"local Ray start + stop (2 CPUs): {time.perf_counter() - t0:.1f} s")
        for backend, workers in runs:
            out = Path(tmp) / f"{backend}-{workers}"
            walls[(backend, workers)] = run(base + ["--backend", backend, "--workers",
                                                    str(workers), "--out", str(out)])
            csvs[(backend, workers)] = (out / "results.csv").read_bytes()
    print(f"12 training tasks (32x32, {args.iterations} iterations), wall time [s]:")
    for (backend, workers), wall in walls.items():
        speed = walls[(backend, 1)] / wall
        print(f"  {backend:8s} {workers} worker(s): {wall:6.1f} s  speed-up {speed:.2f}x")
    same = len(set(csvs.values())) == 1
    print(f"results.csv identical across the runs: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
