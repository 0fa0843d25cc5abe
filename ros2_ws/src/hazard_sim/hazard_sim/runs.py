"""Every run and evaluation setting, declared once like the scenario's: seed, maps, training
iterations and epoch, evaluation pairs.

Each is a :class:`~hazard_sim.scenario.Setting` (default, unit, range, help). The tools' options
(``--seed``, ``--maps``, ``--iterations``, ``--epoch``, ``--pairs``; :func:`add_argument`), the
world node's ``seed`` parameter, ``TrainConfig`` and ``evaluate`` take their defaults and ranges
from here. A tool whose default differs says so in the declaration, with the reason
(``Setting.tools``: the engine's ``figure`` draws seed 3, the demo plays seed 1); no tool types
its own default. A leaf of the import graph (the declarations only).
"""

from __future__ import annotations

import argparse
from typing import Any

from .scenario import SETTINGS as SCENARIO, Setting, setting_type

MAX_SEED = 2**31 - 1  # the reset service's and every node's range; numpy takes any int >= 0
_LAST_MAP = SCENARIO["map_index"].high
assert _LAST_MAP is not None
MAPS_PER_DENSITY = int(_LAST_MAP) + 1  # benchmark maps of a size and density
PAIRS_PER_MAP = 100  # standard (start, safe point) pairs of a benchmark map

SEED = Setting(
    "seed", int, 0, "seed of the run's random draws: training, the episodes' floods and pairs, "
    "a generated map", "run", low=0, high=MAX_SEED,
    tools=(("figure", 3, "docs/floods.png, the engine page's picture of the five floods, is "
            "drawn with seed 3 (the command in docs/engine.md gives no --seed)"),
           ("demo", 1, "the documented demo run (docs/demo.gif, docs/insurance-transfer.md: "
            "sensors failing at tick 12, success at tick 31) is seed 1's episode")))
SEEDS = Setting(
    "seeds", int, (SEED.default,), "training seeds: every learned method trains once per seed",
    "run", low=0, high=MAX_SEED, many=True,
    tools=(("premise", (0, 1, 2), "the overestimation bias is a mean over three training seeds "
            "(docs/insurance-transfer/premise.csv was made with them)"),))
MAPS = Setting(
    "maps", int, tuple(range(MAPS_PER_DENSITY)), "benchmark map indices (of the size and "
    "density; not with --map-file)", "run", low=0, high=MAPS_PER_DENSITY - 1, many=True)
ITERATIONS = Setting(
    "iterations", int, 1000, "training iterations, each one episode per map (the report's 1000)",
    "run", low=1,
    tools=(("tune", 300, "a trial trains from scratch once per flood of --floods, so a search "
            "trains trials x floods times: the shipped searches (docs/sweeps.md) used 300"),
           ("transfer", 50, "transfer train plays each fresh training map this many episodes "
            "per flood in its block: 24 blocks x 8 maps x 5 floods x 50 = 48,000 episodes, the "
            "shipped Insurance policy (docs/insurance-transfer.md)")))
EPOCH = Setting(
    "epoch", int, 50, "iterations per epoch, one point of the convergence curve (the report's "
    "50)", "run", low=1)
PAIRS = Setting(
    "pairs", int, PAIRS_PER_MAP, "(start, safe point) pairs per map to evaluate", "run", low=1,
    high=PAIRS_PER_MAP,
    tools=(("tune", 20, "tune scores every trial on validation pairs, once per map and flood: "
            "the shipped searches (docs/sweeps.md) used 20 per map"),
           ("flood_speed", 50, "the study plays every flood x speed x method: half the standard "
            "pairs per map by default (docs/flood-speed was made with --pairs 20)"),
           ("premise", 20, "docs/insurance-transfer/premise.csv, made with the defaults, was "
            "measured on 20 standard pairs per map"),
           ("transfer", 20, "transfer score plays 20 pairs on each of 10 maps per cell: 200 "
            "episodes, the docs/insurance-transfer/ tables")))
EVAL_PAIRS = Setting(
    "eval_pairs", int, PAIRS.default, "standard pairs per map for the final greedy evaluation",
    "run", low=0, high=PAIRS.high, zero="skip")

RUN: dict[str, Setting] = {
    s.name: s for s in (SEED, SEEDS, MAPS, ITERATIONS, EPOCH, PAIRS, EVAL_PAIRS)}


def add_argument(parser: argparse.ArgumentParser | Any, s: Setting, tool: str = "",
                 help: str = "", **kw: Any) -> None:
    """``--<name>`` for setting ``s``: its type and range, its default for ``tool``
    (:meth:`Setting.default_for`) and ``help`` (default: the declaration's own). ``kw`` goes to
    argparse (``default=None`` for "from another option", ``dest=``)."""
    default = kw.pop("default", s.default_for(tool))
    shown = " ".join(map(str, default)) if s.many and default is not None else default
    text = (help or s.describe()) + ("" if default is None else f" (default {shown})")
    kw = {"type": setting_type(s), "default": list(default) if s.many and default is not None
          else default, "help": text.replace("%", "%%"), "metavar": s.kind.__name__.upper(),
          **kw}
    if s.many:
        kw.setdefault("nargs", "+")
    parser.add_argument(s.flag, **kw)
