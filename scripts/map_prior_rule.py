#!/usr/bin/env python3
"""A hand-written Insurance rule with no learning: always take the map prior's first move
(``HazardWorld.home_plan()``: the way home on the static map through the proximity window; west
when it has none), with no memory. It scores what the map prior alone carries, for comparison
with the learned policy that reads it (docs/insurance-transfer.md). Same maps, pairs and flood
draws as ``transfer score`` (``transfer.evaluate_maps``); one CSV row per cell.

    python scripts/map_prior_rule.py --split validation --windows 8 16 24 \\
        --out docs/insurance-transfer/validation-map-prior-rule.csv
    python scripts/map_prior_rule.py --split validation --recall \\
        --out docs/insurance-transfer/validation-map-prior-rule-recall.csv

``--recall``: the map prior with its memory of water (the sensor setting ``recall``); without
it, the static map's. ``--margin M --margin-cost C``: with recall, its way home keeps off the
water seen (``recall_margin`` / ``recall_margin_cost``). ``--straight``: its first move by
straight-line tie-break (``home_straight``; without it, the search order's). ``--streets``: also the
256x256 dense ``streets`` cells under floods E and A (the city proxy; 10 pairs per map there)::

    python scripts/map_prior_rule.py --recall --streets --margin 0 4 4 --margin-cost 0 3 6 \\
        --out docs/insurance-transfer/validation-map-prior-rule-margin.csv
    python scripts/map_prior_rule.py --recall --streets --margin 4 --margin-cost 6 --straight \\
        --out docs/insurance-transfer/validation-map-prior-rule-straight.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hazard_sim.core import NO_WAY
from hazard_sim.fileio import atomic_write_csv
from segway_agent.transfer import TransferConfig, evaluate_maps, map_set

WEST = 6


class MapPriorRule:
    """Follow the map prior's first move (west when there is none)."""

    name = "map-prior rule"

    def reset(self, world) -> None:
        pass

    def act(self, world) -> int:
        a, _ = world.home_plan()
        return WEST if a == NO_WAY else a


CELLS = [(32, "dense", "A"), (32, "dense", "D"), (64, "dense", "A"), (64, "dense", "D"),
         (64, "sparse", "A"), (128, "dense", "A"), (128, "dense", "E")]
STREETS = [(256, "dense", "E"), (256, "dense", "A")]  # style streets, 10 pairs per map


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", choices=("validation", "test"), default="validation")
    ap.add_argument("--windows", type=int, nargs="+", default=[8])
    ap.add_argument("--maps", type=int, default=10)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--recall", action="store_true", help="the map prior remembers the water seen")
    ap.add_argument("--margin", type=int, nargs="+", default=[0],
                    help="recall_margin [cells], one run per value (with --margin-cost)")
    ap.add_argument("--margin-cost", type=int, nargs="+", default=[0],
                    help="recall_margin_cost [moves], paired with --margin")
    ap.add_argument("--straight", action="store_true",
                    help="the prior's first move by a straight-line tie-break (home_straight)")
    ap.add_argument("--streets", action="store_true",
                    help="also the 256x256 dense streets cells (E, A)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if len(args.margin) != len(args.margin_cost):
        ap.error(f"--margin and --margin-cost pair up: got {len(args.margin)} and "
                 f"{len(args.margin_cost)} values")
    base = TransferConfig().scenario
    cells = [(c, "blocks", args.pairs) for c in CELLS]
    if args.streets:
        cells += [(c, "streets", 10) for c in STREETS]
    rows = []
    for margin, cost in zip(args.margin, args.margin_cost):
        for window in args.windows:
            for (size, density, flood), style, pairs in cells:
                maps = map_set(args.split, size, density, args.maps, style)
                sc = base.with_(window=window, size=size, density=density, flood_type=flood,
                                recall=args.recall, recall_margin=margin if args.recall else 0,
                                recall_margin_cost=cost if args.recall else 0,
                                home_straight=args.straight)
                ev = evaluate_maps(MapPriorRule, sc, maps, pairs=pairs, seed=0, kernel=False)
                method = ("map-prior rule" + (", recall" if args.recall else "")
                          + (f", margin {margin} cost {cost}" if args.recall and margin and cost
                             else "") + (", straight-line tie-break" if args.straight else ""))
                rows.append({"split": args.split, "window": window, "style": style,
                             "size": size, "density": density, "flood": flood, "method": method,
                             "success_rate": round(ev.rate, 4), "episodes": ev.episodes})
                print(f"{method}, window {window}, {style} {size} {density} {flood}: "
                      f"{ev.rate:.3f}", flush=True)
    if args.out:
        atomic_write_csv(args.out, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
