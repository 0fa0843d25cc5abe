"""The hazard world: one agent carrying a citizen across a flooding city grid.

Time advances in *ticks*. ``reset`` is tick 0; every ``step(action)`` moves the agent one cell
(or leaves it in place when the move is blocked) and then advances the flood one tick. The ROS
world node in real-time mode calls :meth:`HazardWorld.move` and :meth:`HazardWorld.advance`
separately, on commands and on its timer.

Actions are the 8 moves of the report's 3 x 3 mask, clockwise from north
(``ACTION_NAMES``): 0 N ``(0, -1)``, 1 NE, 2 E ``(+1, 0)``, 3 SE, 4 S ``(0, +1)``, 5 SW, 6 W, 7 NW.
A move is *blocked* (the agent stays) when the target is an obstacle or off the map, or when it
is diagonal and both orthogonal neighbours it passes are obstacles (no squeezing between corners;
the rule is :func:`hazard_sim.gridgraph.move_table`).

Episode end
    success: the agent is on a safe-zone cell (``status == SUCCEEDED``).
    failure: the agent is on a hazard cell, moved into it or flooded under it (``FAILED``).
    truncation: ``max_steps`` ticks passed without either (``TIMED_OUT``); default
    ``2 * (width + height)``.

Rewards (:class:`Rewards`, all configurable; the defaults are the scenario's ``reward_*``
declarations in :mod:`hazard_sim.scenario`, so ``HazardWorld()``, the Gym env, ``train`` and
the nodes give the same reward): ``success`` (1) on reaching safety, ``failure`` (0) when the
citizen is lost, ``step`` (0) on every other step plus ``blocked`` (0) when the move was
blocked, ``timeout`` (0) on truncation, and the progress term (0.02, below). The report's
sparse reward (return 1 for a rescue, 0 otherwise, within the [0, 1] its bounded Q-learning
needs) is ``Rewards(progress=0)``. The step itself is :func:`hazard_sim.core.reward`.

``progress`` (default 0.02) adds a *progress reward* to every step: ``progress * (d(s) - d(s'))``,
where ``d`` is the length [moves] of the shortest free path from the agent's cell to the safe
zone, ignoring water. The environment computes ``d``; the agent never observes it. This is NOT
potential-based shaping when the learner discounts (gamma < 1): Ng, Harada & Russell (1999)
need ``gamma * Phi(s') - Phi(s)``, with ``Phi = 0`` at terminal states, for the optimal policy to
be unchanged. The undiscounted terms of a path sum to ``progress * (d(start) - d(end))``, but the
discounted return a learner maximises weights early progress more than late, and a death next
to the safe zone keeps the progress it earned, so the term changes what is optimal.

``progress_prior`` (default 0) is the same term on the distance the map prior reads
(``sensors.home``): ``progress_prior * (p(s) - p(s'))``, ``p`` the static ``d``, or with
``sensors.recall`` the distance with the water seen so far closed
(:func:`hazard_sim.core.recall_distance`; ``d`` again where that cuts the agent off), both
read on the distances in force before the step. A detour round water the robot has seen then
earns progress instead of costing it. A step onto a cell seen wet (always a failure: water
never recedes) reads ``p(s')`` as far away, ``4 * (width + height)``, so it also costs
``progress_prior * (far - p(s))``: a penalty for walking into known water that grows with the
map.

``potential`` (default 0) is the true potential-based shaping: ``potential_gamma * Phi(s') -
Phi(s)`` with ``Phi(s) = -potential * d(s)`` and ``Phi = 0`` at terminal states (success and
failure; a timeout is not terminal and bootstraps). Set ``potential_gamma`` to the learner's
gamma. With either term the rewards are no longer within [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import IntEnum
from functools import cached_property, lru_cache

import numpy as np

from . import core
from .config import check_known
from .floods import NEVER, FloodConfig
from .grid import HAZARD, OBSTACLE, GridMap, start_cells
from .gridgraph import (ACTION_NAMES, ACTIONS, N_ACTIONS, bfs_distance, dilate,  # noqa: F401
                        move_table, weighted_bfs_distance)
from .scenario import SETTINGS, check
from .sensors import ObservationStation, SensorConfig, region_bounds, sonar_table

UNREACHABLE_DISTANCE = 4  # x (w + h): the free-path distance [moves] a cut-off cell reads


class Status(IntEnum):
    """Where an episode stands. Values match ``hazard_msgs/EpisodeOutcome`` (and
    :mod:`hazard_sim.core`'s plain ints)."""

    RUNNING = core.RUNNING
    SUCCEEDED = core.SUCCEEDED
    FAILED = core.FAILED
    TIMED_OUT = core.TIMED_OUT


_STATUS = tuple(Status(v) for v in range(len(Status)))


def _reward_default(name: str) -> float:
    return SETTINGS["reward_" + name].default


@dataclass(frozen=True)
class Rewards:
    """Reward per event (see module docstring). Any finite floats; keep them in [0, 1] (and
    ``progress = potential = 0``) for the bounded learner. Defaults and ranges: the scenario's
    ``reward_<name>`` settings."""

    success: float = _reward_default("success")
    failure: float = _reward_default("failure")
    step: float = _reward_default("step")
    blocked: float = _reward_default("blocked")
    timeout: float = _reward_default("timeout")
    progress: float = _reward_default("progress")
    progress_prior: float = _reward_default("progress_prior")
    potential: float = _reward_default("potential")
    potential_gamma: float = _reward_default("potential_gamma")

    def __post_init__(self) -> None:
        for f in fields(self):  # ranges: hazard_sim.scenario (reward_<name>)
            object.__setattr__(self, f.name, check("reward_" + f.name, getattr(self, f.name),
                                                   f"reward {f.name}"))

    @property
    def bounded(self) -> bool:
        """True when every reward the world can give lies in [0, 1]."""
        return self.progress == 0 and self.progress_prior == 0 and self.potential == 0 and all(
            0.0 <= getattr(self, n) <= 1.0 for n in ("success", "failure", "step", "blocked", "timeout"))

    def to_dict(self) -> dict:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def terms(self) -> core.RewardTerms:
        """The rewards as the record :func:`hazard_sim.core.reward` reads."""
        return core.RewardTerms(**self.to_dict())

    @classmethod
    def from_dict(cls, data: dict) -> "Rewards":
        check_known(cls, data, "reward name")
        return cls(**data)


def zone_distance(gmap: GridMap) -> np.ndarray:
    """Moves [cells] of the shortest free path from every cell to the safe zone, ignoring water
    (the engine's moves, :mod:`hazard_sim.gridgraph`); ``inf`` for obstacles and cut-off cells.
    Read-only: one array per map layout, computed once per process (a 128x128 map's BFS takes
    0.1 s, and every world of a benchmark task is built on one of ten maps)."""
    return _zone_distance(gmap.obstacles.tobytes(), gmap.safe.tobytes(), gmap.shape)


@lru_cache(maxsize=64)
def _sonar_of(obstacles: bytes, shape: tuple[int, int], max_range: int) -> np.ndarray:
    """:func:`~hazard_sim.sensors.sonar_table`, once per map layout (read-only)."""
    t = sonar_table(np.frombuffer(obstacles, bool).reshape(shape), max_range)
    t.setflags(write=False)
    return t


@lru_cache(maxsize=64)
def _zone_distance(obstacles: bytes, safe: bytes, shape: tuple[int, int]) -> np.ndarray:
    d = bfs_distance(np.frombuffer(obstacles, bool).reshape(shape),
                     np.frombuffer(safe, bool).reshape(shape))
    d.setflags(write=False)
    return d


@lru_cache(maxsize=64)
def _padded_zone(obstacles: bytes, safe: bytes, shape: tuple[int, int], pad: int):
    """:func:`zone_distance` on the padded grid (``hazard_sim.core``), as a read-only array and
    a list: padding, and cut-off cells (``inf``), read as far away (``UNREACHABLE_DISTANCE x
    (w + h)``), not infinitely, so the reward stays finite and the map prior never heads there."""
    h, w = shape
    far = float(UNREACHABLE_DISTANCE * (w + h))
    grid = np.full((h + 2 * pad, w + 2 * pad), far)
    grid[pad:pad + h, pad:pad + w] = np.minimum(_zone_distance(obstacles, safe, shape), far)
    zd = grid.ravel()
    zd.setflags(write=False)
    return zd, zd.tolist()


def recall_zone(obstacles: np.ndarray, safe: np.ndarray, seen: np.ndarray, pad: int,
                margin: int = 0, cost: int = 0) -> np.ndarray:
    """:func:`hazard_sim.core.recall_distance` on NumPy (the same numbers): the padded zone
    distances (``float64``, flat, as :func:`_padded_zone`) with the cells ``seen`` wet
    (``bool (h, w)``) closed as well, and with ``margin`` and ``cost`` a move onto a cell
    within ``margin`` cells (Chebyshev) of one costing ``cost`` more [moves]."""
    h, w = obstacles.shape
    far = float(UNREACHABLE_DISTANCE * (w + h))
    closed = obstacles | seen
    grid = np.full((h + 2 * pad, w + 2 * pad), far)
    if margin > 0 and cost > 0 and seen.any():
        # near water: what core.recall_observe marks, the seen cells grown by margin (Chebyshev)
        near = dilate(seen, margin)
        dist = weighted_bfs_distance(closed, safe & ~closed, np.where(near, cost, 0))
    else:
        dist = bfs_distance(closed, safe & ~closed)
    grid[pad:pad + h, pad:pad + w] = np.minimum(dist, far)
    return grid.ravel()


class MapPrior:
    """The map prior's two key bytes (:func:`hazard_sim.core.home_plan`) and the distances it
    reads, from a static map, the robot's cell and its proximity windows: what
    :meth:`HazardWorld.key` appends with ``sensors.home`` (the world holds one), and what a ROS
    agent builds from its map, safe zone, pose and proximity messages. With ``recall``, call
    :meth:`observe` with every tick's window (the memory of water); :meth:`clear` (or a new
    ``MapPrior``) starts an episode. ``obstacles`` / ``safe``: ``bool (h, w)``; windows are
    ``uint8 (n, n)`` codes with the robot at ``[n//2, n//2]``; cells ``(x, y)``. ``window``: the
    side ``n`` if known now, else taken from the first window. ``margin``, ``margin_cost``,
    ``straight``: ``sensors.recall_margin``, ``recall_margin_cost``, ``home_straight``."""

    def __init__(self, obstacles: np.ndarray, safe: np.ndarray, recall: bool = False,
                 window: int | None = None, margin: int = 0, margin_cost: int = 0,
                 straight: bool = False) -> None:
        self.obstacles, self.safe = np.asarray(obstacles, bool), np.asarray(safe, bool)
        if self.obstacles.shape != self.safe.shape or self.obstacles.ndim != 2:
            raise ValueError(f"map_prior: equal 2-D map layers, got obstacles "
                             f"{self.obstacles.shape}, safe {self.safe.shape}")
        self.recall = bool(recall)
        # sensors.recall_margin / recall_margin_cost: the way home keeps off the water seen
        # (either one 0: no margin, as SensorConfig.recall_margins reads them)
        self.margin, self.margin_cost = ((int(margin), int(margin_cost)) if margin and margin_cost
                                         else (0, 0))
        self.straight = bool(straight)  # sensors.home_straight: the first move's tie-break
        self._n: int | None = None
        if window is not None:
            self._setup(int(window))

    def _setup(self, n: int) -> None:
        h, w = self.obstacles.shape
        self._n, self._pad = n, n + 1  # the world's padding
        self._W = w + 2 * self._pad
        self._far = float(UNREACHABLE_DISTANCE * (w + h))
        self._static, self._list = _padded_zone(self.obstacles.tobytes(), self.safe.tobytes(),
                                                (h, w), self._pad)
        self._seen_pad = np.zeros((h + 2 * self._pad) * self._W, np.uint8)
        self.clear()

    def clear(self) -> None:
        """Forget the water seen: a new episode."""
        if self._n is not None:
            self._seen_pad[:] = 0
            self._zone = self._static  # the distances in force: the static ones until a cell on
            self._dirty = False        # a way home is seen wet

    def _frame(self, window, cell):
        window = np.asarray(window, np.uint8)
        n = window.shape[0]
        if window.shape != (n, n) or (self._n is not None and n != self._n):
            raise ValueError(f"map_prior: a square window of one side, got {window.shape}")
        x, y = self._cell(cell)
        if self._n is None:
            self._setup(n)
        return window, n, y + self._pad - n // 2, x + self._pad - n // 2

    def _cell(self, cell) -> tuple[int, int]:
        h, w = self.obstacles.shape
        x, y = (int(v) for v in cell)
        if not (0 <= x < w and 0 <= y < h):
            raise ValueError(f"map_prior: cell {(x, y)} is off the {w}x{h} map")
        return x, y

    def observe(self, window, cell) -> None:
        """This tick's window at ``cell`` into the memory of water
        (:func:`hazard_sim.core.recall_observe`; nothing without recall). The distances are
        recomputed when next read, and only if a newly seen cell lay on a way home."""
        if not self.recall:
            return
        window, n, r, c = self._frame(window, cell)
        if core.recall_observe(window.tobytes(), self._seen_pad, self._zone, r * self._W + c,
                               self._W, n, self._far, self.margin):
            self._dirty = True

    @property
    def seen(self) -> np.ndarray:
        """``bool (h, w)``: the cells seen wet so far (a copy)."""
        h, w = self.obstacles.shape
        if self._n is None:
            return np.zeros((h, w), bool)
        p = self._pad
        return (self._seen_pad.reshape(h + 2 * p, self._W)[p:p + h, p:p + w] & 1).astype(bool)

    def distances(self, cell):
        """The padded distances [moves] to the safe zone the prior reads at ``cell``: the static
        ones, or with recall those without the water seen (:func:`recall_zone`, the numbers of
        :func:`hazard_sim.core.recall_distance`), the static ones again where the water seen
        cuts ``cell`` off. Needs the window side (``window=`` or a first window)."""
        if self._n is None:
            raise ValueError("map_prior: the window side is not known yet (pass window= or "
                             "observe a window first)")
        if not self.recall:
            return self._list
        if self._dirty:
            self._zone = recall_zone(self.obstacles, self.safe, self.seen, self._pad,
                                     self.margin, self.margin_cost)
            self._dirty = False
        x, y = self._cell(cell)
        if self._zone is self._static or self._zone[(y + self._pad) * self._W + x + self._pad] \
                >= self._far:
            return self._list  # the same numbers as a list, which home_plan reads faster
        return self._zone

    def key(self, window, cell) -> bytes:
        """The two bytes at ``cell`` seeing ``window`` (observe the window first with recall)."""
        window, n, r, c = self._frame(window, cell)
        return bytes(core.home_plan(window.tobytes(), self.distances(cell), r * self._W + c,
                                    self._W, n, self.straight))


def map_prior(obstacles: np.ndarray, safe: np.ndarray, window: np.ndarray, cell) -> bytes:
    """The map prior's two key bytes of a robot at ``cell`` ``(x, y)`` that sees the ``n x n``
    proximity ``window`` on the static map ``obstacles`` / ``safe`` (``bool (h, w)``), without
    recall: :class:`MapPrior`'s, in one call."""
    return MapPrior(obstacles, safe).key(window, cell)


class HazardWorld:
    """The simulation core: a map, a flood, the agent and its sensors. No ROS, no Gymnasium.

    Build once per map and flood, then ``reset`` per episode. Observations are views into the
    world's own arrays: copy them to keep them past the next step.
    """

    def __init__(self, gmap: GridMap, flood: FloodConfig | None = None,
                 sensors: SensorConfig | None = None, rewards: Rewards | None = None,
                 max_steps: int | None = None) -> None:
        self.map = gmap
        self.flood = flood if flood is not None else FloodConfig()
        self.sensors = sensors if sensors is not None else SensorConfig()
        self.rewards = rewards if rewards is not None else Rewards()
        h, w = gmap.shape
        if max_steps is None:
            max_steps = 2 * (w + h)
        self.max_steps = check("max_steps", max_steps)
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1 [ticks], got {max_steps!r}")

        n = self.sensors.window
        self._n = n
        self._half = n // 2
        p = self._pad = n + 1
        self._W = w + 2 * p
        static = np.full((h + 2 * p, w + 2 * p), OBSTACLE, np.uint8)
        static[p:p + h, p:p + w] = gmap.codes()
        self._static_code = static
        self._code = static.copy()
        self._code_flat = self._code.reshape(-1)
        self._interior = self._code[p:p + h, p:p + w]
        blocked = np.ones(static.shape, bool)
        blocked[p:p + h, p:p + w] = gmap.obstacles
        # per padded cell and action: whether the move is allowed (the one move rule)
        self._allowed = bytearray(move_table(blocked).tobytes())
        safe = np.zeros_like(static)
        safe[p:p + h, p:p + w] = gmap.safe
        self._safe = bytearray(safe.tobytes())
        yy, xx = np.mgrid[:h, :w]
        self._pad_index = ((yy + p) * self._W + (xx + p)).ravel()
        self._sonar = _sonar_of(gmap.obstacles.tobytes(), gmap.shape, self.sensors.sonar_range)
        # per action: dx, dy, padded-index step
        self._moves = tuple((dx, dy, dy * self._W + dx) for dx, dy in ACTIONS)
        self._steps = tuple(d for _, _, d in self._moves)
        self._terms = self.rewards.terms()
        self.station = ObservationStation(gmap.shape, self.sensors.regions, self.sensors.forecast)
        self._use_station = self.sensors.station
        self._nn = n * n
        self._kk = self.station.k ** 2 if self._use_station else 0
        self._key_buf = bytearray(self._nn + 4 + self._kk)  # key()'s, without the prior's 2
        self._start_cells = self._default_start_cells()
        self._zone_dist: list[float] | None = None
        self._shaping = bool(self.rewards.progress or self.rewards.potential
                             or self.rewards.progress_prior)
        self._home = bool(self.sensors.home)
        if self._shaping or self._home:
            self._zone, self._zone_dist = _padded_zone(gmap.obstacles.tobytes(),
                                                       gmap.safe.tobytes(), gmap.shape, p)
        # the map prior and its memory of water (sensors.home / recall)
        self._prior = (MapPrior(gmap.obstacles, gmap.safe, self.sensors.recall, n,
                                *self.sensors.recall_margins, straight=self.sensors.home_straight)
                       if self._home else None)
        self._safe_cells = np.argwhere(gmap.safe)[:, ::-1]
        self.arrival = np.full(gmap.shape, NEVER, np.int32)
        self.tick = 0
        self.status = Status.RUNNING
        self.blocked_last = False
        self._x = self._y = -1
        self._i = -1
        self.goal = (-1, -1)
        self._ends: list[int] = []
        self._order_pad = np.empty(0, np.int64)
        self._field_cached = False
        self._flood_cache: dict = {}  # per map and flood: what episodes share (see FloodConfig.arrival)
        self._view: core.WorldView | None = None

    @cached_property
    def _sonar_bytes(self) -> list[bytes]:
        """Each cell's 4 sonar bytes, for :meth:`key` (built on its first call)."""
        return [row.tobytes() for row in self._sonar.reshape(-1, 4)]

    # --- episode -----------------------------------------------------------------------------
    def _default_start_cells(self) -> np.ndarray:
        # the open cells of the start band that can reach the safe zone (grid.start_cells)
        return start_cells(self.map)

    def reset(self, rng: np.random.Generator | int | None = None, start=None, goal=None,
              arrival: np.ndarray | None = None) -> None:
        """Start an episode at tick 0.

        rng: generator (or seed) for the flood's randomness and for any cell not given.
        start: the agent's cell; default the map's ``R`` cell, else a random open cell of the
        right-hand strip. goal: the safe point a planner heads for (any safe-zone cell counts as
        success); default a random safe cell. arrival: a precomputed arrival field to reuse.
        """
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        gm = self.map
        if start is None:
            start = gm.start if gm.start is not None else \
                tuple(int(v) for v in self._start_cells[rng.integers(len(self._start_cells))])
        start = gm.check_free(start, "start")
        if gm.safe[start[1], start[0]]:
            raise ValueError(f"start {start} is in the safe zone")
        if goal is None:
            goal = tuple(int(v) for v in self._safe_cells[rng.integers(len(self._safe_cells))])
        goal = gm.check_free(goal, "goal")
        if not gm.safe[goal[1], goal[0]]:
            raise ValueError(f"goal {goal} is not a safe-zone cell")

        if arrival is not None:
            if arrival.shape != gm.shape:
                raise ValueError(f"arrival field has shape {arrival.shape}, expected {gm.shape}")
            self._prepare_field(np.asarray(arrival, np.int32))
        elif self.flood.kind == "E" or self._field_cached is not True:
            # A-D depend on nothing random: compute once per world, reuse every episode
            self._prepare_field(self.flood_field(rng))
            self._field_cached = self.flood.kind != "E"
        np.copyto(self._code, self._static_code)
        self._code_flat[self._order_pad[: self._ends[0]]] = HAZARD

        self.tick = 0
        self.status = Status.RUNNING
        self.blocked_last = False
        self._x, self._y = start
        self._i = (start[1] + self._pad) * self._W + start[0] + self._pad
        self.goal = goal
        if self.arrival[start[1], start[0]] <= 0:  # pragma: no cover - check_free refuses it
            raise ValueError(f"start {start} is flooded at tick 0")
        if self._prior is not None and self._prior.recall:
            self._prior.clear()
            self._prior.observe(self.proximity(), (self._x, self._y))

    def flood_field(self, rng: np.random.Generator | None) -> np.ndarray:
        """This world's arrival field for one episode, ``int32 (h, w)``, drawn from ``rng`` as
        :meth:`reset` draws it (flood E: its pings up to ``max_steps``; A-D draw nothing)."""
        return self.flood.arrival(self.map, rng, horizon=self.max_steps, cache=self._flood_cache)

    def flood_draws(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Flood E's random draws for one episode, ``(counts, cells)``
        (:meth:`~hazard_sim.floods.FloodConfig.ping_draws`), the same numbers
        :meth:`flood_field` draws from ``rng`` first."""
        return self.flood.ping_draws(self.map, rng, self.max_steps, self._flood_cache)

    def view(self) -> core.WorldView:
        """The world's arrays and limits as a :class:`hazard_sim.core.WorldView` (built on the
        first call; the arrays share this world's memory: read only)."""
        if self._view is None:
            h, w = self.map.shape
            p, k = self._pad, self.station.k
            region = np.full(self._static_code.shape, -1, np.int64)
            for r, (r0, r1) in enumerate(region_bounds(h, k)):
                for c, (c0, c1) in enumerate(region_bounds(w, k)):
                    region[p + r0:p + r1, p + c0:p + c1] = r * k + c
            shaping = self._shaping
            zone = self._zone if self._zone_dist is not None else np.zeros(0, np.float64)
            self._view = core.WorldView(
                width=w, height=h, W=self._W, pad=p, window=self._n, half=self._half,
                static=self._static_code.reshape(-1),
                allowed=np.frombuffer(self._allowed, np.uint8),
                safe=np.frombuffer(self._safe, np.uint8), sonar=self._sonar.reshape(-1),
                zone=zone, shaping=shaping,
                rewards=self._terms,
                steps=np.array(self._steps, np.int64),
                dx=np.array([m[0] for m in self._moves], np.int64),
                dy=np.array([m[1] for m in self._moves], np.int64),
                max_steps=int(self.max_steps), region=region.reshape(-1), regions=k * k,
                forecast=int(self.station.forecast), use_station=bool(self._use_station),
                onset=int(self.flood.onset), home=self._home)
        return self._view

    def _prepare_field(self, arrival: np.ndarray) -> None:
        """Index the cells by arrival tick, so a tick floods its cells in one assignment."""
        self.arrival = arrival
        self._field_cached = False
        flat = arrival.ravel()
        finite = np.flatnonzero(flat <= self.max_steps)
        keys = flat[finite]
        if self.max_steps < 65535:
            keys = keys.astype(np.uint16)  # numpy's stable sort is a radix sort for 16-bit keys
        order = finite[np.argsort(keys, kind="stable")]
        self._ends = np.searchsorted(flat[order], np.arange(self.max_steps + 2), side="right").tolist()
        self._order_pad = self._pad_index[order]
        self.station.prepare(arrival)

    @property
    def agent(self) -> tuple[int, int]:
        """The agent's cell ``(x, y)``."""
        return (self._x, self._y)

    @property
    def done(self) -> bool:
        return self.status != Status.RUNNING

    # --- dynamics ----------------------------------------------------------------------------
    def move(self, action: int) -> bool:
        """Move the agent (no tick) and update ``status``. Returns whether the agent moved.
        ``action`` is an int in [0, 7] (``ACTIONS``); anything else is a ``ValueError``."""
        if self.status != Status.RUNNING:
            raise RuntimeError(f"the episode is over ({self.status.name}); call reset()")
        try:  # one comparison on the hot path; -1 would otherwise index from the end
            if not 0 <= action < 8:
                raise IndexError
            dx, dy, _ = self._moves[action]
        except (IndexError, TypeError):
            raise ValueError(f"action must be an int in [0, {N_ACTIONS - 1}] (0 N, 1 NE, ... "
                             f"7 NW), got {action!r}") from None
        i, blocked = core.move(self._allowed, self._steps, self._i, action)
        self.blocked_last = blocked
        if not blocked:
            self._i = i
            self._x += dx
            self._y += dy
        st = core.status_after_move(self._safe[i], self._code_flat[i] == HAZARD)
        if st != core.RUNNING:
            self.status = _STATUS[st]
        return not blocked

    def advance(self) -> None:
        """Advance the flood one tick and update ``status`` (flooded under the agent, timeout).
        After the episode has ended it still floods, for display, but changes nothing else."""
        t = self.tick = self.tick + 1
        ends = self._ends
        if t < len(ends):
            s, e = ends[t - 1], ends[t]
            if e > s:
                self._code_flat[self._order_pad[s:e]] = HAZARD
        if self.status == Status.RUNNING:
            self.status = _STATUS[core.status_after_tick(
                core.RUNNING, self._code_flat[self._i] == HAZARD, t, self.max_steps)]
        if self._prior is not None and self._prior.recall:  # this tick's window into its memory
            self._prior.observe(self.proximity(), (self._x, self._y))

    def _prior_zone(self):
        """The distances [moves] the map prior reads now (:meth:`MapPrior.distances`; the static
        zone distances without ``sensors.home``)."""
        if self._prior is None:
            return self._zone_dist
        return self._prior.distances((self._x, self._y))

    def step(self, action: int) -> tuple[float, bool, bool]:
        """Move, then advance one tick. Returns ``(reward, terminated, truncated)``."""
        i0 = self._i
        # the distances the map prior reads now, before the move (progress_prior's)
        zp = self._prior_zone() if self._terms.progress_prior != 0.0 else None
        self.move(action)
        self.advance()
        st = self.status
        zd = self._zone_dist
        if not self._shaping or zd is None:
            r = core.reward(self._terms, st, self.blocked_last, False, 0.0, 0.0)
        elif zp is None:
            r = core.reward(self._terms, st, self.blocked_last, True, zd[i0], zd[self._i])
        else:
            r = core.reward(self._terms, st, self.blocked_last, True, zd[i0], zd[self._i],
                            zp[i0], zp[self._i])
        return r, st == Status.SUCCEEDED or st == Status.FAILED, st == Status.TIMED_OUT

    # --- sensors -----------------------------------------------------------------------------
    def proximity(self) -> np.ndarray:
        """The proximity window ``F``, ``uint8 (n, n)`` (a view: copy to keep)."""
        r = self._y + self._pad - self._half
        c = self._x + self._pad - self._half
        return self._code[r:r + self._n, c:c + self._n]

    def sonar(self) -> np.ndarray:
        """Sonar ranges N, E, S, W [cells], ``uint8 (4,)`` (a view: copy to keep)."""
        return self._sonar[self._y, self._x]

    def station_vector(self) -> np.ndarray:
        """The observation station's hazard-region vector, ``uint8 (k*k,)`` (read-only)."""
        return self.station.vector(self.tick)

    def key(self) -> bytes:
        """The partial observation E = (F, S, station) as compact bytes, for tabular learners,
        written by :func:`hazard_sim.core.observation_key` (as the kernel writes it): ``n*n``
        window codes (:meth:`proximity`), 4 sonar ranges, ``k*k`` region codes
        (``sensors.key_size``). With ``sensors.station`` false, the report's E = (F, S): no
        region codes. With ``sensors.home``, 2 more bytes: the map prior, :meth:`home_plan`."""
        r = self._y + self._pad - self._half
        c = self._x + self._pad - self._half
        win = self._code[r:r + self._n, c:c + self._n].tobytes()
        buf = self._key_buf
        buf[:self._nn] = win
        core.observation_key(buf, self._nn, self._sonar_bytes[self._y * self.map.width + self._x],
                             0, self.station.vector_bytes(self.tick) if self._use_station else b"",
                             self._kk)
        if self._home:
            return bytes(buf) + bytes(self._plan(win, r, c))
        return bytes(buf)

    def _plan(self, win: bytes, r: int, c: int) -> tuple[int, int]:
        """:func:`hazard_sim.core.home_plan` of the window ``win`` whose north-west cell is
        padded ``(r, c)``, on the distances the prior reads now."""
        return core.home_plan(win, self._prior_zone(), r * self._W + c, self._W, self._n,
                              self.sensors.home_straight)

    def home_plan(self) -> tuple[int, int]:
        """The map prior at the robot now (:func:`hazard_sim.core.home_plan`): ``(first move,
        gain [moves])`` of the way home through the proximity window on the static map.
        Needs ``sensors.home`` or a shaping reward (the zone distances)."""
        if self._zone_dist is None:
            raise ValueError("home_plan needs the zone distances: sensors.home or a shaping reward")
        r = self._y + self._pad - self._half
        c = self._x + self._pad - self._half
        return self._plan(self._code[r:r + self._n, c:c + self._n].tobytes(), r, c)

    def hazard_mask(self) -> np.ndarray:
        """``bool (h, w)``: cells that are hazard now."""
        return self._interior == HAZARD

    def codes(self) -> np.ndarray:
        """``uint8 (h, w)`` cell codes now (a view: copy to keep)."""
        return self._interior
