"""A* on the 8-connected hazard grid: the deterministic "Action" phase.

Search
    Nodes are cells ``(x, y)``; the 8 moves are the engine's actions. A diagonal move is refused
    when both orthogonal cells it passes are obstacles (the engine's no-squeezing rule), so no
    plan cuts a corner between two obstacles.
Cost
    Every move takes one tick, so the cost of a path is its number of moves; diagonal moves cost
    ``1 + 1e-4`` so that, among paths of equal tick count, the one with fewer diagonals wins
    (the extra never adds up to a whole tick on paths under 10 000 moves).
Heuristic
    Chebyshev distance (``max(|dx|, |dy|)``) to the goal cell, or, for ``target="zone"``, the
    exact Chebyshev distance to the nearest safe-zone cell (precomputed per map). Both are
    admissible and consistent, so the first path found is optimal in ticks.
Hazard
    Hazard cells are blocked. With a forecast (the flood's arrival-time field), entering cell
    ``c`` on move ``k`` is allowed only if ``arrival[c] > t0 + k + margin``: the plan stays dry
    for the whole way, not just now. Without one, cells that are hazard now, and cells within
    ``margin`` cells (Chebyshev) of them, are blocked, and the caller replans as the flood grows.
    Because water only rises, reaching a cell earlier is never worse, so the earliest-arrival
    search stays optimal with the forecast too.
No path
    :func:`plan` returns ``found=False``; :func:`best_effort_action` then picks the open
    neighbour that floods last (with a forecast) or has the fewest hazard cells within 3 cells
    (without), ties towards the target: "move away from the hazard".

Two implementations, one search
    :func:`plan_reference` is the readable Python A* (a ``heapq`` of ``(f, g, cell)`` tuples,
    stale entries skipped). :func:`plan` runs the same search compiled with numba
    (:func:`_astar`): an indexed binary heap with decrease-key over the same ``(f, g, cell)``
    order. Every key in either heap is distinct (a cell is pushed again only with a strictly
    smaller ``g``), so both pop the open cells in the same total order: the same expansions,
    the same paths, the same ``expanded`` counts (``tests/test_planner.py`` checks this on
    random maps, floods and forecasts). Its work arrays are kept per grid size and reset by a
    generation stamp, so a call costs its expansions, not the map's area. ``plan`` falls back to
    the reference where numba is missing or ``HAZARD_KERNEL=0``.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hazard_sim.floods import NEVER
from hazard_sim.grid import HAZARD, OBSTACLE
from hazard_sim.values import env_flag
from hazard_sim.gridgraph import (ACTION_OF, N_ACTIONS, chebyshev_distance_to, dilate,
                                  neighbours, step_cost)

numba: Any
try:  # a dependency (requirements.txt); without it plan() is the Python reference
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None

DIAGONAL_COST = 1.0 + 1e-4
_COST = tuple(step_cost(a, DIAGONAL_COST) for a in range(N_ACTIONS))


def _njit(f):
    return numba.njit(cache=True)(f) if numba is not None else f


def compiled() -> bool:
    """Whether :func:`plan` runs the compiled search (numba imports and ``HAZARD_KERNEL`` does
    not say 0, the project's switch for its Python loops)."""
    return numba is not None and env_flag("HAZARD_KERNEL", True)


@dataclass
class Plan:
    """A* result. ``path`` runs from the first move's cell to the last (start excluded)."""

    found: bool
    path: list[tuple[int, int]] = field(default_factory=list)
    expanded: int = 0
    reason: str = ""
    # the path as flat indices ``y * w + x`` (int64), when the compiled search made it
    flat: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def ticks(self) -> int:
        return len(self.path)


def action_towards(cell: tuple[int, int], nxt: tuple[int, int]) -> int:
    """The action that moves from ``cell`` to the neighbouring ``nxt``."""
    d = (nxt[0] - cell[0], nxt[1] - cell[1])
    if d not in ACTION_OF:
        raise ValueError(f"{nxt} is not a neighbour of {cell}")
    return ACTION_OF[d]


def _check(codes: np.ndarray, start, safe: np.ndarray, goal, arrival) -> None:
    h, w = codes.shape
    sx, sy = start
    if not (0 <= sx < w and 0 <= sy < h):
        raise ValueError(f"start {start} is outside the {w}x{h} grid")
    if safe.shape != codes.shape:
        raise ValueError(f"safe mask has shape {safe.shape}, expected {codes.shape}")
    if goal is not None and not (0 <= goal[0] < w and 0 <= goal[1] < h
                                 and safe[goal[1], goal[0]]):
        raise ValueError(f"goal {goal} is not a safe-zone cell")
    if arrival is not None and arrival.shape != codes.shape:
        raise ValueError(f"arrival field has shape {arrival.shape}, expected {codes.shape}")


def plan(codes: np.ndarray, start: tuple[int, int], safe: np.ndarray,
         goal: tuple[int, int] | None = None, arrival: np.ndarray | None = None, t0: int = 0,
         margin: int = 0, zone_distance: np.ndarray | None = None,
         max_expansions: int | None = None) -> Plan:
    """Plan from ``start`` to safety (compiled; the same result as :func:`plan_reference`).

    codes: ``uint8 (h, w)`` FREE/OBSTACLE/HAZARD now. safe: ``bool (h, w)`` safe zone; any safe
    cell ends the search. goal: head for this safe cell (heuristic towards it); ``None`` heads
    for the nearest safe cell (``zone_distance``, computed if not given). arrival / t0 / margin:
    see the module docstring. max_expansions: give up after that many (default ``4 h w + 16``).
    """
    if not compiled():
        return plan_reference(codes, start, safe, goal, arrival, t0, margin, zone_distance,
                              max_expansions)
    _check(codes, start, safe, goal, arrival)
    h, w = codes.shape
    sx, sy = int(start[0]), int(start[1])
    if safe[sy, sx]:
        return Plan(True, [], 0, "already safe", np.empty(0, np.int64))
    use_goal = goal is not None
    gx, gy = (int(goal[0]), int(goal[1])) if goal is not None else (0, 0)
    if use_goal:
        zone = _DUMMY_F
    else:
        zone = chebyshev_distance_to(safe) if zone_distance is None else zone_distance
        zone = np.asarray(zone, np.float64)
        if zone.shape != codes.shape:
            raise ValueError(f"zone_distance has shape {zone.shape}, expected {codes.shape}")
    use_arrival = arrival is not None
    if use_arrival:
        wet = _DUMMY_B
    elif margin > 0:
        wet = dilate(codes == HAZARD, margin) & ~safe
    else:
        wet = _DUMMY_B
    cap = max_expansions if max_expansions is not None else 4 * h * w + 16
    sc = _scratch(h * w)
    found, expanded, flat = _astar(
        codes, safe, use_goal, gx, gy, zone, use_arrival,
        arrival if use_arrival else _DUMMY_I, int(t0), int(margin), (not use_arrival) and margin > 0,
        wet, sx, sy, int(cap), DIAGONAL_COST, sc.stamp, sc.next_gen(), sc.g, sc.f, sc.ticks,
        sc.parent, sc.pos, sc.heap)
    if not found:
        return Plan(False, [], int(expanded), "no dry path to the safe zone")
    return Plan(True, list(zip((flat % w).tolist(), (flat // w).tolist())), int(expanded),
                "found", flat)


def plan_reference(codes: np.ndarray, start: tuple[int, int], safe: np.ndarray,
                   goal: tuple[int, int] | None = None, arrival: np.ndarray | None = None,
                   t0: int = 0, margin: int = 0, zone_distance: np.ndarray | None = None,
                   max_expansions: int | None = None) -> Plan:
    """:func:`plan` in plain Python: the readable definition of the search."""
    _check(codes, start, safe, goal, arrival)
    h, w = codes.shape
    sx, sy = start
    blocked = codes == OBSTACLE
    nbr = neighbours(blocked)
    if arrival is None:
        wet = codes == HAZARD
        if margin > 0:
            wet = dilate(wet, margin) & ~safe
        deny = (wet | blocked).ravel().tolist()
        limit = None
    else:
        deny = (blocked | (codes == HAZARD)).ravel().tolist()
        limit = arrival.ravel().tolist()
    safe_l = safe.ravel().tolist()
    if goal is not None:
        gx, gy = goal

        def heur(x, y):
            return max(abs(x - gx), abs(y - gy))
    else:
        if zone_distance is None:
            zone_distance = chebyshev_distance_to(safe)
        zd = zone_distance.ravel().tolist()

        def heur(x, y):
            return zd[y * w + x]

    s = sy * w + sx
    if safe_l[s]:
        return Plan(True, [], 0, "already safe")
    g = {s: 0.0}
    ticks = {s: 0}
    parent = {s: -1}
    heap = [(heur(sx, sy), 0.0, s)]
    closed = set()
    expanded = 0
    cap = max_expansions if max_expansions is not None else 4 * h * w + 16
    while heap:
        f, gs, i = heapq.heappop(heap)
        if i in closed:
            continue
        closed.add(i)
        expanded += 1
        if safe_l[i] and i != s:
            path = []
            while i != s:
                path.append((i % w, i // w))
                i = parent[i]
            path.reverse()
            return Plan(True, path, expanded, "found")
        if expanded > cap:
            break
        k = ticks[i] + 1
        for j, a in nbr[i]:
            if deny[j] or j in closed:
                continue
            if limit is not None and limit[j] <= t0 + k + margin and not safe_l[j]:
                continue
            ng = gs + _COST[a]
            if ng < g.get(j, math.inf):
                g[j] = ng
                ticks[j] = k
                parent[j] = i
                heapq.heappush(heap, (ng + heur(j % w, j // w), ng, j))
    return Plan(False, [], expanded, "no dry path to the safe zone")


# --- the compiled search ----------------------------------------------------------------------
_DUMMY_F = np.zeros((1, 1), np.float64)
_DUMMY_I = np.zeros((1, 1), np.int32)
_DUMMY_B = np.zeros((1, 1), np.bool_)
_DX = np.array([0, 1, 1, 1, 0, -1, -1, -1], np.int64)  # hazard_sim.gridgraph.ACTIONS
_DY = np.array([-1, -1, 0, 1, 1, 1, 0, -1], np.int64)
assert all((int(_DX[a]), int(_DY[a])) == d for d, a in ACTION_OF.items())


class _Scratch:
    """The compiled search's per-cell work arrays for one grid area, valid where
    ``stamp == gen`` (a new generation per call instead of clearing ``h * w`` cells)."""

    def __init__(self, n: int) -> None:
        self.stamp = np.zeros(n, np.int32)
        self.g = np.empty(n, np.float64)
        self.f = np.empty(n, np.float64)
        self.ticks = np.empty(n, np.int64)
        self.parent = np.empty(n, np.int64)
        self.pos = np.empty(n, np.int64)   # place in the heap; -1 once closed
        self.heap = np.empty(n, np.int64)
        self.gen = 0

    def next_gen(self) -> int:
        self.gen += 1
        if self.gen >= 2**31 - 1:
            self.stamp[:] = 0
            self.gen = 1
        return self.gen


_SCRATCH: dict[int, _Scratch] = {}


def _scratch(n: int) -> _Scratch:
    sc = _SCRATCH.get(n)
    if sc is None:
        if len(_SCRATCH) >= 4:
            _SCRATCH.clear()
        sc = _SCRATCH[n] = _Scratch(n)
    return sc


@_njit
def _before(f, g, a, b):
    """Heap order: ``(f[a], g[a], a) < (f[b], g[b], b)``, as the reference's tuples."""
    if f[a] != f[b]:
        return f[a] < f[b]
    if g[a] != g[b]:
        return g[a] < g[b]
    return a < b


@_njit
def _sift_up(heap, pos, f, g, k):
    c = heap[k]
    while k > 0:
        p = (k - 1) >> 1
        q = heap[p]
        if not _before(f, g, c, q):
            break
        heap[k] = q
        pos[q] = k
        k = p
    heap[k] = c
    pos[c] = k


@_njit
def _sift_down(heap, pos, f, g, k, size):
    c = heap[k]
    while True:
        child = 2 * k + 1
        if child >= size:
            break
        r = child + 1
        if r < size and _before(f, g, heap[r], heap[child]):
            child = r
        q = heap[child]
        if not _before(f, g, q, c):
            break
        heap[k] = q
        pos[q] = k
        k = child
    heap[k] = c
    pos[c] = k


@_njit
def _code(codes, coded, arrival, t0, y, x):
    """Cell ``(x, y)``'s code for :func:`_astar`: ``codes`` itself, or (``coded``) HAZARD once
    the cell's arrival has come by ``t0``, else its static code."""
    if coded and arrival[y, x] <= t0:
        return 2
    return codes[y, x]


@_njit
def _astar(codes, safe, use_goal, gx, gy, zone, use_arrival, arrival, t0, margin, use_wet, wet,
           sx, sy, cap, diag, stamp, gen, g, f, ticks, parent, pos, heap, coded=False):
    """The search of :func:`plan_reference` (see the module docstring). Returns ``(found,
    expanded, path)``, the path as flat indices from the first move to the safe cell.
    ``coded``: ``codes`` are the static codes and a cell reads HAZARD once ``arrival`` at it
    has come by ``t0`` (the world's codes of tick ``t0``, what the compiled baseline episodes
    pass); otherwise ``codes`` are the codes now."""
    h, w = codes.shape
    s = sy * w + sx
    stamp[s] = gen
    g[s] = 0.0
    f[s] = float(max(abs(sx - gx), abs(sy - gy))) if use_goal else zone[sy, sx]
    ticks[s] = 0
    parent[s] = -1
    heap[0] = s
    pos[s] = 0
    size = 1
    expanded = 0
    while size > 0:
        i = heap[0]
        size -= 1
        if size > 0:
            heap[0] = heap[size]
            pos[heap[0]] = 0
            _sift_down(heap, pos, f, g, 0, size)
        pos[i] = -1  # closed
        expanded += 1
        x = i % w
        y = i // w
        if safe[y, x] and i != s:
            n = 0
            j = i
            while j != s:
                n += 1
                j = parent[j]
            out = np.empty(n, np.int64)
            j = i
            for k in range(n - 1, -1, -1):
                out[k] = j
                j = parent[j]
            return True, expanded, out
        if expanded > cap:
            break
        k = ticks[i] + 1
        gi = g[i]
        for a in range(8):
            dx = _DX[a]
            dy = _DY[a]
            nx = x + dx
            ny = y + dy
            if nx < 0 or nx >= w or ny < 0 or ny >= h or \
                    _code(codes, coded, arrival, t0, ny, nx) == 1:
                continue
            if dx != 0 and dy != 0 and _code(codes, coded, arrival, t0, y, nx) == 1 and \
                    _code(codes, coded, arrival, t0, ny, x) == 1:
                continue  # no squeezing between two obstacles
            if use_wet:
                if wet[ny, nx]:
                    continue
            elif _code(codes, coded, arrival, t0, ny, nx) == 2:
                continue
            j = ny * w + nx
            seen = stamp[j] == gen
            if seen and pos[j] < 0:
                continue  # closed
            if use_arrival and arrival[ny, nx] <= t0 + k + margin and not safe[ny, nx]:
                continue
            ng = gi + (diag if dx != 0 and dy != 0 else 1.0)
            if seen and not ng < g[j]:
                continue
            g[j] = ng
            f[j] = ng + (float(max(abs(nx - gx), abs(ny - gy))) if use_goal else zone[ny, nx])
            ticks[j] = k
            parent[j] = i
            if not seen:
                stamp[j] = gen
                heap[size] = j
                pos[j] = size
                size += 1
            _sift_up(heap, pos, f, g, pos[j])
    return False, expanded, np.empty(0, np.int64)


@_njit
def _path_ok(codes, flat, k0, ax, ay, use_arrival, arrival, tick, margin):
    """Whether the rest ``flat[k0:]`` of a plan still holds from the agent's cell: it starts
    next to the agent, no cell of it is closed now, and (with a forecast) each is entered before
    its water arrives, as :meth:`~segway_agent.policies.AStarPolicy` checks it."""
    n = flat.shape[0]
    if k0 >= n:
        return False
    w = codes.shape[1]
    if max(abs(flat[k0] % w - ax), abs(flat[k0] // w - ay)) != 1:
        return False
    for k in range(k0, n):
        x = flat[k] % w
        y = flat[k] // w
        if codes[y, x] != 0:
            return False
        if use_arrival and arrival[y, x] <= tick + (k - k0 + 1) + margin:
            return False
    return True


def path_still_good(codes: np.ndarray, flat: np.ndarray, k0: int, agent: tuple[int, int],
                    arrival: np.ndarray | None, tick: int, margin: int) -> bool:
    """:func:`_path_ok` from Python (``arrival`` None: no forecast)."""
    return bool(_path_ok(codes, flat, int(k0), int(agent[0]), int(agent[1]),
                         arrival is not None, _DUMMY_I if arrival is None else arrival,
                         int(tick), int(margin)))


def best_effort_action(codes: np.ndarray, agent: tuple[int, int], safe: np.ndarray,
                       arrival: np.ndarray | None = None, target_distance: np.ndarray | None = None,
                       rng: np.random.Generator | None = None) -> int:
    """When no plan exists: step to the open neighbour that floods last (forecast) or has the
    fewest hazard cells within 3 cells, ties towards the safe zone, then at random."""
    h, w = codes.shape
    x, y = agent
    best, cands = None, []
    for j, a in neighbours(codes == OBSTACLE)[y * w + x]:
        nx, ny = j % w, j // w
        if codes[ny, nx] != 0:
            continue
        if arrival is not None:
            danger = -min(int(arrival[ny, nx]), NEVER)
        else:
            danger = int((codes[max(0, ny - 3):ny + 4, max(0, nx - 3):nx + 4] == HAZARD).sum())
        tgt = float(target_distance[ny, nx]) if target_distance is not None else 0.0
        score = (danger, tgt)
        if best is None or score < best:
            best, cands = score, [a]
        elif score == best:
            cands.append(a)
    if not cands:
        return 0  # boxed in: any move is blocked; the engine leaves the agent in place
    if len(cands) == 1 or rng is None:
        return cands[0]
    return int(cands[int(rng.integers(len(cands)))])
