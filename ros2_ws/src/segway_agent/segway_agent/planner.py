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
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from hazard_sim.floods import NEVER
from hazard_sim.grid import HAZARD, OBSTACLE
from hazard_sim.gridgraph import (ACTION_OF, N_ACTIONS, chebyshev_distance_to, dilate,
                                  neighbours, step_cost)

DIAGONAL_COST = 1.0 + 1e-4
_COST = tuple(step_cost(a, DIAGONAL_COST) for a in range(N_ACTIONS))


@dataclass
class Plan:
    """A* result. ``path`` runs from the first move's cell to the last (start excluded)."""

    found: bool
    path: list[tuple[int, int]] = field(default_factory=list)
    expanded: int = 0
    reason: str = ""

    @property
    def ticks(self) -> int:
        return len(self.path)


def action_towards(cell: tuple[int, int], nxt: tuple[int, int]) -> int:
    """The action that moves from ``cell`` to the neighbouring ``nxt``."""
    d = (nxt[0] - cell[0], nxt[1] - cell[1])
    if d not in ACTION_OF:
        raise ValueError(f"{nxt} is not a neighbour of {cell}")
    return ACTION_OF[d]


def plan(codes: np.ndarray, start: tuple[int, int], safe: np.ndarray,
         goal: tuple[int, int] | None = None, arrival: np.ndarray | None = None, t0: int = 0,
         margin: int = 0, zone_distance: np.ndarray | None = None,
         max_expansions: int | None = None) -> Plan:
    """Plan from ``start`` to safety.

    codes: ``uint8 (h, w)`` FREE/OBSTACLE/HAZARD now. safe: ``bool (h, w)`` safe zone; any safe
    cell ends the search. goal: head for this safe cell (heuristic towards it); ``None`` heads
    for the nearest safe cell (``zone_distance``, computed if not given). arrival / t0 / margin:
    see the module docstring.
    """
    h, w = codes.shape
    sx, sy = start
    if not (0 <= sx < w and 0 <= sy < h):
        raise ValueError(f"start {start} is outside the {w}x{h} grid")
    if goal is not None and not safe[goal[1], goal[0]]:
        raise ValueError(f"goal {goal} is not a safe-zone cell")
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
