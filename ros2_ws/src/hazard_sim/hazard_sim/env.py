"""Gymnasium environment over :class:`hazard_sim.world.HazardWorld`.

Registered on ``import hazard_sim``::

    import gymnasium as gym
    import hazard_sim  # noqa: F401  (registers the ids)
    env = gym.make("HazardRelocation-v0", size=64, density="dense", flood="E")
    obs, info = env.reset(seed=0)

and one id per benchmark cell, ``HazardRelocation-{32,64,128}x{..}-{sparse,dense}-{A..E}-v0``.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import render as _render
from .core import HOME_GAIN_CAP, NO_WAY
from .floods import FLOOD_TYPES, FloodConfig
from .generator import BENCHMARK_MAPS_PER_DENSITY, BENCHMARK_SIZES, DENSITIES, benchmark_map
from .grid import GridMap, check_playable
from .mapformats import load_playable
from .scenario import SETTINGS, check
from .sensors import SensorConfig
from .world import N_ACTIONS, HazardWorld, Rewards, Status

PAIR_MODES = ("benchmark", "pool", "random")


class HazardRelocationEnv(gym.Env):
    """A segway robot carries a citizen from the east side of a flooding city to the safe zone
    in the west, seeing only its own sensors.

    ## Description
    The report's hazard simulation engine: a ``size x size`` city grid (10 sparse and 10 dense
    benchmark maps per size, or your own map), one of five floods spreading in real time
    (A central ping, B top-right ping, C bottom-right ping, D linear front, E random pings).
    The agent has no position: it sees an ``8 x 8`` proximity window, four sonar ranges and the
    observation station's hazard-region vector (2 x 2 quadrants by default).

    ## Action Space
    ``Discrete(8)``: the moves to the 8 neighbouring cells, clockwise from north
    (0 N, 1 NE, 2 E, 3 SE, 4 S, 5 SW, 6 W, 7 NW). Blocked moves leave the agent in place.

    ## Observation Space
    ``Dict``:
    * ``proximity``: ``Box(0, 2, (n, n), uint8)``, 0 free, 1 obstacle/off-map, 2 hazard; the
      agent is at ``[n//2, n//2]`` (row, column), rows north to south.
    * ``sonar``: ``Box(1, R, (4,), uint8)``, cells to the nearest obstacle/edge N, E, S, W.
    * ``station``: ``Box(0, 2, (k*k,), uint8)``, per region 2 flooded, 1 flooding within the
      forecast horizon, 0 clear; regions row-major from the north-west.
    * ``home`` (only with ``SensorConfig(home=True)``): ``Box(0, [8, 15], (2,), uint8)``, the map
      prior: the first move of the way home through the window on the static map (8: none
      nearer) and how many moves nearer home it ends (``hazard_sim.core.home_plan``).

    ``info["key"]`` is the same observation as compact ``bytes`` for tabular learners.

    ## Rewards
    ``train``'s: 1 on reaching the safe zone, 0 when the citizen is lost, plus the progress
    term ``0.02 * (d(s) - d(s'))`` per step (``d``: free-path moves to the safe zone, which the
    agent does not observe); the defaults are the scenario's ``reward_*`` declarations.
    ``rewards=`` changes them (``{"progress": 0}``: the report's sparse 1-or-0 return); see
    ``hazard_sim.world.Rewards``.

    ## Starting State
    Tick 0, no water yet. The (start, safe point) pair is drawn from the map's 100 standard
    benchmark pairs (``pairs="benchmark"``), from its 1000-cell pools (``"pool"``), or from any
    open start-strip and safe cell (``"random"``). ``reset(options=...)`` takes ``map_index``,
    ``pair_index``, ``start`` and ``goal`` to fix them.

    ## Episode End
    Terminated: the agent reaches a safe-zone cell (success) or stands on a hazard cell
    (the citizen is lost). Truncated: ``max_steps`` ticks (default ``2 * (w + h)``).

    ## Arguments
    ``size`` (int, 8-1024), ``density`` (``sparse``/``dense``), ``flood`` (letter or
    ``FloodConfig``), ``flood_params`` (dict of ``FloodConfig`` fields), ``map_index`` (0-9;
    ``None`` draws one per reset), ``map`` (a ``GridMap`` or a ``.map`` file path instead of the
    benchmark), ``sensors`` (``SensorConfig`` or dict), ``rewards`` (``Rewards`` or dict),
    ``max_steps``, ``pairs``, ``render_mode`` (``ansi``/``rgb_array``), ``cell_pixels``.

    ## Registered Configurations
    ``HazardRelocation-v0`` (all arguments free) and
    ``HazardRelocation-{size}x{size}-{density}-{flood}-v0`` for sizes 32, 64, 128.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 8}

    def __init__(self, size: int = SETTINGS["size"].default,
                 density: str = SETTINGS["density"].default,
                 flood: str | FloodConfig = SETTINGS["flood_type"].default,
                 *, flood_params: dict | None = None, map_index: int | None = None,
                 map: GridMap | str | os.PathLike | None = None,
                 sensors: SensorConfig | dict | None = None, rewards: Rewards | dict | None = None,
                 max_steps: int | None = None, pairs: str = "benchmark",
                 render_mode: str | None = None, cell_pixels: int | None = None) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        if pairs not in PAIR_MODES:
            raise ValueError(f"pairs must be one of {PAIR_MODES}, got {pairs!r}")
        self.render_mode = render_mode
        self.pairs = pairs
        if isinstance(flood, FloodConfig):
            fc = flood.with_(**(flood_params or {}))
        else:
            fc = FloodConfig.from_dict({"kind": flood, **(flood_params or {})})
        self.flood = fc
        self.sensors = sensors if isinstance(sensors, SensorConfig) else \
            SensorConfig.from_dict(sensors or {})
        self.rewards = rewards if isinstance(rewards, Rewards) else Rewards.from_dict(rewards or {})
        self._max_steps = max_steps
        self._custom: GridMap | None

        if map is not None:
            self._custom = check_playable(map, "map") if isinstance(map, GridMap) \
                else load_playable(map)
            self._n_maps = 1
            if pairs != "random" and self._custom.start is None:
                self.pairs = "random"
            self.size = max(self._custom.width, self._custom.height)
            self.density = self._custom.meta.get("density", "custom")
        else:
            self._custom = None
            # the scenario's declarations: the range and choices of every other front end
            self.size, self.density = check("size", size), check("density", density)
            self._n_maps = BENCHMARK_MAPS_PER_DENSITY
        if map_index is not None:
            map_index = _index_in("map_index", map_index, self._n_maps)
        self.map_index = map_index
        self._worlds: dict[int, HazardWorld] = {}
        self._bench: dict[int, Any] = {}
        self.cell_pixels = cell_pixels
        self._current = 0
        self.world = self._world(map_index or 0)

        n, k, r = self.sensors.window, self.sensors.regions, self.sensors.sonar_range
        self.action_space = spaces.Discrete(N_ACTIONS)
        spaces_: dict[str, spaces.Space] = {
            "proximity": spaces.Box(0, 2, (n, n), np.uint8),
            "sonar": spaces.Box(1, r, (4,), np.uint8),
            "station": spaces.Box(0, 2, (k * k,), np.uint8),
        }
        if self.sensors.home:  # the map prior: (first move 0-8, gain 0-15 [moves])
            spaces_["home"] = spaces.Box(np.array([0, 0], np.uint8),
                                         np.array([NO_WAY, HOME_GAIN_CAP], np.uint8), (2,), np.uint8)
        self.observation_space = spaces.Dict(spaces_)

    # --- maps and worlds ---------------------------------------------------------------------
    def _world(self, index: int) -> HazardWorld:
        w = self._worlds.get(index)
        if w is None:
            if self._custom is not None:
                gmap = self._custom
            else:
                self._bench[index] = benchmark_map(self.size, self.density, index)
                gmap = self._bench[index].map
            w = HazardWorld(gmap, self.flood, self.sensors, self.rewards, self._max_steps)
            self._worlds[index] = w
        return w

    def _draw_pair(self, index: int, options: dict):
        start, goal = options.get("start"), options.get("goal")
        if start is not None and goal is not None:
            return start, goal
        bm = self._bench.get(index)
        rng = self.np_random
        if bm is not None and self.pairs == "benchmark":
            j = options.get("pair_index")
            if j is None:
                j = int(rng.integers(len(bm.pairs)))
            else:
                j = _index_in("pair_index", j, len(bm.pairs))
            sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
            return start or (sx, sy), goal or (gx, gy)
        if bm is not None and self.pairs == "pool":
            s = bm.start_pool[rng.integers(len(bm.start_pool))]
            g = bm.safe_pool[rng.integers(len(bm.safe_pool))]
            return start or (int(s[0]), int(s[1])), goal or (int(g[0]), int(g[1]))
        return start, goal  # the world draws what is missing

    # --- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"map_index", "pair_index", "start", "goal"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; known: map_index, pair_index, "
                             f"start, goal")
        index = options.get("map_index", self.map_index)
        if index is None:
            index = int(self.np_random.integers(self._n_maps))
        index = _index_in("map_index", index, self._n_maps)
        self._current = index
        self.world = self._world(index)
        start, goal = self._draw_pair(index, options)
        self.world.reset(self.np_random, start=start, goal=goal)
        return self._obs(), self._info()

    def step(self, action):
        if not (type(action) is int and 0 <= action < N_ACTIONS):  # fast path for plain ints
            if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
                raise ValueError(f"action must be an int in [0, {N_ACTIONS - 1}], got {action!r}")
            action = int(action)
        reward, terminated, truncated = self.world.step(action)
        return self._obs(), float(reward), terminated, truncated, self._info()

    def _obs(self) -> dict:
        w = self.world
        obs = {"proximity": w.proximity().copy(), "sonar": w.sonar().copy(),
               "station": w.station_vector().copy()}
        if self.sensors.home:
            obs["home"] = np.array(w.home_plan(), np.uint8)
        return obs

    def _info(self) -> dict:
        w = self.world
        return {"key": w.key(), "tick": w.tick, "status": w.status.name.lower(),
                "blocked": w.blocked_last, "map_index": self._current,
                "agent": w.agent, "goal": w.goal}  # agent/goal: ground truth, not observed

    def render(self):
        if self.render_mode == "ansi":
            return _render.world_ansi(self.world)
        if self.render_mode == "rgb_array":
            return _render.world_rgb(self.world, self.cell_pixels)
        return None

    @property
    def succeeded(self) -> bool:
        return self.world.status == Status.SUCCEEDED


def _index_in(name: str, value, n: int) -> int:
    """``value`` as an int in ``[0, n)``, or ``ValueError`` naming ``name`` (``2.7`` and
    ``True`` are not indices)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or not 0 <= value < n:
        raise ValueError(f"{name} must be an int in [0, {n - 1}], got {value!r}")
    return int(value)


ENV_ID = "HazardRelocation-v0"


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    entry = "hazard_sim.env:HazardRelocationEnv"
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=entry)
    for size in BENCHMARK_SIZES:
        for density in DENSITIES:
            for flood in FLOOD_TYPES:
                env_id = f"HazardRelocation-{size}x{size}-{density}-{flood}-v0"
                if env_id not in registry:
                    register(id=env_id, entry_point=entry,
                             kwargs={"size": size, "density": density, "flood": flood})


_register()
