#!/usr/bin/env python3
"""Score policies on map files you give it (zero-shot: nothing here trains), one CSV row per
(flood, policy) with a column per map and the mean. It runs ``segway_agent.cli.evaluate`` on
each map file's standard pairs (drawn from the map's pools, seeded by its content), so every
figure is what that command prints.

    python scripts/score_maps.py --map-file cities/*.map --floods A C E --pairs 100 \\
        --policies insurance astar-now astar --out docs/insurance-transfer/cities-cli.csv

The MovingAI street maps (https://movingai.com/benchmarks/street/) are not in the repository:
download them and pass their paths (docs/maps.md, "City maps").
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from hazard_sim.fileio import atomic_write_text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--map-file", nargs="+", required=True, type=Path)
    ap.add_argument("--floods", nargs="+", default=["A", "C", "E"])
    ap.add_argument("--policies", nargs="+", default=["insurance", "astar-now", "astar"])
    ap.add_argument("--qtable", type=Path, nargs="*", default=[],
                    help="also score these Q-table files (evaluate --qtable, memory 32)")
    ap.add_argument("--pairs", type=int, default=100)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    names = [p.stem for p in args.map_file]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for flood in args.floods:
            for policy in [*args.policies, *(str(q) for q in args.qtable)]:
                rates = []
                which = ["--qtable", policy] if policy not in args.policies else ["--policy", policy]
                for path in args.map_file:
                    out = Path(tmp) / "ev.json"
                    subprocess.run([sys.executable, "-m", "segway_agent.cli.evaluate", *which,
                                    "--map-file", str(path), "--flood-type", flood,
                                    "--pairs", str(args.pairs), "--json", str(out)], check=True,
                                   stdout=subprocess.DEVNULL)
                    rates.append(json.loads(out.read_text())["success_rate"])
                rows.append([flood, policy, *(f"{r:.2f}" for r in rates),
                             f"{sum(rates) / len(rates):.3f}", args.pairs])
                print(f"{flood} {policy}: " + " ".join(f"{n} {r:.0%}" for n, r in zip(names, rates))
                      + f"; mean {sum(rates) / len(rates):.1%}", flush=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["flood", "policy", *names, "mean", "pairs_per_map"])
    w.writerows(rows)
    atomic_write_text(args.out, buf.getvalue())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
