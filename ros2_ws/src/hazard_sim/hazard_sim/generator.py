"""Seeded city maps and the report's standard benchmark.

A generated map is a city: rectangular *buildings* (blocks of ``@``) separated by streets at least
one cell wide, plus scattered *debris* (single obstacle cells) that may narrow or block a street.

============  =====================  ==================  =====================================
density       obstacle fraction      building sides      debris (share of the obstacle budget)
============  =====================  ==================  =====================================
``sparse``    0.12 (+-0.02)          2 .. max(3, n/8)    20 %
``dense``     0.30 (+-0.03)          2 .. max(3, n/8)    20 %
============  =====================  ==================  =====================================

(``n`` = the smaller side.) The ``edge`` leftmost columns are the safe zone (``S``) and the
``edge`` rightmost columns are the start side, with ``edge = max(2, width // 16)`` by default;
neither strip gets buildings, and the safe zone is open ground (debris may fall on the
start strip). Free cells that the streets cannot reach
(courtyards walled in by debris) are filled in, so **every free cell is 4-connected to every
other**: any start cell has a free path to the safe zone, before the flood.

The benchmark (:func:`benchmark_suite`): per size 10 sparse + 10 dense maps from fixed seeds, and
per map a pool of 1000 start cells on the right strip, 1000 safe-point cells in the safe zone
(drawn with replacement among the strip's free cells) and 100 (start, safe point) pairs drawn from
the pools. Everything derives from ``numpy.random.SeedSequence`` (PCG64), so the same numbers
give the same set on every machine; a test pins a fingerprint of it.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .grid import GridMap
from .runs import MAPS_PER_DENSITY, PAIRS_PER_MAP, SEED
from .scenario import DENSITY_NAMES, default_edge  # noqa: F401  (default_edge: re-exported)

DENSITIES = dict(zip(DENSITY_NAMES, (0.12, 0.30)))  # obstacle fraction per density name
DEBRIS_SHARE = 0.20
BENCHMARK_SIZES = (32, 64, 128)
BENCHMARK_MAPS_PER_DENSITY = MAPS_PER_DENSITY  # declared with the run settings (hazard_sim.runs)
POOL_SIZE = 1000
BENCHMARK_ENTROPY = 20_240_229  # root of every benchmark seed; changing it changes the benchmark
FILE_ENTROPY = 0xF11E  # beside BENCHMARK_ENTROPY: the seed word of a map file's pools and pairs
MIN_SIZE = 8
MAX_DEBRIS_ATTEMPTS = 20


def _check_density(density: str) -> float:
    if density not in DENSITIES:
        raise ValueError(f"density must be one of {sorted(DENSITIES)}, got {density!r}")
    return DENSITIES[density]


def _check_shape(width, height, density: str, edge) -> tuple[int, int, float, int]:
    """The generators' arguments checked: ``(width, height, obstacle fraction, edge)``, with
    ``height`` defaulting to ``width`` and ``edge`` to :func:`default_edge`."""
    height = width if height is None else height
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, (int, np.integer)) or v < MIN_SIZE:
            raise ValueError(f"{name} must be an int >= {MIN_SIZE}, got {v!r}")
    width, height = int(width), int(height)
    fraction = _check_density(density)
    edge = default_edge(width) if edge is None else int(edge)
    if not 1 <= edge <= width // 4:
        raise ValueError(f"edge must be in [1, {width // 4}] for width {width}, got {edge}")
    return width, height, fraction, edge


def generate_map(width: int, height: int | None = None, density: str = "sparse",
                 seed: int | np.random.SeedSequence = SEED.default,
                 edge: int | None = None) -> GridMap:
    """Generate a solvable city map of ``width`` x ``height`` (default square) cells.

    ``seed`` is an int or a ``SeedSequence``; the same arguments always give the same map.
    """
    width, height, fraction, edge = _check_shape(width, height, density, edge)
    rng = np.random.default_rng(seed)

    obst = np.zeros((height, width), bool)
    budget = fraction * width * height
    building_budget = budget * (1.0 - DEBRIS_SHARE)
    smax = max(3, min(width, height) // 8)
    x_lo, x_hi = edge + 1, width - edge - 1   # buildings stay off both strips (and 1 street)
    placed = 0
    for _ in range(200 * width * height // 64 + 1000):
        if placed >= building_budget:
            break
        bw, bh = (int(v) for v in rng.integers(2, smax + 1, size=2))
        if x_hi - x_lo < bw or height < bh:
            continue
        x0 = int(rng.integers(x_lo, x_hi - bw + 1))
        y0 = int(rng.integers(0, height - bh + 1))
        # keep a street of >= 1 free cell around every building
        if obst[max(0, y0 - 1):y0 + bh + 1, max(0, x0 - 1):x0 + bw + 1].any():
            continue
        obst[y0:y0 + bh, x0:x0 + bw] = True
        placed += bw * bh
    safe = np.zeros_like(obst)
    safe[:, :edge] = True  # the safe zone is open ground: debris falls only on the rest
    n_debris = int(round(budget - placed))
    candidates = np.flatnonzero(~obst & ~safe)
    n_debris = max(0, min(n_debris, candidates.size // 2))
    buildings = obst
    for _attempt in range(MAX_DEBRIS_ATTEMPTS + 1):
        obst = buildings.copy()
        if _attempt < MAX_DEBRIS_ATTEMPTS:
            obst.flat[rng.choice(candidates, size=n_debris, replace=False)] = True
        # else: no debris; buildings alone always leave the streets connected
        reach = reachable_4(~obst, np.argwhere(safe)[:, ::-1])
        obst |= ~reach
        if (~obst[:, width - edge:]).any():
            break
    meta = {"generator": "city-v1", "density": density, "width": str(width),
            "height": str(height), "edge": str(edge)}
    if isinstance(seed, (int, np.integer)):
        meta["seed"] = str(int(seed))
    return GridMap(obstacles=obst, safe=safe, meta=meta)


def reachable_4(passable: np.ndarray, sources) -> np.ndarray:
    """Cells 4-connected to any of ``sources`` (``(x, y)`` rows) through ``passable`` cells
    (a BFS over whole frontiers in NumPy: the same set as cell by cell, at any map size)."""
    passable = np.asarray(passable, bool)
    h, w = passable.shape
    pas = passable.ravel()
    seen = np.zeros(h * w, bool)
    src = np.asarray(sources, np.int64).reshape(-1, 2)
    frontier = np.unique(src[:, 1] * w + src[:, 0])
    frontier = frontier[pas[frontier]]
    seen[frontier] = True
    col = np.arange(h * w) % w
    while frontier.size:
        grown = []
        for step, ok in ((-w, frontier >= w), (w, frontier < (h - 1) * w),
                         (-1, col[frontier] > 0), (1, col[frontier] < w - 1)):
            j = frontier[ok] + step
            j = j[pas[j] & ~seen[j]]
            seen[j] = True
            grown.append(j)
        frontier = np.concatenate(grown)
    return seen.reshape(h, w)


@dataclass(frozen=True, eq=False)
class BenchmarkMap:
    """One benchmark map with its start/safe pools and its standard pairs.

    ``start_pool`` and ``safe_pool`` are ``int16 (POOL_SIZE, 2)`` arrays of ``(x, y)`` cells;
    ``pairs`` is ``int16 (PAIRS_PER_MAP, 4)``: ``(start_x, start_y, safe_x, safe_y)``.
    """

    size: int
    density: str
    index: int
    map: GridMap
    start_pool: np.ndarray
    safe_pool: np.ndarray
    pairs: np.ndarray
    source: str = ""      # a map file's path ('' = a generated map)
    key: tuple = ()       # a map file's content digest (4 ints): the seed of its draws
    label: str = ""       # a map-set map's name (map_set_map); "" for the benchmark's

    @property
    def name(self) -> str:
        if self.source:
            return Path(self.source).stem
        return self.label or f"{self.size}x{self.size}-{self.density}-{self.index:02d}"

    @property
    def is_file(self) -> bool:
        return bool(self.source)


def _benchmark_seed(size: int, density: str, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([BENCHMARK_ENTROPY, size, sorted(DENSITIES).index(density),
                                   index])


def benchmark_map(size: int, density: str, index: int) -> BenchmarkMap:
    """Map ``index`` (0-9) of the standard benchmark for ``size`` and ``density``."""
    _check_density(density)
    if not 0 <= index < BENCHMARK_MAPS_PER_DENSITY:
        raise ValueError(f"benchmark map index must be in [0, {BENCHMARK_MAPS_PER_DENSITY - 1}], "
                         f"got {index}")
    return _benchmark_map(int(size), density, int(index))


@lru_cache(maxsize=64)
def _benchmark_map(size: int, density: str, index: int) -> BenchmarkMap:
    map_seed, pool_seed = _benchmark_seed(size, density, index).spawn(2)
    gmap = generate_map(size, size, density, seed=map_seed)
    gmap = gmap.with_meta({"benchmark": f"{size}x{size}-{density}-{index:02d}"})
    return _with_pools(gmap, size, density, index, pool_seed)


def _with_pools(gmap: GridMap, size: int, density: str, index: int, pool_seed,
                label: str = "") -> BenchmarkMap:
    """The benchmark's start / safe pools and pairs of ``gmap``, drawn from ``pool_seed``."""
    rng = np.random.default_rng(pool_seed)
    edge = default_edge(size)
    start_cells = np.argwhere(~gmap.obstacles[:, size - edge:])[:, ::-1] + (size - edge, 0)
    safe_cells = np.argwhere(gmap.safe)[:, ::-1]
    start_pool = start_cells[rng.integers(0, len(start_cells), POOL_SIZE)].astype(np.int16)
    safe_pool = safe_cells[rng.integers(0, len(safe_cells), POOL_SIZE)].astype(np.int16)
    si = rng.integers(0, POOL_SIZE, PAIRS_PER_MAP)
    gi = rng.integers(0, POOL_SIZE, PAIRS_PER_MAP)
    pairs = np.concatenate([start_pool[si], safe_pool[gi]], axis=1).astype(np.int16)
    for frozen in (start_pool, safe_pool, pairs, gmap.obstacles, gmap.safe, gmap.hazard):
        if frozen is not None:
            frozen.setflags(write=False)
    return BenchmarkMap(size, density, index, gmap, start_pool, safe_pool, pairs, label=label)


def density_of(gmap: GridMap) -> str:
    """The benchmark density nearest to ``gmap``'s obstacle fraction (sparse 0.12, dense 0.30)."""
    f = gmap.obstacle_fraction()
    return min(DENSITIES, key=lambda d: (abs(DENSITIES[d] - f), d))


def map_digest(gmap: GridMap) -> tuple[int, int, int, int]:
    """Four 32-bit words of a SHA-256 of the map's cells (obstacles, hazard, safe zone, start,
    start band): the same map gives the same pools and pairs wherever its file lies."""
    from .grid import start_band
    h = hashlib.sha256(b"hazard-relocation map case v1")
    h.update(np.array(gmap.shape, np.int64).tobytes())
    for arr in (gmap.obstacles, gmap.hazard, gmap.safe, start_band(gmap)):
        h.update(np.packbits(arr).tobytes())
    h.update(repr(gmap.start).encode())
    d = h.digest()
    return tuple(int.from_bytes(d[i:i + 4], "little") for i in range(0, 16, 4))  # type: ignore


def map_case(gmap: GridMap, source: str) -> BenchmarkMap:
    """A map file's :class:`BenchmarkMap`: the pools and pairs drawn as the benchmark's are
    (``POOL_SIZE`` starts from :func:`hazard_sim.grid.start_cells`, which holds only starts that
    can reach the safe zone, or the map's ``R``; ``POOL_SIZE`` safe points among the safe cells
    those starts can reach; ``PAIRS_PER_MAP`` pairs), seeded by :func:`map_digest`. ``size`` is
    the longer side, ``density`` the nearest benchmark density, ``index`` -1."""
    from .grid import check_playable, fill_4, start_cells
    check_playable(gmap, source)
    key = map_digest(gmap)
    rng = np.random.default_rng(np.random.SeedSequence([BENCHMARK_ENTROPY, FILE_ENTROPY, *key])
                                .spawn(2)[1])
    starts = np.array([gmap.start]) if gmap.start is not None else start_cells(gmap)
    seeds = np.zeros(gmap.shape, bool)
    seeds[starts[:, 1], starts[:, 0]] = True
    safe_cells = np.argwhere(gmap.safe & fill_4(~(gmap.obstacles | gmap.hazard), seeds))[:, ::-1]
    start_pool = starts[rng.integers(0, len(starts), POOL_SIZE)].astype(np.int16)
    safe_pool = safe_cells[rng.integers(0, len(safe_cells), POOL_SIZE)].astype(np.int16)
    si = rng.integers(0, POOL_SIZE, PAIRS_PER_MAP)
    gi = rng.integers(0, POOL_SIZE, PAIRS_PER_MAP)
    pairs = np.concatenate([start_pool[si], safe_pool[gi]], axis=1).astype(np.int16)
    for frozen in (start_pool, safe_pool, pairs):
        frozen.setflags(write=False)
    return BenchmarkMap(max(gmap.shape), density_of(gmap), -1, gmap, start_pool, safe_pool, pairs,
                        source=str(source), key=key)


def file_case(path: str | os.PathLike, safe_edge: str = "west",
              start_edge: str = "east") -> BenchmarkMap:
    """:func:`map_case` of a map file in any format (:func:`hazard_sim.mapformats.load_map_file`);
    every failure is one ``MapFormatError`` naming the file."""
    from .mapformats import load_map_file
    return map_case(load_map_file(path, safe_edge, start_edge), str(path))


def file_cases(paths, safe_edge: str = "west", start_edge: str = "east") -> list[BenchmarkMap]:
    """:func:`file_case` of each path (a map set)."""
    return [file_case(p, safe_edge, start_edge) for p in paths]


def benchmark_suite(size: int, densities=("sparse", "dense")) -> list[BenchmarkMap]:
    """The 10 sparse + 10 dense benchmark maps for ``size`` (cached after the first call)."""
    return [benchmark_map(size, d, i) for d in densities for i in range(BENCHMARK_MAPS_PER_DENSITY)]


# --- generated map sets: train / validation / test, disjoint from the benchmark ---------------
#
# A map-set map is named by (split, size, density, style, index); its *map seed* is
# ``MAP_SETS[split][0] + index``, so the three splits are disjoint seed ranges, and every map
# derives from ``SeedSequence([MAP_SET_ENTROPY, map seed, size, density, style])``. The
# benchmark's maps derive from ``SeedSequence([BENCHMARK_ENTROPY, size, density, index])``: a
# different root, so no map-set map is a benchmark map (the benchmark is test data of the
# report protocol; nothing trained or tuned for transfer ever plays it).
MAP_SET_ENTROPY = 20_261_218
MAP_SETS = {"train": (1_000_000, 1_999_999), "validation": (2_000_000, 2_999_999),
            "test": (3_000_000, 3_999_999)}
STYLES = ("blocks", "streets")  # generate_map's rectangular city / generate_streets


def generate_streets(width: int, height: int | None = None, density: str = "sparse",
                     seed: int | np.random.SeedSequence = SEED.default,
                     edge: int | None = None) -> GridMap:
    """An irregular street map, shaped like the street maps of real cities: buildings are
    rotated rectangles (half-sides 1 .. max(3, n/10) cells, any angle) that may overlap, so
    blocks come in every size and shape, streets run at any angle and narrow, and overlapping
    blocks leave dead ends and pockets. Buildings are placed until the obstacle fraction of the
    density (sparse 0.12, dense 0.30) less 10 % is reached off both edge strips; that 10 % then
    falls as single-cell debris, and everything the safe zone cannot reach is filled in, as in
    :func:`generate_map`. Same arguments, same map."""
    width, height, fraction, edge = _check_shape(width, height, density, edge)
    rng = np.random.default_rng(seed)
    amax = max(3.0, min(width, height) / 10)
    x0, x1 = edge + 1, width - edge - 1     # buildings stay off both strips (and 1 street)
    budget = fraction * width * height
    safe = np.zeros((height, width), bool)
    safe[:, :edge] = True
    for _attempt in range(MAX_DEBRIS_ATTEMPTS):
        obst = np.zeros((height, width), bool)
        placed = 0
        for _ in range(100 * width * height // 64 + 100):
            if placed >= budget * 0.9:
                break
            a = rng.uniform(1.0, amax)
            b = rng.uniform(1.0, a)
            th = rng.uniform(0.0, np.pi)
            cx, cy = rng.uniform(x0, x1), rng.uniform(0, height)
            r = int(np.ceil(a + b))
            xa, xb = max(x0, int(cx) - r), min(x1, int(cx) + r + 1)
            ya, yb = max(0, int(cy) - r), min(height, int(cy) + r + 1)
            if xa >= xb or ya >= yb:
                continue
            yy, xx = np.mgrid[ya:yb, xa:xb]
            dx, dy = xx + 0.5 - cx, yy + 0.5 - cy
            u = dx * np.cos(th) + dy * np.sin(th)
            v = -dx * np.sin(th) + dy * np.cos(th)
            shape = (np.abs(u) <= a) & (np.abs(v) <= b)
            block = obst[ya:yb, xa:xb]
            placed += int((shape & ~block).sum())
            block |= shape
        cells = np.flatnonzero(~obst[:, x0:x1].ravel())
        n_debris = min(int(round(budget - placed)), len(cells) // 2)
        if n_debris > 0:
            pick = rng.choice(cells, size=n_debris, replace=False)
            obst[pick // (x1 - x0), x0 + pick % (x1 - x0)] = True
        reach = reachable_4(~obst, np.argwhere(safe)[:, ::-1])
        obst |= ~reach
        if (~obst[:, width - edge:]).any():
            break
    else:  # pragma: no cover - walled-off starts on every attempt
        raise ValueError(f"could not generate a connected street map (seed {seed!r})")
    meta = {"generator": "streets-v1", "density": density, "width": str(width),
            "height": str(height), "edge": str(edge)}
    if isinstance(seed, (int, np.integer)):
        meta["seed"] = str(int(seed))
    return GridMap(obstacles=obst, safe=safe, meta=meta)


def map_set_seed(split: str, index: int) -> int:
    """The map seed of map ``index`` of ``split`` (``MAP_SETS``: disjoint ranges)."""
    if split not in MAP_SETS:
        raise ValueError(f"map set must be one of {sorted(MAP_SETS)}, got {split!r}")
    lo, hi = MAP_SETS[split]
    if not isinstance(index, (int, np.integer)) or not 0 <= index <= hi - lo:
        raise ValueError(f"map-set index must be in [0, {hi - lo}], got {index!r}")
    return lo + int(index)


def map_set_map(split: str, size: int, density: str, index: int,
                style: str = "blocks") -> BenchmarkMap:
    """Map ``index`` of the generated ``split`` (train / validation / test) for ``size``,
    ``density`` and ``style`` (blocks: :func:`generate_map`; streets: :func:`generate_streets`),
    with start / safe pools and 100 pairs drawn as the benchmark draws its own."""
    _check_density(density)
    if style not in STYLES:
        raise ValueError(f"map style must be one of {STYLES}, got {style!r}")
    return _map_set_map(split, int(size), density, map_set_seed(split, index), style)


@lru_cache(maxsize=256)
def _map_set_map(split: str, size: int, density: str, seed: int, style: str) -> BenchmarkMap:
    ss = np.random.SeedSequence([MAP_SET_ENTROPY, seed, size, sorted(DENSITIES).index(density),
                                 STYLES.index(style)])
    map_seed, pool_seed = ss.spawn(2)
    gen = generate_map if style == "blocks" else generate_streets
    label = f"{split}-{style}-{size}x{size}-{density}-{seed}"
    gmap = gen(size, size, density, seed=map_seed).with_meta({"map_set": label})
    return _with_pools(gmap, size, density, seed - MAP_SETS[split][0], pool_seed, label)
