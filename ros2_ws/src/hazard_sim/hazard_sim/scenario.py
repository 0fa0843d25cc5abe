"""Every scenario setting, declared once: name, default, unit, range and help.

A *scenario* is what an episode is played on: the map (a benchmark map or a file), the flood,
the sensors, the episode limit and the rewards. :class:`Scenario` is one frozen dataclass whose
fields carry their declaration (:class:`Setting`, in the field's metadata). Everything else is
derived from it, so a new field appears everywhere at once:

* the engine's own configs take their defaults from it and validate against it
  (:func:`check`): ``FloodConfig``, ``SensorConfig``, ``Rewards`` and ``HazardWorld``'s
  ``max_steps``; :mod:`hazard_sim.build` makes them (and the map and world) from a scenario;
* command-line options of ``train`` / ``evaluate`` / ``benchmark`` / ``demo`` and the engine CLI
  (:func:`add_arguments`, :func:`from_args`): ``--flood-speed`` is the field ``flood_speed``;
* ROS 2 parameters of the nodes (:func:`ros_parameters`: name, default, description, range),
  the launch file's arguments and the installed params YAML (:func:`params_yaml`).

Numbers that mean "the default" are ``0`` (``flood_speed``, ``max_radius``, ``max_steps``),
because a ROS parameter has no ``None``: one convention for every entry point. This module
imports nothing from the engine, only the value parser :mod:`hazard_sim.values` (both leaves of
the import graph), so every engine module may import it. Run settings (seed, maps, ...) are
declared the same way in :mod:`hazard_sim.runs`.
"""

from __future__ import annotations

import argparse
import math
import numbers
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from typing import Any, Iterable, Mapping

from . import values

# Names the rest of the engine shares (one declaration each).
FLOOD_TYPES = {"A": "central ping", "B": "top-right ping", "C": "bottom-right ping",
               "D": "linear front", "E": "random pings"}
DEFAULT_SPEED = {"A": 0.25, "B": 0.5, "C": 0.5, "D": 0.5, "E": 0.25}  # [cells/tick]
EDGES = ("right", "left", "top", "bottom")
MAP_EDGES = ("west", "east", "north", "south")  # a map file's safe and start bands
# settings added after results were cached: left out of to_dict() at their defaults, so a
# configuration's record (and every cached result's signature) stays what it was
LATER_SETTINGS = ("safe_edge", "start_edge", "home", "recall", "reward_progress_prior",
                  "recall_margin", "recall_margin_cost", "home_straight")
SPREADS = ("euclidean", "geodesic")
DENSITY_NAMES = ("sparse", "dense")
GROUPS = ("map", "flood", "sensors", "episode", "rewards")


def default_edge(width: int) -> int:
    """Width [cells] of the safe strip (left) and the start strip (right) of a map."""
    return max(2, width // 16)


@dataclass(frozen=True)
class Setting:
    """The declaration of one setting.

    kind: ``int``, ``float``, ``str`` or ``bool``. low/high: inclusive range (numbers; either
    end ``None`` = open-ended, ``low_open``: ``low`` itself excluded). choices: allowed strings.
    zero: what ``0`` stands for (a "use the default" sentinel). many: the value is a tuple of
    one or more such values (``--maps 0 3``). group: where it belongs (:data:`GROUPS`, or
    ``learner``, ``run``, ``node``); help text and unit are shown by every front end.
    tools: ``((tool, default, why), ...)``: a tool whose default differs from ``default``, and
    why; :meth:`default_for` is the only way a tool takes another default.
    """

    name: str
    kind: type
    default: Any
    help: str
    group: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    zero: str = ""
    low_open: bool = False
    many: bool = False
    tools: tuple[tuple[str, Any, str], ...] = ()

    def __post_init__(self) -> None:
        for tool, value, why in self.tools:
            if not why.strip():
                raise ValueError(f"{self.name}: the {tool} default {value!r} needs its reason")
            self.check(value, f"{self.name} ({tool} default)")
        self.check(self.default)

    @property
    def flag(self) -> str:
        """The command-line option: ``flood_speed`` -> ``--flood-speed``."""
        return "--" + self.name.replace("_", "-")

    def default_for(self, tool: str) -> Any:
        """The default ``tool`` uses: its declared one (see ``tools``), else ``default``."""
        return next((value for t, value, _ in self.tools if t == tool), self.default)

    def _range(self) -> str:
        if self.low is not None and self.high is not None:
            return f"{'(' if self.low_open else '['}{_fmt(self.low)}, {_fmt(self.high)}]"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {_fmt(self.low)}"
        if self.high is not None:
            return f"<= {_fmt(self.high)}"
        return ""

    def describe(self) -> str:
        """One line for ``--help``, ``ros2 param describe`` and the launch file."""
        text = self.help + (f" [{self.unit}]" if self.unit else "")
        if self.choices:
            text += f"; one of {', '.join(self.choices)}"
        elif self.low is not None and self.high is not None and not self.low_open:
            text += f"; {_fmt(self.low)}-{_fmt(self.high)}"
        elif self._range():
            text += f"; {self._range()}"
        if self.zero:
            text += f"; 0 = {self.zero}"
        return text

    def parse(self, text: str, where: str = "") -> Any:
        """A value given as text (a command-line option, a launch argument, a ROS parameter
        string) as the setting's kind, checked (:meth:`check`); ``ValueError`` naming
        ``where`` (default the setting). The one parser: :func:`hazard_sim.values.parse`."""
        return self.check(values.parse(self.kind, text, where or self.name, self.unit), where)

    def check(self, value: Any, where: str = "") -> Any:
        """``value`` converted to the setting's type, or ``ValueError`` naming the setting, the
        value, the unit and the range (``many``: a non-empty tuple of such values)."""
        if self.many:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__") or not value:
                raise ValueError(f"{where or self.name} must be one or more values, got {value!r}")
            return tuple(self._check_one(v, where) for v in value)
        return self._check_one(value, where)

    def _check_one(self, value: Any, where: str = "") -> Any:
        label = where or self.name
        unit = f" [{self.unit}]" if self.unit else ""
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"{label} must be true or false, got {value!r}")
            return value
        if self.kind is str:
            if not isinstance(value, str):
                raise ValueError(f"{label} must be a string, got {value!r}")
            if self.choices is not None and value not in self.choices:
                raise ValueError(f"{label} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        try:  # an int beyond a float (10**400) is out of any range, not an OverflowError
            number = float(value) if isinstance(value, numbers.Real) else math.nan
        except OverflowError:
            number = math.inf
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
                (self.kind is int and math.isfinite(number) and not number.is_integer()):
            want = "an integer" if self.kind is int else "a number"
            raise ValueError(f"{label} must be {want}{unit}, got {_show(value)}")
        below = self.low is not None and (number <= self.low if self.low_open else number < self.low)
        above = self.high is not None and number > self.high
        if not math.isfinite(number) or below or above:
            if self.low is not None and self.high is not None:
                where_ = f"in {self._range()}"
            else:
                where_ = self._range() or "finite"
            raise ValueError(f"{label} must be {where_}{unit}, got {_show(value)}")
        return int(number) if self.kind is int else number


def _show(v: Any) -> str:
    """``repr(v)``, a huge int shortened to its first digits and its length."""
    text = repr(v)
    return text if len(text) <= 30 else f"{text[:12]}... ({len(text)} characters)"


def _fmt(v: float | None) -> str:
    return "" if v is None else (f"{int(v)}" if float(v).is_integer() else f"{v:g}")


def _s(default, help: str, group: str, unit: str = "", low=None, high=None, choices=None,
       zero: str = ""):
    """A dataclass field carrying its :class:`Setting` (the name is filled in below)."""
    meta = {"setting": dict(kind=type(default), default=default, help=help, group=group,
                            unit=unit, low=low, high=high,
                            choices=tuple(choices) if choices is not None else None, zero=zero)}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Scenario:
    """What an episode is played on. Every field is a :class:`Setting`; see ``SETTINGS``."""

    OMITTED_AT_DEFAULT = LATER_SETTINGS  # not a field (no annotation): see hazard_sim.schemas

    # map
    size: int = _s(32, "benchmark map side", "map", "cells", 8, 1024)
    density: str = _s("sparse", "benchmark map density", "map", choices=DENSITY_NAMES)
    map_index: int = _s(0, "benchmark map index", "map", low=0, high=9)
    map_file: str = _s("", "a map file to play instead of a benchmark map: the project's text "
                       "format, MovingAI .map or ROS map_server .yaml ('' = benchmark)", "map")
    safe_edge: str = _s("west", "map file without a safe zone: the edge whose band is the safe "
                        "zone", "map", choices=MAP_EDGES)
    start_edge: str = _s("east", "map file: the edge whose band the starts are drawn from", "map",
                         choices=MAP_EDGES)
    # flood
    flood_type: str = _s("A", "flood type: A central, B top-right, C bottom-right ping, "
                         "D linear front, E random pings", "flood", choices=tuple(FLOOD_TYPES))
    flood_speed: float = _s(0.0, "flood speed: ping radius growth dr or front speed dd", "flood",
                            "cells/tick", 0.0, 100.0,
                            zero="the type's default (A 0.25, B 0.5, C 0.5, D 0.5, E 0.25)")
    flood_onset: int = _s(0, "calm ticks after reset before the water starts", "flood", "ticks",
                          0, 10_000_000)
    flood_edge: str = _s("right", "edge the D front enters from", "flood", choices=EDGES)
    ping_rate: float = _s(0.05, "E: mean new pings per tick (Poisson)", "flood", "pings/tick",
                          0.0, 100.0)
    max_radius: float = _s(0.0, "largest ping radius", "flood", "cells", 0.0, 10_000.0,
                           zero="unbounded for A-C, n/8 for E")
    spread: str = _s("euclidean", "how water spreads: euclidean (under obstacles, the report's) "
                     "or geodesic (around them)", "flood", choices=SPREADS)
    # sensors
    window: int = _s(8, "proximity window side", "sensors", "cells", 1, 64)
    sonar_range: int = _s(8, "sonar range cap", "sensors", "cells", 1, 255)
    regions: int = _s(2, "observation station regions per side (k x k)", "sensors", low=1, high=64)
    forecast: int = _s(8, "observation station forecast horizon", "sensors", "ticks", 0, 10_000_000)
    station: bool = _s(False, "the observation station's region vector is part of the robot's "
                       "key (default false: the report's E = (F, S), proximity window and sonar "
                       "only; true: the project's addition, the station vector too)", "sensors")
    home: bool = _s(False, "the map prior is part of the robot's key: the first move and gain "
                    "of the way home through the proximity window on the robot's static map "
                    "(hazard_sim.core.home_plan; default false: the report's E = (F, S); true: "
                    "the shipped Insurance policy's key, the project's addition)", "sensors")
    recall: bool = _s(False, "the map prior remembers the water the proximity window has shown "
                      "this episode (water never recedes) and plans home on the static map "
                      "without it (hazard_sim.core.recall_distance; needs home; default false)",
                      "sensors")
    recall_margin: int = _s(0, "with recall, the way home keeps off the water seen: a move onto a "
                            "cell within this many cells of it costs recall_margin_cost more "
                            "(water keeps spreading; hazard_sim.core.recall_distance)",
                            "sensors", "cells", 0, 16, zero="no margin")
    # bounded: a weighted distance of 4 * (width + height) or more reads as cut off (the
    # prior then falls back to the static distances), so a large cost would hide ways home
    recall_margin_cost: int = _s(0, "extra cost of a move onto a cell within recall_margin of "
                                 "water seen", "sensors", "moves", 0, 20, zero="no margin")
    home_straight: bool = _s(False, "true: the map prior's first move is, among the first steps "
                             "of all the shortest ways to its target in the window, the one "
                             "ending nearest the target in straight-line (Euclidean) distance "
                             "(hazard_sim.core.straight_first; needs home); false: the search "
                             "order's, orthogonal moves first", "sensors")
    # episode
    max_steps: int = _s(0, "episode step limit", "episode", "ticks", 0, 10_000_000,
                        zero="2 * (width + height)")
    # rewards (the training defaults; see Rewards for what each one is)
    reward_success: float = _s(1.0, "reward for reaching the safe zone", "rewards", low=-1e6, high=1e6)
    reward_failure: float = _s(0.0, "reward when the citizen is lost", "rewards", low=-1e6, high=1e6)
    reward_step: float = _s(0.0, "reward on every other step", "rewards", low=-1e6, high=1e6)
    reward_blocked: float = _s(0.0, "extra reward when a move is blocked", "rewards", low=-1e6,
                               high=1e6)
    reward_timeout: float = _s(0.0, "reward when the step limit is reached", "rewards", low=-1e6,
                               high=1e6)
    reward_progress: float = _s(0.02, "progress reward w * (d(s) - d(s')) per step, d = free-path "
                                "distance to the safe zone, which the robot does not observe; NOT "
                                "potential-based when gamma < 1 (0 = the report's sparse reward)",
                                "rewards", "1/cell", -1e6, 1e6)
    reward_progress_prior: float = _s(0.0, "progress reward w * (p(s) - p(s')) per step, p = the "
                                      "distance to the safe zone the map prior reads (the static "
                                      "one, or with recall the one without the water seen, "
                                      "hazard_sim.core.recall_distance); as reward_progress, "
                                      "training only (0 = off)", "rewards", "1/cell", -1e6, 1e6)
    reward_potential: float = _s(0.0, "potential-based shaping weight w (Ng et al. 1999): "
                                 "gamma * Phi(s') - Phi(s) per step with Phi = -w * d and Phi = 0 "
                                 "at terminal states; leaves the optimal policy unchanged (0 = off)",
                                 "rewards", "1/cell", -1e6, 1e6)
    reward_potential_gamma: float = _s(0.95, "the gamma of the potential-based shaping term (must "
                                       "equal the learner's discount)", "rewards", low=0.0, high=1.0)

    def __post_init__(self) -> None:
        for s in SETTINGS.values():
            object.__setattr__(self, s.name, s.check(getattr(self, s.name)))

    @property
    def steps_limit(self) -> int | None:
        """``max_steps`` for :class:`HazardWorld` (``None`` = its default)."""
        return self.max_steps or None

    # --- plain data ----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = asdict(self)
        for name in LATER_SETTINGS:
            if d[name] == SETTINGS[name].default:
                del d[name]
        return d

    @classmethod
    def from_dict(cls, data: Mapping) -> "Scenario":
        unknown = sorted(set(data) - set(SETTINGS))
        if unknown:
            raise ValueError(f"unknown scenario setting(s) {unknown}; known: {sorted(SETTINGS)}")
        return cls(**data)

    def with_(self, **changes) -> "Scenario":
        return replace(self, **changes)


SETTINGS: dict[str, Setting] = {
    f.name: Setting(name=f.name, **f.metadata["setting"]) for f in fields(Scenario)}
assert all(f.default is not MISSING for f in fields(Scenario))


def names(group: str) -> list[str]:
    """The settings of one group, in declaration order."""
    if group not in GROUPS:
        raise ValueError(f"group must be one of {GROUPS}, got {group!r}")
    return [n for n, s in SETTINGS.items() if s.group == group]


def check(name: str, value: Any, where: str = "") -> Any:
    """Validate ``value`` against setting ``name`` (see :meth:`Setting.check`)."""
    return SETTINGS[name].check(value, where)


# --- command line --------------------------------------------------------------------------------
def _bool(text: str) -> bool:
    """A boolean for argparse (``type=``): :func:`hazard_sim.values.parse_bool`."""
    try:
        return values.parse_bool(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("value ")) from None


def arg_type(name: str):
    """An argparse ``type=`` for setting ``name``: parses the text as the setting's kind and
    checks its range, so a bad value is argparse's own one-line
    ``error: argument --flood-speed: must be in [0, 100] [cells/tick], got -1.0`` (exit 2)."""
    return setting_type(SETTINGS[name])


def setting_type(s: Setting):
    """An argparse ``type=`` for any declaration ``s`` (scenario, run, learner): the one value
    parser (:meth:`Setting.parse`), the message without the name argparse already gives."""
    if s.kind is bool:
        return _bool

    def parse(text: str):
        try:
            value = values.parse(s.kind, text, s.name, s.unit)
            return s._check_one(value) if s.many else s.check(value)
        except ValueError as exc:  # "<name> must be ...": argparse already names the option
            raise argparse.ArgumentTypeError(str(exc).removeprefix(s.name + " ")) from None

    parse.__name__ = s.kind.__name__
    return parse


def add_arguments(parser: argparse.ArgumentParser, groups: Iterable[str] = GROUPS,
                  skip: Iterable[str] = (), defaults: Mapping[str, Any] | None = None,
                  many: Iterable[str] = ()) -> None:
    """Add one ``--option`` per setting of ``groups`` (less ``skip``), in argument groups.
    ``defaults`` overrides a default for this tool (shown in ``--help``). A setting in ``many``
    takes one or more values (``--map-file a.map b.yaml``) into ``<name>s`` (a list, default
    empty), which :func:`from_args` leaves to the tool (a map set, not one scenario)."""
    skip, defaults, many = set(skip), dict(defaults or {}), set(many)
    for group in groups:
        g = parser.add_argument_group(f"scenario: {group}")
        for name in names(group):
            if name in skip:
                continue
            s = SETTINGS[name]
            default = defaults.get(name, s.default)
            kw: dict[str, Any] = {"dest": name, "default": default,
                                  "help": s.describe() + f" (default {default!r})".replace("'", "")}
            if name in many:
                kw.update(dest=name + "s", default=[], nargs="+", type=arg_type(name),
                          metavar=name.split("_")[-1].upper(),
                          help=s.describe() + "; several at once form a map set")
            elif s.kind is bool:
                kw.update(type=_bool, metavar="BOOL")
            elif s.choices:
                kw.update(choices=s.choices)
            else:
                kw.update(type=arg_type(name), metavar=s.kind.__name__.upper())
            g.add_argument(s.flag, **kw)


def from_args(args: argparse.Namespace, base: Scenario | None = None) -> Scenario:
    """The scenario the parsed options describe (settings not on the command line from
    ``base``)."""
    base = base if base is not None else Scenario()
    given = {n: getattr(args, n) for n in SETTINGS if hasattr(args, n)}
    return replace(base, **given)


# --- ROS 2 ----------------------------------------------------------------------------------------
def ros_parameters(groups: Iterable[str] = GROUPS, skip: Iterable[str] = ()) -> list[Setting]:
    """The settings a node declares as parameters (same name, default, range, description).
    The node turns each into an ``rcl_interfaces`` descriptor; this module imports no ROS."""
    skip = set(skip)
    return [SETTINGS[n] for g in groups for n in names(g) if n not in skip]


def params_yaml(nodes: Mapping[str, Iterable[tuple[str, Any, str]]]) -> str:
    """A ROS 2 params file: ``{node: [(name, default, description), ...]}`` under
    ``/**`` wildcards, with each description as a comment above the value."""
    import json
    lines = ["# Parameters of the hazard-relocation graph, generated from hazard_sim.scenario",
             "# and the nodes' own declarations. Pass it as: params_file:=<this file> (launch)",
             "# or --ros-args --params-file <this file> (ros2 run).", ""]
    for node, params in nodes.items():
        lines += [f"/**/{node}:", "  ros__parameters:"]
        for name, default, desc in params:
            lines.append(f"    # {desc}")
            lines.append(f"    {name}: {json.dumps(default)}")
        lines.append("")
    return "\n".join(lines)
