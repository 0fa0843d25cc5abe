#!/usr/bin/env python3
"""The validation summary of Insurance designs (docs/insurance-transfer.md): per design, the
mean over its training seeds of each cell's success rate, then the means over the sparse and
the dense `blocks` cells, the worst dense cell, how many of the 30 cells meet the issue's
targets (sparse A-D >= 90 %, every other cell >= A*-now - 5 points, A*-now on the same
episodes) and the 256x256 `streets` cells (the city proxy). Reads a CSV with columns design,
seed, style, size, density, flood, method, success_rate (``transfer score`` rows with the
design named; A*-now rows with method ``a*-now``).

    python scripts/design_summary.py docs/insurance-transfer/validation-recall-designs.csv
"""

from __future__ import annotations

import argparse
import collections
import csv


def summary(path: str) -> list[str]:
    rows = list(csv.DictReader(open(path, newline="")))
    now = {(r["style"], r["size"], r["density"], r["flood"]): float(r["success_rate"])
           for r in rows if r["method"] == "a*-now"}
    cells: dict = collections.defaultdict(lambda: collections.defaultdict(list))
    seeds: dict = collections.defaultdict(set)
    for r in rows:
        if r["method"].startswith("insurance"):
            cells[r["design"]][(r["style"], r["size"], r["density"], r["flood"])].append(
                float(r["success_rate"]))
            seeds[r["design"]].add(r["seed"])
    out = ["| design | seeds | sparse mean | dense mean | worst dense cell | targets met (of 30) "
           "| 256 streets A / C / E |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for design, c in sorted(cells.items()):
        mean = {k: sum(v) / len(v) for k, v in c.items()}
        blocks = {k: m for k, m in mean.items() if k[0] == "blocks"}
        sparse = [m for k, m in blocks.items() if k[2] == "sparse"]
        dense = {k: m for k, m in blocks.items() if k[2] == "dense"}
        met = sum((m >= 0.9) if (k[2] == "sparse" and k[3] in "ABCD") else (m >= now[k] - 0.05)
                  for k, m in blocks.items())
        worst = min(dense, key=dense.get)
        st = " / ".join(f"{100 * mean[k]:.1f}" for k in sorted(mean) if k[0] == "streets")
        out.append(f"| {design} | {len(seeds[design])} | {100 * sum(sparse) / len(sparse):.1f} | "
                   f"{100 * sum(dense.values()) / len(dense):.1f} | {100 * dense[worst]:.1f} "
                   f"({worst[1]} dense {worst[3]}) | {met} | {st} |")
    st = " / ".join(f"{100 * now[k]:.0f}" for k in sorted(now) if k[0] == "streets")
    out.append(f"| A*-now, same episodes | | | | | | {st} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv")
    print("\n".join(summary(ap.parse_args(argv).csv)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
