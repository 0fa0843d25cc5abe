"""Every parameter of the graph's three nodes, declared once, and the params file derived
from them. No rclpy: the launch file imports this module.

* :data:`AGENT`: the agent node's parameters (:class:`~hazard_sim.scenario.Setting`).
* :data:`GRAPH`: ``{node name: settings}`` for world, station and agent; the world's and the
  station's scenario settings come from :mod:`hazard_sim.scenario`.
* :func:`params_file`: the installed ``config/relocation.yaml`` (every parameter at its
  default, with its description), via :func:`hazard_sim.scenario.params_yaml`.
* :data:`LAUNCH_ARGUMENTS`, :func:`launch_value`, :func:`unknown_arguments`: what the launch
  file ``relocation.launch.py`` declares and checks (tested here, where ``launch`` is absent).

Regenerate the committed file (a test checks it equals what this gives)::

    python -m segway_agent.nodes.declarations --write
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dataclasses import replace

from hazard_sim import runs, values
from hazard_sim.fileio import atomic_write_text
from hazard_sim.nodes.common.declarations import STATION, WORLD, node_setting, with_close_names
from hazard_sim.scenario import Setting, params_yaml

from ..policies import MEMORY

AGENT: list[Setting] = [
    node_setting("qtable", "", "Q-table file of the Insurance phase (.npz); a new value is "
                 "loaded and checked at once", zero=""),
    node_setting("boarding_ticks", 0, "ticks to take the passenger aboard in PERCEPTION",
                 "ticks", 0, 100_000),
    node_setting("astar_margin", 0, "A* safety margin around the water in the Action phase",
                 "cells", 0, 64),
    replace(runs.SEED, help="seed of the agent's tie-breaking: A*'s fallback moves and equal "
            "Q-values in Insurance", group="node", tools=()),
    replace(MEMORY, help="Insurance: " + MEMORY.help, group="node", tools=()),
    node_setting("world_timeout", 2.0, "the world is reported silent (log and phase message) "
                 "after this long without a message from it; it keeps sending its state at least "
                 "every 0.25 s", "s", 0.0, 3600.0, zero="never reported"),
]

GRAPH: dict[str, list[Setting]] = {"world": WORLD, "station": STATION, "agent": AGENT}

#: The launch file's own arguments (name: (default, description)); params_file's default is
#: filled in by the launch file (the installed config/relocation.yaml).
LAUNCH_OWN = {
    "namespace": ("", "namespace of the nodes and their topics (e.g. robot1)"),
    "params_file": ("", "ROS 2 params file for all three nodes; arguments given here override it"),
    "use_sim_time": ("false", "every node on /clock, which the world then publishes (its sim clock, monotonic)"),
    "use_rviz": ("false", "also start RViz with the installed rviz/relocation.rviz (needs rviz2)"),
}


def _launch_arguments() -> dict[str, tuple[str, Setting]]:
    """``{launch argument: (node, setting)}``: each parameter under its own name; a name two
    nodes share is ``<node>_<name>`` for the later node (the agent's ``seed``: ``agent_seed``)."""
    seen: set[str] = set()
    out = {}
    for node, settings in GRAPH.items():
        for s in settings:
            arg = s.name if s.name not in seen else f"{node}_{s.name}"
            seen.add(s.name)
            out[arg] = (node, s)
    return out


LAUNCH_ARGUMENTS = _launch_arguments()


def parse_bool(arg: str, text: str) -> bool:
    """A boolean launch argument (``use_sim_time``, ``use_rviz``): the one boolean parser,
    :func:`hazard_sim.values.parse_bool`."""
    try:
        return values.parse_bool(text, arg)
    except ValueError as exc:
        raise ValueError(f"launch argument {exc}") from None


def launch_value(arg: str, text: str):
    """A launch argument's text as its parameter's type, checked against its declaration;
    ``ValueError`` naming the argument and the value (:meth:`Setting.parse`, the parser of
    every front end)."""
    _, setting = LAUNCH_ARGUMENTS[arg]
    try:
        return setting.parse(text, where=arg)
    except ValueError as exc:
        raise ValueError(f"launch argument {exc}") from None


def launch_overrides(given: dict[str, str]) -> dict[str, dict]:
    """``{node: {parameter: value}}`` for the arguments given (non-empty)."""
    out: dict[str, dict] = {node: {} for node in GRAPH}
    for arg, (node, s) in LAUNCH_ARGUMENTS.items():
        text = given.get(arg, "")
        if text != "":
            out[node][s.name] = launch_value(arg, text)
    return out


def unknown_arguments(given) -> str | None:
    """The error text for launch arguments nobody declares (with the closest names), or None."""
    known = list(LAUNCH_ARGUMENTS) + list(LAUNCH_OWN)
    unknown = sorted(set(given) - set(known))
    if not unknown:
        return None
    return (f"unknown launch argument(s): {with_close_names(unknown, known)}; see: ros2 launch "
            "segway_agent relocation.launch.py --show-args")


def launch_description(arg: str) -> str:
    node, s = LAUNCH_ARGUMENTS[arg]
    default = str(s.default).lower() if isinstance(s.default, bool) else s.default
    return f"{node}: {s.describe()} (node default {default!r}; empty = from params_file)"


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
