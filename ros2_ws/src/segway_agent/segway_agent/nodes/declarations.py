"""Every parameter of the graph's three nodes, declared once, and the params file derived
from them. No rclpy: the launch file imports this module.

* :data:`AGENT`: the agent node's parameters (:class:`~hazard_sim.scenario.Setting`).
* :data:`GRAPH`: ``{node name: settings}`` for world, station and agent; the world's and the
  station's scenario settings come from :mod:`hazard_sim.scenario`.
* :func:`params_file`: the installed ``config/relocation.yaml`` (every parameter at its
  default, with its description), via :func:`hazard_sim.scenario.params_yaml`.

Regenerate the committed file (a test checks it equals what this gives)::

    python -m segway_agent.nodes.declarations --write
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hazard_sim.fileio import atomic_write_text
from hazard_sim.nodes.common.declarations import STATION, WORLD, node_setting
from hazard_sim.scenario import Setting, params_yaml

AGENT: list[Setting] = [
    node_setting("qtable", "", "Q-table file of the Insurance phase (.npz); a new value is "
                 "loaded and checked at once", zero=""),
    node_setting("boarding_ticks", 0, "ticks to take the passenger aboard in PERCEPTION",
                 "ticks", 0, 100_000),
    node_setting("astar_margin", 0, "A* safety margin around the water in the Action phase",
                 "cells", 0, 64),
    node_setting("seed", 0, "seed of the agent's tie-breaking: A*'s fallback moves and equal "
                 "Q-values in Insurance", low=0, high=2**31 - 1),
]

GRAPH: dict[str, list[Setting]] = {"world": WORLD, "station": STATION, "agent": AGENT}

PARAMS_FILE = Path(__file__).resolve().parents[2] / "config" / "relocation.yaml"


def params_file() -> str:
    """The params YAML of the whole graph, every parameter at its node's default."""
    return params_yaml({node: [(s.name, s.default, s.describe()) for s in settings]
                        for node, settings in GRAPH.items()})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Print, write or check the graph's params file.")
    ap.add_argument("--write", action="store_true", help=f"write {PARAMS_FILE}")
    ap.add_argument("--check", action="store_true", help="exit 1 if the file differs")
    args = ap.parse_args(argv)
    text = params_file()
    if args.write:
        atomic_write_text(PARAMS_FILE, text)
        print(f"wrote {PARAMS_FILE}")
    elif args.check:
        if not PARAMS_FILE.exists() or PARAMS_FILE.read_text() != text:
            print(f"{PARAMS_FILE} is out of date: run python -m segway_agent.nodes.declarations "
                  f"--write", file=sys.stderr)
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
