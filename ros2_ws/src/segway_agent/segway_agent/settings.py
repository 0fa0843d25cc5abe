"""Searched settings per map size and density: the tools' defaults for each cell group.

A settings file (``tune`` writes one group per search as ``best.json``; the shipped
``data/tuned-settings.json`` holds every group) is JSON: ``format``
``"hazard-relocation-settings"``, ``version`` 1, and ``groups``, each with ``size``,
``density``, ``learner_config`` (a :class:`~segway_agent.learners.LearnerConfig`) and
``rewards`` (scenario reward settings, e.g. ``reward_progress``), plus free-form records of the
search. ``train`` and ``benchmark`` apply the group of the cell they train on unless told
``--settings none``; an option given on the command line always wins over the group's value.
The groups were searched on validation pairs only (see ``tune``), never on the standard pairs
the results are scored on.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import replace
from pathlib import Path

from .learners import LearnerConfig
from .training import TrainConfig

NONE = "none"  # --settings none: the global defaults only

FORMAT = "hazard-relocation-settings"
DEFAULT_SETTINGS = Path(__file__).resolve().parent / "data" / "tuned-settings.json"
# Q-learning's own searched groups (tune --learner q); only cli.premise reads them
Q_SETTINGS = DEFAULT_SETTINGS.with_name("tuned-settings-q.json")


def _learner_dests(cls=LearnerConfig, prefix: str = "") -> dict[str, tuple[str, ...]]:
    """Command-line ``dest`` of every learner field -> its path in the config (the naming of
    :mod:`segway_agent.cli.options`: a nested dataclass's fields take its ``prefix``)."""
    out = {}
    for f in dataclasses.fields(cls):
        default = getattr(cls(), f.name)
        if dataclasses.is_dataclass(default):
            sub = _learner_dests(type(default), f.metadata.get("prefix", f.name))
            out.update({d: (f.name, *path) for d, path in sub.items()})
        else:
            out[f"{prefix}_{f.name}" if prefix else f.name] = (f.name,)
    return out


LEARNER_DESTS = _learner_dests()


def load_settings(path: str | Path) -> dict[tuple[int, str], dict]:
    """``{(size, density): {"learner_config": LearnerConfig, "rewards": {...}}}`` (``none``:
    no groups); a malformed file is a ``SchemaError`` (a ``ValueError``) naming it and the
    field (:class:`segway_agent.schemas.SettingsFile`: every learner field present, rewards
    only ``reward_*`` settings in their declared ranges, ``version`` 1)."""
    if str(path) == NONE:
        return {}
    from hazard_sim.schemas import read_json

    from .schemas import load_settings_doc
    return load_settings_doc(read_json(path, "settings file"), str(path)).cells()


def apply_settings(cfg: TrainConfig, groups: dict | None, explicit=frozenset(),
                   cell: tuple[int, str] | None = None) -> TrainConfig:
    """``cfg`` with the learner settings and rewards of its cell group (``cell`` = (size,
    density); default the scenario's), except those named in ``explicit`` (command-line
    ``dest`` names: the user's values stay). No such group: ``cfg`` unchanged."""
    key = cell if cell is not None else (cfg.scenario.size, cfg.scenario.density)
    g = (groups or {}).get(key)
    if g is None:
        return cfg
    lc = g["learner_config"]
    for dest, path in LEARNER_DESTS.items():
        if dest in explicit:
            lc = _set(lc, path, _get(cfg.learner_config, path))
    rewards = {k: v for k, v in g["rewards"].items() if k not in explicit}
    return replace(cfg, learner_config=lc, scenario=cfg.scenario.with_(**rewards))


def group_for_maps(groups: dict | None, cases) -> tuple[tuple[int, str] | None, str | None]:
    """The settings group for a map set of files (``cases``: their ``BenchmarkMap`` s) and a
    note saying which one and why, or ``None`` when a group covers them exactly. The density is
    the one nearest the maps' mean obstacle fraction; the size the group's nearest to the maps'
    longest side (by ratio: 256 takes 128's), among the groups of that density (any density if
    it has none). No groups at all: ``(None, note)``."""
    import math

    sides = sorted({max(c.map.shape) for c in cases})
    frac = sum(c.map.obstacle_fraction() for c in cases) / len(cases)
    from hazard_sim.generator import DENSITIES
    density = min(DENSITIES, key=lambda d: (abs(DENSITIES[d] - frac), d))
    side = sides[-1]
    what = (f"{'x'.join(map(str, (side, side)))} maps" if len(sides) == 1
            else f"maps of sides {', '.join(map(str, sides))}")
    if not groups:
        return None, f"no settings group for {what}: the global defaults"
    keys = [k for k in groups if k[1] == density] or list(groups)
    key = min(keys, key=lambda k: (abs(math.log2(k[0] / side)), k[0], k[1]))
    if key == (side, density) and len(sides) == 1:
        return key, None
    return key, (f"no settings group covers {what}; using the {key[0]} {key[1]} group (nearest "
                 f"size; {density} from the maps' {frac:.0%} obstacles)")


def _get(obj, path):
    for name in path:
        obj = getattr(obj, name)
    return obj


def _set(obj, path, value):
    if len(path) == 1:
        return replace(obj, **{path[0]: value})
    return replace(obj, **{path[0]: _set(getattr(obj, path[0]), path[1:], value)})


def merge_files(paths) -> dict:
    """One settings document with the groups of ``paths`` (a later file's group replaces an
    earlier one of the same size and density), groups sorted by density, then size."""
    groups: dict = {}
    for p in paths:
        load_settings(p)  # validated
        for g in json.loads(Path(p).read_text())["groups"]:
            groups[(g["density"], int(g["size"]))] = g
    return {"format": FORMAT, "version": 1,
            "groups": [groups[k] for k in sorted(groups, key=lambda k: (k[0] != "sparse", k))]}


def main(argv: list[str] | None = None) -> int:
    """``python -m segway_agent.settings OUT IN [IN ...]``: merge settings files into ``OUT``."""
    import argparse
    import sys

    from hazard_sim.fileio import atomic_write_text

    ap = argparse.ArgumentParser(prog="python -m segway_agent.settings", description=main.__doc__)
    ap.add_argument("out", type=Path)
    ap.add_argument("inputs", type=Path, nargs="+")
    args = ap.parse_args(argv)
    try:
        doc = merge_files(args.inputs)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out}: " + ", ".join(f"{g['size']} {g['density']}" for g in doc["groups"]))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
