"""The engine's objects from a :class:`~hazard_sim.scenario.Scenario`.

:mod:`hazard_sim.scenario` is the leaf declaration every engine module reads its defaults and
ranges from; this module sits above the engine and turns a scenario into its configs, its map
and its world, so the import graph has no circle (``tests/test_scenario.py`` checks it).
"""

from __future__ import annotations

from .floods import FloodConfig
from .generator import BenchmarkMap, benchmark_map, file_case
from .grid import GridMap
from .scenario import Scenario, names
from .sensors import SensorConfig
from .world import HazardWorld, Rewards


def flood_config(sc: Scenario) -> FloodConfig:
    """The flood (``0`` speed / radius: the type's default)."""
    return FloodConfig(kind=sc.flood_type, speed=sc.flood_speed or None, onset=sc.flood_onset,
                       edge=sc.flood_edge, ping_rate=sc.ping_rate,
                       max_radius=sc.max_radius or None, spread=sc.spread)


def sensor_config(sc: Scenario) -> SensorConfig:
    return SensorConfig(window=sc.window, sonar_range=sc.sonar_range, regions=sc.regions,
                        forecast=sc.forecast, station=sc.station,
                        home=sc.home, recall=sc.recall, recall_margin=sc.recall_margin,
                        recall_margin_cost=sc.recall_margin_cost, home_straight=sc.home_straight)


def reward_config(sc: Scenario) -> Rewards:
    return Rewards(**{n[len("reward_"):]: getattr(sc, n) for n in names("rewards")})


def load_map(sc: Scenario) -> BenchmarkMap:
    """The :class:`BenchmarkMap` of the scenario: benchmark map ``map_index``, or the map file
    ``map_file`` (any format, edge bands from ``safe_edge`` / ``start_edge``, checked playable:
    every pool start reaches the safe zone) with its start and safe pools and standard pairs
    (:func:`hazard_sim.generator.file_case`)."""
    if sc.map_file:
        return file_case(sc.map_file, sc.safe_edge, sc.start_edge)
    return benchmark_map(sc.size, sc.density, sc.map_index)


def world(sc: Scenario, gmap: GridMap) -> HazardWorld:
    """A world on ``gmap`` with the scenario's flood, sensors, rewards and step limit."""
    return HazardWorld(gmap, flood_config(sc), sensor_config(sc), reward_config(sc),
                       sc.steps_limit)
