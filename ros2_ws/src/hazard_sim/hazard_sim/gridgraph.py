"""The grid as a graph: the 8 moves, the no-squeeze rule, and the searches over them.

Conventions: arrays are ``a[y, x]`` (``y`` = row, 0 = north); cells are ``(x, y)``; a flat index
is ``y * w + x``. The moves are the report's 3 x 3 mask, clockwise from north:
0 N ``(0, -1)``, 1 NE, 2 E ``(+1, 0)``, 3 SE, 4 S ``(0, +1)``, 5 SW, 6 W, 7 NW.

**The move rule**, written once here (:func:`move_table`) and used by the engine, the floods'
geodesic spread, the A* planner and the replay heuristic: a move from a cell is allowed when
its target is on the grid and open, and, for a diagonal, not both orthogonal cells it passes
are closed (no squeezing between two corners). "Closed" is what the caller says cannot be
entered: obstacles for the robot, obstacles and the safe zone for water.
"""

from __future__ import annotations

import heapq
import math
import threading
from collections import OrderedDict

import numpy as np

ACTIONS = ((0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1))
ACTION_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
N_ACTIONS = len(ACTIONS)
ACTION_OF = {d: a for a, d in enumerate(ACTIONS)}
SQRT2 = math.sqrt(2.0)


def move_table(closed: np.ndarray) -> np.ndarray:
    """``bool (h, w, 8)``: whether move ``a`` from cell ``(x, y)`` is allowed (see the module
    docstring). ``closed``: ``bool (h, w)``, the cells that cannot be entered; off the grid is
    closed."""
    closed = np.asarray(closed, bool)
    h, w = closed.shape
    pad = np.ones((h + 2, w + 2), bool)
    pad[1:-1, 1:-1] = closed

    def at(dx: int, dy: int) -> np.ndarray:  # closed[y + dy, x + dx] for every (x, y)
        return pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]

    out = np.empty((h, w, N_ACTIONS), bool)
    for a, (dx, dy) in enumerate(ACTIONS):
        ok = ~at(dx, dy)
        if dx and dy:
            ok &= ~(at(dx, 0) & at(0, dy))
        out[:, :, a] = ok
    return out


Neighbours = tuple[tuple[tuple[int, int], ...], ...]  # per flat index: (target index, action)


def _build_neighbours(shape: tuple[int, int], packed: bytes) -> Neighbours:
    h, w = shape
    closed = np.unpackbits(np.frombuffer(packed, np.uint8), count=h * w).reshape(h, w).astype(bool)
    table = move_table(closed).reshape(h * w, N_ACTIONS).tolist()
    steps = [dy * w + dx for dx, dy in ACTIONS]
    return tuple(tuple((i + steps[a], a) for a in range(N_ACTIONS) if row[a])
                 for i, row in enumerate(table))


# bytes per cell of a Neighbours structure, measured (tracemalloc, 256x256 maps with 20 %
# obstacles: 646 kept, 776 at the peak of the build)
NEIGHBOURS_BYTES_PER_CELL = 780
CACHE_ENTRIES = 8            # masks kept (the last used)
CACHE_CELLS = 1 << 22        # ... and at most this many cells in all (about 2.7 GB)
_cache: OrderedDict = OrderedDict()
_cache_lock = threading.Lock()


def neighbours(closed: np.ndarray) -> Neighbours:
    """Per flat cell index, the allowed moves as ``(target index, action)``; cached for the
    last few ``closed`` masks (maps do not change within an episode). A Python tuple per cell,
    about 780 bytes each: a build that would not fit in memory is refused up front
    (:class:`~hazard_sim.memory.NotEnoughMemory`, naming the size and the estimate)."""
    closed = np.asarray(closed, bool)
    key = (closed.shape, np.packbits(closed.ravel()).tobytes())
    with _cache_lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    h, w = closed.shape
    if h * w > 1 << 16:
        from .memory import check_fits
        check_fits(NEIGHBOURS_BYTES_PER_CELL * h * w, f"the move lists of a {w}x{h} map",
                   "use a smaller map")
    nb = _build_neighbours(*key)
    with _cache_lock:
        _cache[key] = nb
        while len(_cache) > CACHE_ENTRIES or (
                len(_cache) > 1 and sum(s[0] * s[1] for s, _ in _cache) > CACHE_CELLS):
            _cache.popitem(last=False)
    return nb


def moves_from(closed: np.ndarray, x: int, y: int) -> list[tuple[int, int]]:
    """The allowed moves of the one cell ``(x, y)`` as ``(target index, action)``, in action
    order: ``neighbours(closed)[y * w + x]`` without building every cell's list."""
    closed = np.asarray(closed, bool)
    h, w = closed.shape

    def shut(cx: int, cy: int) -> bool:
        return not (0 <= cx < w and 0 <= cy < h) or bool(closed[cy, cx])

    out = []
    for a, (dx, dy) in enumerate(ACTIONS):
        if shut(x + dx, y + dy) or (dx and dy and shut(x + dx, y) and shut(x, y + dy)):
            continue
        out.append(((y + dy) * w + x + dx, a))
    return out


def step_cost(action: int, diagonal: float = SQRT2) -> float:
    """1 for an orthogonal move, ``diagonal`` for a diagonal one."""
    dx, dy = ACTIONS[action]
    return diagonal if dx and dy else 1.0


def bfs_distance(closed: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Moves [cells] of the shortest allowed path from every cell to the nearest ``sources``
    cell (``bool (h, w)``), every move costing 1 (diagonals too). ``inf`` where unreachable and
    on closed cells that are not sources. Breadth-first, one whole layer per step on NumPy
    arrays (16 bytes per cell: the move table and the distances; a 1024x1024 map in well
    under a second)."""
    closed = np.asarray(closed, bool)
    h, w = closed.shape
    ok = move_table(closed).reshape(h * w, N_ACTIONS)
    steps = [dy * w + dx for dx, dy in ACTIONS]
    dist = np.full(h * w, np.inf)
    frontier = np.flatnonzero(np.asarray(sources, bool).ravel())
    dist[frontier] = 0.0
    d = 0.0
    while frontier.size:
        d += 1.0
        # moves are symmetric (the rule only looks at the two cells and their corners),
        # so the cells that reach the frontier in one move are the cells it reaches
        nxt = np.unique(np.concatenate([frontier[ok[frontier, a]] + steps[a]
                                        for a in range(N_ACTIONS)]))
        nxt = nxt[dist[nxt] == np.inf]
        dist[nxt] = d
        frontier = nxt
    return dist.reshape(h, w)


def weighted_bfs_distance(closed: np.ndarray, sources: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """:func:`bfs_distance` where a move onto cell ``c`` costs ``1 + extra[c]`` (``extra``:
    non-negative integers, ``(h, w)``; the sources' own ``extra`` is not counted): Dial's
    bucketed search, one bucket of equal distance per step on NumPy arrays. With ``extra`` all
    0 it equals :func:`bfs_distance`. The numbers of :func:`hazard_sim.core.recall_distance`
    with a margin (tests check they agree)."""
    closed = np.asarray(closed, bool)
    h, w = closed.shape
    extra = np.asarray(extra, np.int64).ravel()
    if extra.size != h * w or (extra < 0).any():
        raise ValueError(f"extra: one non-negative integer per cell of the {w}x{h} map")
    ok = move_table(closed).reshape(h * w, N_ACTIONS)
    steps = [dy * w + dx for dx, dy in ACTIONS]
    dist = np.full(h * w, np.inf)
    start = np.flatnonzero(np.asarray(sources, bool).ravel())
    dist[start] = 0.0
    buckets: dict[int, list[np.ndarray]] = {0: [start]}
    d = 0
    while buckets:
        parts = buckets.pop(d, None)
        if parts is not None:
            cells = np.unique(np.concatenate(parts))
            cells = cells[dist[cells] == d]  # not improved since it was queued
            if cells.size:
                nxt = np.concatenate([cells[ok[cells, a]] + steps[a] for a in range(N_ACTIONS)])
                nd = d + 1 + extra[nxt]
                better = nd < dist[nxt]
                nxt, nd = nxt[better], nd[better]
                np.minimum.at(dist, nxt, nd.astype(float))
                for v in np.unique(nd).tolist():
                    buckets.setdefault(int(v), []).append(nxt[nd == v])
        d += 1
    return dist.reshape(h, w)


def dijkstra(closed: np.ndarray, sources, limit: float = math.inf, eps: float = 1e-9) -> np.ndarray:
    """Path length from ``sources`` (``(x, y, d0)`` triples) over allowed moves, orthogonal
    steps 1 and diagonal steps sqrt(2); ``inf`` where unreached or beyond ``limit``."""
    h, w = closed.shape
    nbr = neighbours(closed)
    cost = [step_cost(a) for a in range(N_ACTIONS)]
    dist = [math.inf] * (h * w)
    heap = []
    for x, y, d0 in sources:
        i = y * w + x
        if d0 < dist[i]:
            dist[i] = d0
            heap.append((d0, i))
    heapq.heapify(heap)
    while heap:
        d, i = heapq.heappop(heap)
        if d > dist[i]:
            continue
        for j, a in nbr[i]:
            nd = d + cost[a]
            if nd < dist[j] and nd <= limit + eps:
                dist[j] = nd
                heapq.heappush(heap, (nd, j))
    return np.array(dist).reshape(h, w)


def grow(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one cell in every direction (3 x 3 dilation, obstacles ignored)."""
    rows = mask.copy()
    rows[1:, :] |= mask[:-1, :]
    rows[:-1, :] |= mask[1:, :]
    out = rows.copy()
    out[:, 1:] |= rows[:, :-1]
    out[:, :-1] |= rows[:, 1:]
    return out


def dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` grown by ``r`` cells in Chebyshev distance."""
    out = np.asarray(mask, bool).copy()
    for _ in range(max(0, int(r))):
        out = grow(out)
    return out


def chebyshev_distance_to(mask: np.ndarray) -> np.ndarray:
    """Exact Chebyshev distance [cells] from every cell to the nearest True cell of ``mask``
    (obstacles ignored), by repeated 3 x 3 dilation. ``inf`` if ``mask`` is empty."""
    dist = np.full(mask.shape, np.inf)
    cur = np.asarray(mask, bool)
    if not cur.any():
        return dist
    dist[cur] = 0
    d = 0
    while not cur.all():
        d += 1
        grown = grow(cur)
        dist[grown & ~cur] = d
        cur = grown
    return dist
