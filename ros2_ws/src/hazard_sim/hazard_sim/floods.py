"""The five flood types, each computed once per episode as a per-cell *arrival-time field*.

``arrival[y, x]`` is the first tick at which cell ``(x, y)`` is hazard; the cell is hazard at
every tick ``t >= arrival[y, x]`` (water never recedes). :data:`NEVER` marks cells that never
flood: obstacles, the safe zone, and cells the flood does not reach. Initial ``#`` cells of the
map have arrival 0. Tick 0 is the reset; the first flooded tick of a flood with onset ``o`` is
``o + 1``. Because the field is known up front, a tick costs nothing but a look-up, and the
observation station and planners can read forecasts from the same field.

Types (the report's letters); speeds in cells per tick:

=====  ==========================  ======================================  ===============
type   what                        geometry                                default speed
=====  ==========================  ======================================  ===============
``A``  central ping                disc around the map centre              ``dr = 0.25``
``B``  top-right ping              disc around cell ``(w-1, 0)``           ``dr = 0.5``
``C``  bottom-right ping           disc around cell ``(w-1, h-1)``         ``dr = 0.5``
``D``  linear (vertical) front     straight front from ``edge`` (right)    ``dd = 0.5``
``E``  random pings                Poisson(``ping_rate``) new pings per    ``dr = 0.25``,
                                   tick at random open cells, each a disc  ``ping_rate = 0.05``,
                                   up to ``max_radius``                    ``max_radius = n/8``
=====  ==========================  ======================================  ===============

A ping born at tick ``b`` covers the cells at distance ``d <= dr * (t - b)`` of its centre at
tick ``t`` (its centre floods at ``b``); for A-C, ``b = onset + 1``. The front covers the cells
whose distance from the edge column (0 for the edge column itself) is ``d < dd * (t - onset)``.
The map centre is cell ``(w // 2, h // 2)``.

``spread="euclidean"`` (the report's engine) measures ``d`` as the straight-line distance:
water passes under obstacles. ``spread="geodesic"`` measures the shortest 8-connected path
through open cells (diagonal steps sqrt(2), no squeezing between two diagonal obstacles), so water
flows around buildings and is held back by them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .config import check_known
from .grid import GridMap
from .gridgraph import dijkstra
from .scenario import DEFAULT_SPEED, EDGES, FLOOD_TYPES, SETTINGS, SPREADS, check  # noqa: F401

NEVER = np.iinfo(np.int32).max
_EPS = 1e-9


@dataclass(frozen=True)
class FloodConfig:
    """Parameters of one flood. ``None`` fields take the per-type defaults above.

    speed: dr (pings) or dd (front) [cells/tick], > 0.
    onset: ticks of calm after reset before the water starts [ticks], >= 0.
    edge: where the D front enters: right (default, the agent's side), left, top or bottom.
    ping_rate: E only, mean number of new pings per tick (Poisson) [1/tick], >= 0.
    max_radius: largest radius a ping reaches [cells]; default unbounded for A-C, n/8 for E.
    spread: ``euclidean`` or ``geodesic`` (water goes around obstacles).
    """

    kind: str = SETTINGS["flood_type"].default
    speed: float | None = None
    onset: int = SETTINGS["flood_onset"].default
    edge: str = SETTINGS["flood_edge"].default
    ping_rate: float = SETTINGS["ping_rate"].default
    max_radius: float | None = None
    spread: str = SETTINGS["spread"].default

    def __post_init__(self) -> None:
        # ranges, units and choices: hazard_sim.scenario (one declaration per setting)
        kind = self.kind.upper() if isinstance(self.kind, str) else self.kind
        kind = check("flood_type", kind, "flood type")
        object.__setattr__(self, "kind", kind)
        speed = DEFAULT_SPEED[kind] if self.speed is None else self.speed
        speed = check("flood_speed", speed, "flood speed")
        if speed <= 0:
            raise ValueError(f"flood speed must be > 0 [cells/tick], got {speed!r}")
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "onset", check("flood_onset", self.onset, "flood onset"))
        check("flood_edge", self.edge, "flood edge")
        object.__setattr__(self, "ping_rate", check("ping_rate", self.ping_rate))
        if self.max_radius is not None and self.max_radius != math.inf:  # inf: unbounded
            object.__setattr__(self, "max_radius", check("max_radius", self.max_radius))
        check("spread", self.spread)

    @classmethod
    def from_dict(cls, data: dict) -> "FloodConfig":
        """Build from a plain dict (a config file); unknown keys are an error naming them."""
        check_known(cls, data, "flood parameter")
        return cls(**data)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def with_(self, **changes) -> "FloodConfig":
        return replace(self, **changes)

    def radius_cap(self, gmap: GridMap) -> float:
        if self.max_radius is not None:
            return float(self.max_radius)
        return max(2.0, min(gmap.width, gmap.height) / 8) if self.kind == "E" else math.inf

    # --- the field -------------------------------------------------------------------------------
    def arrival(self, gmap: GridMap, rng: np.random.Generator | None = None,
                horizon: int = 1000, cache: dict | None = None) -> np.ndarray:
        """The arrival-time field, ``int32 (h, w)``. ``rng`` draws E's pings for ticks
        ``1 .. horizon``; A-D use no randomness. ``cache``: a dict kept by the caller for this
        map and flood (what does not change between episodes is computed once)."""
        h, w = gmap.shape
        cache = {} if cache is None else cache
        open_ = cache.get("open")
        if open_ is None:
            open_ = cache["open"] = ~(gmap.obstacles | gmap.safe)
        if self.kind == "D":
            dist = _edge_distance(self.edge, h, w)
            if self.spread == "geodesic":
                src = dist == 0
                seeds = [(int(x), int(y), 0.0) for y, x in np.argwhere(src & open_)]
                dist = _geodesic(open_, seeds)
            t = self.onset + np.floor(dist / self.speed + _EPS) + 1
        else:
            pings = self.pings(gmap, rng, horizon, cache)
            cap = self.radius_cap(gmap)
            if self.spread == "euclidean" and math.isfinite(cap):
                return self._stencil_field(gmap, pings, cap, open_, cache)
            t = np.full((h, w), np.inf)
            if self.spread == "geodesic" and math.isinf(cap) and len(pings) > 1:
                # unbounded pings of one speed: one multi-source Dijkstra on birth * speed + d
                seeds = [(x, y, d0 + born * self.speed) for cx, cy, born in pings
                         for x, y, d0 in _seed_cells(open_, cx, cy)]
                t = np.ceil(_geodesic(open_, seeds) / self.speed - _EPS)
                pings = []
            for (cx, cy, born) in pings:
                # work inside the ping's bounding box (the whole map when unbounded)
                r = int(math.ceil(cap)) + 1 if math.isfinite(cap) else max(h, w)
                y0, y1 = max(0, cy - r), min(h, cy + r + 1)
                x0, x1 = max(0, cx - r), min(w, cx + r + 1)
                if self.spread == "geodesic":
                    d = _geodesic(open_, _seed_cells(open_, cx, cy), limit=cap)[y0:y1, x0:x1]
                else:
                    yy, xx = np.ogrid[y0:y1, x0:x1]
                    d = np.sqrt((xx - cx) ** 2.0 + (yy - cy) ** 2.0)
                d = np.where(d <= cap + _EPS, d, np.inf)
                box = t[y0:y1, x0:x1]
                np.minimum(box, born + np.ceil(d / self.speed - _EPS), out=box)
        t[~open_] = np.inf
        out = np.where(np.isfinite(t), np.minimum(t, NEVER - 1), NEVER).astype(np.int32)
        out[gmap.hazard] = 0
        return out

    def _stencil_field(self, gmap: GridMap, pings, cap: float, open_: np.ndarray,
                       cache: dict) -> np.ndarray:
        """Bounded Euclidean pings (E's default): stamp one precomputed integer disc per ping,
        so an episode's field costs O(pings * disc) plus two passes over the map."""
        h, w = gmap.shape
        r = int(math.floor(cap + _EPS))
        big = np.int32(2**30)
        stencil = cache.get("stencil")
        if stencil is None:
            stencil = cache["stencil"] = disc_stencil(cap, float(self.speed or 0.0))
            cache["closed"] = ~open_
        t = np.full((h, w), big, np.int32)
        for cx, cy, born in pings:
            y0, y1, x0, x1 = max(0, cy - r), min(h, cy + r + 1), max(0, cx - r), min(w, cx + r + 1)
            box = t[y0:y1, x0:x1]
            part = stencil[y0 - cy + r:y1 - cy + r, x0 - cx + r:x1 - cx + r]
            np.minimum(box, part + born, out=box)
        t[t >= big] = NEVER
        t[cache["closed"]] = NEVER
        t[gmap.hazard] = 0
        return t

    def pings(self, gmap: GridMap, rng: np.random.Generator | None, horizon: int,
              cache: dict | None = None):
        """The ping centres ``(x, y, birth tick)``: one for A-C, Poisson-many for E."""
        h, w = gmap.shape
        if self.kind == "A":
            return [(w // 2, h // 2, self.onset + 1)]
        if self.kind == "B":
            return [(w - 1, 0, self.onset + 1)]
        if self.kind == "C":
            return [(w - 1, h - 1, self.onset + 1)]
        if rng is None:
            raise ValueError("flood type E needs a random generator (rng) for its pings")
        counts, cells = self.ping_draws(gmap, rng, horizon, cache)
        births = np.repeat(np.arange(self.onset + 1, self.onset + 1 + len(counts)), counts)
        return [(int(c % w), int(c // w), int(b)) for c, b in zip(cells.tolist(), births.tolist())]

    def ping_draws(self, gmap: GridMap, rng: np.random.Generator, horizon: int,
                   cache: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Flood E's random draws: ``counts[k]`` new pings at tick ``onset + 1 + k`` (Poisson,
        ticks up to ``horizon``), then their centres as flat cell indices ``y * w + x``
        (uniform over the open cells), in birth order. :meth:`pings` and the compiled kernel
        both read them."""
        cache = {} if cache is None else cache
        cand = cache.get("candidates")
        if cand is None:
            cand = cache["candidates"] = np.flatnonzero(~(gmap.obstacles | gmap.safe).ravel())
        counts = rng.poisson(self.ping_rate, size=max(0, horizon - self.onset))
        cells = cand[rng.integers(0, len(cand), size=int(counts.sum()))]
        return counts, cells


def disc_stencil(cap: float, speed: float) -> np.ndarray:
    """``int32 (2r+1, 2r+1)``, ``r = floor(cap)``: the ticks after its birth at which a bounded
    Euclidean ping reaches each offset ``(dy, dx)`` from its centre (``2**30``: never)."""
    r = int(math.floor(cap + _EPS))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    d = np.hypot(xx, yy)
    return np.where(d <= cap + _EPS, np.ceil(d / speed - _EPS), 2**30).astype(np.int32)


def _edge_distance(edge: str, h: int, w: int) -> np.ndarray:
    yy, xx = np.mgrid[:h, :w]
    return {"right": w - 1 - xx, "left": xx, "top": yy, "bottom": h - 1 - yy}[edge].astype(float)


def _seed_cells(open_: np.ndarray, cx: int, cy: int):
    """The geodesic source for a ping centre: the centre if open, else the nearest open cells,
    each with its straight-line offset."""
    if open_[cy, cx]:
        return [(cx, cy, 0.0)]
    cells = np.argwhere(open_)
    if len(cells) == 0:
        return []
    d = np.hypot(cells[:, 1] - cx, cells[:, 0] - cy)
    best = d.min()
    return [(int(x), int(y), float(dd)) for (y, x), dd in zip(cells, d) if dd <= best + _EPS]


def _geodesic(open_: np.ndarray, sources, limit: float = math.inf) -> np.ndarray:
    """Path length from ``sources`` ``(x, y, d0)`` through open cells over the engine's moves
    (:func:`hazard_sim.gridgraph.dijkstra`: diagonal steps sqrt(2), no squeezing between two
    closed cells). inf where unreached or beyond ``limit``."""
    return dijkstra(~np.asarray(open_, bool), sources, limit, _EPS)
