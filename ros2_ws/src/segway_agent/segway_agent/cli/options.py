"""Command-line options derived from the settings' own declarations, shared by the tools.

Scenario options come from :mod:`hazard_sim.scenario` (``--flood-type``, ``--flood-speed``, ...);
learner options from the declarations of :class:`~segway_agent.learners.LearnerConfig`'s
fields (``LEARNER_SETTINGS``; the epsilon schedule's as ``--eps-decay`` ...); run options
(``--seed``, ``--maps``, ``--iterations``, ``--epoch``, ``--pairs``) from
:mod:`hazard_sim.runs`. Nothing is typed twice: a new field is a new option.
"""

from __future__ import annotations

import argparse
from typing import Any

from hazard_sim import scenario
from hazard_sim.generator import PAIRS_PER_MAP
from hazard_sim.scenario import Scenario

from ..learners import LEARNER_SETTINGS, LearnerConfig
from ..policies import MEMORY

# training plays the benchmark maps given by --maps, or the map set of --map-file (several
# files); a single map index is for the world node, the demo and the Gymnasium env
TRAINING_SKIP = ("map_index",)
MANY = ("map_file",)  # --map-file FILE [FILE ...]: args.map_files
MAX_PAIRS = PAIRS_PER_MAP  # standard pairs per benchmark map (--pairs, --eval-pairs)


def add_memory_argument(ap: argparse.ArgumentParser, help: str, tool: str = "") -> None:
    """``--memory`` [steps]: a learned policy's loop-breaking memory, the declaration
    ``policies.MEMORY`` (the agent node's ``memory`` parameter): its range, and its default for
    ``tool``."""
    ap.add_argument("--memory", type=scenario.setting_type(MEMORY),
                    default=MEMORY.default_for(tool), help=help)


def add_kernel_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--no-kernel", action="store_true",
                    help="play episodes in the Python reference loops instead of the compiled "
                         "kernel (same results, 10x or more slower; HAZARD_KERNEL=0 does the same)")


def kernel_of(args: argparse.Namespace) -> bool | None:
    """``False`` with ``--no-kernel``; else ``None``: the kernel where it applies."""
    return False if getattr(args, "no_kernel", False) else None


def add_scenario_arguments(ap: argparse.ArgumentParser, skip=TRAINING_SKIP, defaults=None) -> None:
    scenario.add_arguments(ap, skip=skip, defaults=defaults, many=MANY)


def map_files_of(args: argparse.Namespace) -> tuple[str, ...]:
    """The ``--map-file`` files (a map set; empty: the benchmark maps)."""
    return tuple(str(f) for f in getattr(args, "map_files", None) or ())


def check_map_options(args: argparse.Namespace) -> None:
    """``--maps`` (benchmark indices) and ``--map-file`` (the maps themselves) exclude each
    other: refused in one line rather than one silently ignored."""
    from hazard_sim.clierrors import CliError
    explicit: frozenset[str] = getattr(args, "explicit", frozenset())
    if map_files_of(args) and "maps" in explicit:
        raise CliError("--maps picks benchmark maps; with --map-file the files are the maps "
                       "(drop one of the two)")


def map_set_of(args: argparse.Namespace, sc: Scenario) -> list:
    """The ``--map-file`` files as :class:`~hazard_sim.generator.BenchmarkMap` s (edge bands per
    ``--safe-edge`` / ``--start-edge``); a bad file is one ``MapFormatError`` naming it."""
    from hazard_sim.generator import file_cases
    check_map_options(args)
    return file_cases(map_files_of(args), sc.safe_edge, sc.start_edge)


def settings_cell(groups: dict, cases, quiet: bool = False):
    """The settings group (size, density) for a map set of files; prints the note that says
    which group is used when none covers the maps' size exactly (standard error)."""
    import sys

    from ..settings import group_for_maps
    key, note = group_for_maps(groups, cases)
    if note and not quiet:
        print(f"note: {note}", file=sys.stderr)
    return key


def scenario_of(args: argparse.Namespace, base: Scenario | None = None) -> Scenario:
    return scenario.from_args(args, base)


def add_learner_arguments(ap: argparse.ArgumentParser, default: LearnerConfig) -> None:
    """One option per learner setting (:data:`~segway_agent.learners.LEARNER_SETTINGS`: name,
    range, help), its default the field of ``default`` (the tool's config)."""
    from ..settings import LEARNER_DESTS, _get
    g = ap.add_argument_group("learner")
    for dest, path in LEARNER_DESTS.items():
        s = LEARNER_SETTINGS[dest]
        value = _get(default, path)
        kw: dict[str, Any] = {"dest": dest, "default": value,
                              "help": f"{s.describe()} (default {value})".replace("%", "%%")}
        if s.kind is bool:
            kw["action"] = argparse.BooleanOptionalAction
        elif s.choices:
            kw["choices"] = s.choices
        else:
            kw.update(type=scenario.setting_type(s), metavar=s.kind.__name__.upper())
        g.add_argument(s.flag, **kw)


def learner_config_of(args: argparse.Namespace, default: LearnerConfig) -> LearnerConfig:
    """The learner config the parsed options describe (each field from its option)."""
    from ..settings import LEARNER_DESTS, _set
    lc = default
    for dest, path in LEARNER_DESTS.items():
        lc = _set(lc, path, getattr(args, dest))
    return lc
