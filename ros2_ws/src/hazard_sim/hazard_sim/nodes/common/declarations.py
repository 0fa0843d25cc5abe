"""The parameters of the world and station nodes, as :class:`~hazard_sim.scenario.Setting`
declarations (name, default, unit, range, help). No rclpy: the launch file and the params-file
generator import this module too.

The scenario settings (map, flood, sensors, episode limit) come from :mod:`hazard_sim.scenario`
unchanged: same names, defaults, ranges and descriptions as the command-line tools. The world
declares every scenario setting but the station's own (``regions``, ``forecast``); rewards do
not matter to a world that only plays the episode. The rest are the nodes' own settings.
"""

from __future__ import annotations

import difflib
from typing import Iterable

from dataclasses import replace

from ... import runs
from ...scenario import Setting, ros_parameters


def with_close_names(unknown: Iterable[str], known: Iterable[str]) -> str:
    """``'flod_type' (did you mean 'flood_type'?), 'x'``: the unknown names, each with the
    closest known one if any (the parameter and launch-argument typo messages)."""
    known = list(known)
    hints = []
    for u in unknown:
        close = difflib.get_close_matches(u, known, n=1)
        hints.append(f"{u!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    return ", ".join(hints)


def node_setting(name: str, default, help: str, unit: str = "", low=None, high=None,
                 choices=None, zero: str = "", tools=()) -> Setting:
    """A node's own parameter, declared like a scenario setting (group ``node``); ``tools``:
    a tool's other default and why (the demo's ``tick_rate``), see ``Setting.tools``."""
    return Setting(name=name, kind=type(default), default=default, help=help, group="node",
                   unit=unit, low=low, high=high,
                   choices=tuple(choices) if choices is not None else None, zero=zero,
                   tools=tuple(tools))


STATION_OWN = ("regions", "forecast")
# whether the robot's key holds the station vector (or the map prior) is a fact of its Q-table (the agent reads
# it from the file); the world and the station publish the same either way
KEY_ONLY = ("station", "home", "recall", "recall_margin", "recall_margin_cost", "home_straight")

#: The world node: the scenario (less the station's settings and the rewards) and its own.
WORLD: list[Setting] = ros_parameters(("map", "flood", "sensors", "episode"),
                                      skip=STATION_OWN + KEY_ONLY) + [
    replace(runs.SEED, help="seed of the flood draws and of a pair drawn at random",
            group="node"),  # the demo's default seed is declared there, with its reason
    node_setting("pair_index", 0, "standard (start, safe point) pair of the benchmark map (or "
                 "of the map_file)",
                 low=-1, high=99, zero="pair 0; -1 = drawn from the seed"),
    node_setting("lockstep", False, "advance exactly one tick per command of the controller "
                 "(deterministic) instead of tick_rate ticks per second"),
    # 2 Hz: the default episode (30 ticks) lasts 15 s, so a typed `ros2 topic pub --once`
    # (0.9-3.5 s to land) fails the sensors in the episode it was typed in
    node_setting("tick_rate", 2.0, "real-time mode: ticks per second (also the sim clock's step "
                 "1 / tick_rate)", "Hz", 0.1, 10000.0,
                 tools=(("demo", 10.0, "the demo is watched, not typed at: a --realtime run "
                         "shows 10 ticks per second"),)),
    node_setting("controller", "agent", "the node whose cmd_move drives the robot (relative to "
                 "the world's namespace, or absolute); the world holds the robot at the start "
                 "until it answers; '' = any publisher"),
    node_setting("loop", True, "start the next episode loop_delay seconds after one ends "
                 "(same scenario), so the graph keeps running"),
    node_setting("loop_delay", 3.0, "pause between the end of an episode and the next (loop)",
                 "s", 0.0, 3600.0),
    node_setting("publish_clock", False, "publish /clock (the world's sim clock, monotonic for "
                 "the node's life) for use_sim_time:=true; /clock is global: one publisher per "
                 "ROS_DOMAIN_ID"),
    node_setting("frame_id", "map", "frame of the grids, poses and paths (not empty)"),
    node_setting("resolution", 1.0, "cell size", "m", 0.001, 1000.0),
]

#: The observation station: its two scenario settings and its rate.
STATION: list[Setting] = ros_parameters(("sensors",), skip=("window", "sonar_range") + KEY_ONLY) + [
    node_setting("rate", 10.0, "re-broadcast rate of the latest region vector", "Hz", 0.1,
                 1000.0),
]
assert [s.name for s in STATION[:2]] == list(STATION_OWN)
