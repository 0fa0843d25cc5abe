"""The engine's step, written once: plain functions over a world's arrays.

:class:`~hazard_sim.world.HazardWorld` calls these functions on every step; the compiled kernel
(:mod:`segway_agent.kernel`) compiles the very same functions with numba (``numba.njit(f)``)
and calls them from its episode loop. They use nothing but numbers, indexing and
:class:`typing.NamedTuple` records, which both CPython and numba run, and this module imports
no numba: the engine stays plain Python.

The padded grid
    A world's arrays are flat, over the map padded by ``pad`` obstacle cells on every side:
    cell ``(x, y)`` is index ``i = (y + pad) * W + (x + pad)`` with ``W = width + 2 * pad``, so a
    proximity window or a move never leaves the array. :class:`WorldView` holds them.

Statuses are the ints of :class:`hazard_sim.world.Status` (``RUNNING`` ... ``TIMED_OUT``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# hazard_sim.world.Status, as plain ints (numba compares them without the enum)
RUNNING, SUCCEEDED, FAILED, TIMED_OUT = 0, 1, 2, 3


class RewardTerms(NamedTuple):
    """:class:`hazard_sim.world.Rewards` as a record of floats (what :func:`reward` reads)."""

    success: float
    failure: float
    step: float
    blocked: float
    timeout: float
    progress: float
    progress_prior: float
    potential: float
    potential_gamma: float


class WorldView(NamedTuple):
    """A world's public array view (:meth:`HazardWorld.view`): everything a step and the
    observation need that does not change during an episode, on the padded grid (module
    docstring). The arrays share the world's memory: read them, do not write them.

    The flood's per-episode arrival field is not in the view; ``HazardWorld.flood_field`` and
    ``HazardWorld.flood_draws`` give it (or the random draws it is made from).
    """

    width: int            # map width [cells]
    height: int           # map height [cells]
    W: int                # padded row length [cells]: width + 2 * pad
    pad: int              # padding [cells] on every side
    window: int           # proximity window side n [cells]
    half: int             # n // 2: the agent's row / column in the window
    static: np.ndarray    # uint8 (P,): cell codes without the flood (padding reads obstacle)
    allowed: np.ndarray   # uint8 (P * 8,): allowed[i * 8 + a] is 1 when action a may move from i
    safe: np.ndarray      # uint8 (P,): 1 on safe-zone cells
    sonar: np.ndarray     # uint8 (height * width * 4,): per map cell, N E S W ranges [cells]
    zone: np.ndarray      # float64 (P,): free-path distance [moves] to the safe zone, water
    #                       ignored (empty unless ``shaping`` or ``home``)
    shaping: bool         # whether the reward reads ``zone`` (progress or potential != 0)
    rewards: RewardTerms  # the reward per event
    steps: np.ndarray     # int64 (8,): padded-index change per action
    dx: np.ndarray        # int64 (8,): x change [cells] per action
    dy: np.ndarray        # int64 (8,): y change [cells] per action
    max_steps: int        # the episode's step limit [ticks]
    region: np.ndarray    # int64 (P,): the station region of each cell (-1: padding, none)
    regions: int          # k * k, the station vector's length
    forecast: int         # station forecast horizon [ticks]
    use_station: bool     # the station vector is part of the observation key
    onset: int            # the flood's calm ticks after reset [ticks]
    home: bool            # the map prior (:func:`home_plan`) is part of the observation key


def move(allowed, steps, i: int, a: int):
    """The move rule: ``(i', blocked)`` for action ``a`` from padded cell ``i``. A blocked
    move (``allowed[i * 8 + a] == 0``: an obstacle, the edge, or a diagonal squeeze) stays."""
    if allowed[i * 8 + a] == 0:
        return i, True
    return i + steps[a], False


def status_after_move(on_safe, on_hazard) -> int:
    """Where the episode stands after the move: on the safe zone, success; on hazard (moved
    into it, or water already there), failure; else running."""
    if on_safe:
        return SUCCEEDED
    if on_hazard:
        return FAILED
    return RUNNING


def status_after_tick(status: int, flooded, tick: int, max_steps: int) -> int:
    """After the flood advanced to ``tick``: a running episode fails when the agent's cell is
    now flooded, else times out once ``tick >= max_steps``; an ended one stays ended."""
    if status == RUNNING:
        if flooded:
            return FAILED
        if tick >= max_steps:
            return TIMED_OUT
    return status


def reward(rw: RewardTerms, status: int, blocked, shaping, d0: float, d1: float,
           p0: float = 0.0, p1: float = 0.0) -> float:
    """The reward of one step (``hazard_sim.world`` module docstring): the event's reward,
    ``step`` (+ ``blocked``, + ``timeout``) on a non-terminal step, plus the progress term
    ``progress * (d0 - d1)``, the prior's progress term ``progress_prior * (p0 - p1)`` and the
    potential term ``potential * (d0 - gamma_p * d1)`` (``d1`` read as 0 at success and
    failure), ``d0`` / ``d1`` the static zone distance [moves] before and after the step,
    ``p0`` / ``p1`` the distance the map prior read before the step (:func:`recall_distance`
    with recall, else the static one) at the two cells; read only when ``shaping``."""
    sh = 0.0
    if shaping:
        sh = rw.progress * (d0 - d1)
        if rw.progress_prior != 0.0:
            sh += rw.progress_prior * (p0 - p1)
        if rw.potential != 0.0:  # gamma * Phi(s') - Phi(s), Phi = -w d, Phi(terminal) = 0
            end = status == SUCCEEDED or status == FAILED
            sh += rw.potential * (d0 - (0.0 if end else rw.potential_gamma * d1))
    if status == SUCCEEDED:
        return rw.success + sh
    if status == FAILED:
        return rw.failure + sh
    r = rw.step + rw.blocked if blocked else rw.step
    if status == TIMED_OUT:
        r = r + rw.timeout
    return r + sh


def observation_key(buf, nn: int, sonar, s: int, station, kk: int) -> int:
    """The observation key E = (F, S, station), the bytes tabular learners index by, in
    ``buf``; returns its length ``nn + 4 + kk`` [bytes]. ``buf[:nn]`` holds the ``nn = n * n``
    window codes already (row-major, north first; 0 free or safe, 1 obstacle, 2 hazard), as the
    caller's representation reads them (``HazardWorld`` slices its live code array, the
    compiled kernel reads the static codes and the arrival field); this writes the 4 sonar
    ranges ``sonar[s:s + 4]`` (N, E, S, W [cells]) and the ``kk = k * k`` region codes
    ``station[:kk]`` (:func:`station_codes`; ``kk = 0`` without the station: the report's
    E = (F, S)) after it. With ``sensors.home`` the caller appends the map prior's two bytes
    (:func:`home_plan`). ``HazardWorld.key``, ``sensors.observation_key`` (the ROS agent's,
    from messages) and the kernel all build the key with this function. Plain loops: numba
    compiles them to a few instructions (a slice assignment costs it more than the copy)."""
    for d in range(4):
        buf[nn + d] = sonar[s + d]
    for g in range(kk):
        buf[nn + 4 + g] = station[g]
    return nn + 4 + kk


def station_codes(out, first, kk: int, tick: int, forecast: int) -> None:
    """The observation station's hazard-region vector at ``tick`` into ``out[:kk]``, from each
    region's first arrival tick ``first[g]`` [ticks]: 0 dry, 1 forecast (water within
    ``forecast`` ticks), 2 hazard (water in the region now)."""
    for g in range(kk):
        fa = first[g]
        out[g] = (1 if fa <= tick else 0) + (1 if fa <= tick + forecast else 0)


# home_plan's move order: the four orthogonal moves first, then the diagonals (action numbers)
HOME_ORDER = (0, 2, 4, 6, 1, 3, 5, 7)
WEST_ORDER = (6, 7, 5, 0, 4, 1, 3, 2)  # west_plan's: W, NW, SW, N, S, NE, SE, E
_DX = (0, 1, 1, 1, 0, -1, -1, -1)  # hazard_sim.gridgraph.ACTIONS
_DY = (-1, -1, 0, 1, 1, 1, 0, -1)
NO_WAY = 8  # a plan's first move when no cell of the window is a better place to be
HOME_GAIN_CAP = 15  # home_plan's gain is capped here [moves]


def window_search(win, n: int, order, dist, first, queue) -> int:
    """Breadth-first search inside an ``n x n`` window (codes ``win``, row-major, north first)
    from the robot's cell ``(c, c)``, ``c = n // 2``, over free cells (code 0; obstacles and
    water block; a diagonal move is refused when both orthogonal cells it passes are not free),
    trying the moves in ``order`` (action numbers). Fills ``dist[j]`` (moves) and ``first[j]``
    (the first move of the path) for every reached cell ``j`` and lists them in ``queue`` in the
    order reached; returns how many. ``dist`` must hold -1 and ``first`` ``NO_WAY`` on entry
    (only reached cells are written). The one search of :func:`home_plan` and
    :func:`west_plan`, plain Python on lists, compiled on arrays by the kernel."""
    c = n // 2
    start = c * n + c
    dist[start] = 0
    queue[0] = start
    tail = 1
    q = 0
    while q < tail:
        cur = queue[q]
        q += 1
        cy = cur // n
        cx = cur - cy * n
        for o in range(8):
            a = order[o]
            dx = _DX[a]
            dy = _DY[a]
            x = cx + dx
            y = cy + dy
            if x < 0 or x >= n or y < 0 or y >= n:
                continue
            j = y * n + x
            if dist[j] >= 0 or win[j] != 0:
                continue
            if dx != 0 and dy != 0 and win[cy * n + x] != 0 and win[y * n + cx] != 0:
                continue
            dist[j] = dist[cur] + 1
            first[j] = a if cur == start else first[cur]
            queue[tail] = j
            tail += 1
    return tail


def home_plan(win, zone, z0: int, zs: int, n: int, straight: bool = False):
    """The map prior of the observation: which way home is, on the robot's static map, through
    what it sees now.

    :func:`window_search` inside the ``n x n`` proximity window (the four orthogonal moves
    first, ``HOME_ORDER``), to the reached cell with the smallest ``zone`` value: the free-path
    distance [moves] to the safe zone on the static map (water ignored; the robot's map, not
    its sensors), ties to the fewest moves, then the search order. Window cell ``(r, col)``'s
    distance is ``zone[z0 + r * zs + col]``.

    Returns ``(first move, gain)``: the action (0-7) of the path's first step and how many moves
    nearer the safe zone its end is (``zone`` at the robot minus at the target, capped at
    ``HOME_GAIN_CAP``); ``(NO_WAY, 0)`` when no reachable cell is nearer. The first step is the
    search order's (orthogonal moves first), or with ``straight`` (``sensors.home_straight``)
    :func:`straight_first`'s: among the first steps of all the shortest window paths to the
    target, the one ending nearest it in straight-line (Euclidean) distance. On an open
    map the first move is a static shortest path's; where water stands on it, the way round it
    that the window shows. ``win`` and ``zone`` may be bytes / lists (the engine) or NumPy
    arrays. Here the search runs on Python lists; the kernel compiles :func:`window_search`,
    :func:`home_choice` and :func:`straight_first` and runs them on arrays."""
    nn = n * n
    dist, first, queue = [-1] * nn, [NO_WAY] * nn, [0] * nn
    tail = window_search(win, n, HOME_ORDER, dist, first, queue)
    k, gain = home_choice(zone, z0, zs, n, dist, queue, tail)
    if k == 0:
        return NO_WAY, 0
    if straight:
        return straight_first(win, n, dist, queue, k, first), gain
    return int(first[queue[k]]), gain


def home_choice(zone, z0: int, zs: int, n: int, dist, queue, tail: int):
    """:func:`home_plan`'s target among the ``tail`` cells :func:`window_search` reached:
    ``(its index in queue, gain [moves])``, ``(0, 0)`` when no reached cell is nearer home."""
    c = n // 2
    z_here = zone[z0 + c * zs + c]
    kbest = 0
    zbest = z_here
    dbest = 0
    for k in range(1, tail):
        j = queue[k]
        zj = zone[z0 + (j // n) * zs + j % n]
        if zj < zbest or (zj == zbest and dist[j] < dbest):
            kbest, zbest, dbest = k, zj, dist[j]
    if kbest == 0:
        return 0, 0
    return kbest, int(min(z_here - zbest, HOME_GAIN_CAP))


def straight_first(win, n: int, dist, queue, kbest: int, mask) -> int:
    """The first step (action 0-7) toward the window cell ``queue[kbest]`` that
    :func:`window_search` reached: among the robot's moves that start a shortest window path to
    it, the one whose end cell is nearest it in straight-line distance, ties to ``HOME_ORDER``.
    ``mask`` (``n * n`` ints, overwritten) receives per cell the bit set of such first moves;
    it is filled in the search's order, predecessors (``dist`` one less, the move allowed as
    the search allows it) first."""
    c = n // 2
    start = c * n + c
    mask[start] = 0
    for k in range(1, kbest + 1):
        j = queue[k]
        jy = j // n
        jx = j - jy * n
        want = dist[j] - 1
        m = 0
        for a in range(8):  # the move a from cell p onto j
            px = jx - _DX[a]
            py = jy - _DY[a]
            if px < 0 or px >= n or py < 0 or py >= n:
                continue
            p = py * n + px
            if dist[p] != want:
                continue
            if _DX[a] != 0 and _DY[a] != 0 and win[py * n + jx] != 0 and win[jy * n + px] != 0:
                continue
            m |= (1 << a) if p == start else mask[p]
        mask[j] = m
    t = queue[kbest]
    ty = t // n
    tx = t - ty * n
    m = mask[t]
    best = NO_WAY
    dbest = 0
    for o in range(8):
        a = HOME_ORDER[o]
        if (m >> a) & 1:
            ex = tx - c - _DX[a]
            ey = ty - c - _DY[a]
            d = ex * ex + ey * ey
            if best == NO_WAY or d < dbest:
                best, dbest = a, d
    return best


def west_plan(win, n: int):
    """A local plan toward the west (the ``plan`` / ``heading`` back-off keys):
    :func:`window_search` with the moves west first (``WEST_ORDER``), to the reached cell of
    the smallest column, then the fewest moves, then the smallest ``|row - c|``, then the
    smallest row. Returns ``(first move, progress)``: the action (0-7) of the path's first step
    and ``c - target column``; ``(NO_WAY, 0)`` when no free cell west of the robot's column is
    reachable."""
    nn = n * n
    dist, first, queue = [-1] * nn, [NO_WAY] * nn, [0] * nn
    tail = window_search(win, n, WEST_ORDER, dist, first, queue)
    return west_target(n, dist, first, queue, tail)


def west_target(n: int, dist, first, queue, tail: int):
    """:func:`west_plan`'s choice among the ``tail`` cells :func:`window_search` reached."""
    c = n // 2
    best = queue[0]
    b0, b1, b2, b3 = c, 0, 0, c
    for k in range(1, tail):
        j = queue[k]
        cy = j // n
        cx = j - cy * n
        k0, k1, k2, k3 = cx, dist[j], abs(cy - c), cy
        if (k0 < b0 or (k0 == b0 and (k1 < b1 or (k1 == b1 and (k2 < b2 or (k2 == b2
                                                                            and k3 < b3)))))):
            best = j
            b0, b1, b2, b3 = k0, k1, k2, k3
    if best == queue[0]:
        return NO_WAY, 0
    return int(first[best]), c - best % n


# the kinds of back-off key (:func:`level_key`; ``hazard_sim.sensors.key_abstraction``'s levels)
LEVEL_NEAR, LEVEL_LAYOUT, LEVEL_ROUTE, LEVEL_PLAN, LEVEL_HEADING, LEVEL_HOME, LEVEL_COMPASS = \
    1, 2, 3, 4, 5, 6, 7
#: a back-off choice's levels, finest first
LEVEL_KINDS = {"none": (), "near": (LEVEL_NEAR,), "layout": (LEVEL_LAYOUT,),
               "layout+near": (LEVEL_LAYOUT, LEVEL_NEAR), "route": (LEVEL_ROUTE,),
               "route+near": (LEVEL_ROUTE, LEVEL_NEAR), "plan": (LEVEL_PLAN,),
               "plan+near": (LEVEL_PLAN, LEVEL_NEAR),
               "plan+heading": (LEVEL_PLAN, LEVEL_HEADING), "home": (LEVEL_HOME,),
               "home+near": (LEVEL_HOME, LEVEL_NEAR),
               "home+compass": (LEVEL_HOME, LEVEL_COMPASS)}
HAZARD_CELL = 2  # a window code: water (0 free, 1 obstacle; hazard_sim.grid.HAZARD, tested)


def sonar_bins(src, nn: int) -> int:
    """The sonar-bins byte of an observation key, whose 4 ranges N, E, S, W [cells] are at
    ``src[nn:nn + 4]``: each range's bin (1 -> 0, 2-3 -> 1, 4-7 -> 2, 8+ -> 3), 2 bits per
    direction from bit 0."""
    b = 0
    for d in range(4):
        v = src[nn + d]
        b |= (0 if v <= 1 else (1 if v <= 3 else (2 if v <= 7 else 3))) << (2 * d)
    return b


def level_key(kind: int, src, n: int, out, wd: int, ring: int, fa: int, prog: int, bins: int,
              hoff: int) -> int:
    """The back-off key of kind ``kind`` (``LEVEL_*``) of the observation key ``src`` into
    ``out``; returns its length [bytes]. ``src``: the ``n x n`` window codes (row-major, the
    robot at ``(n // 2, n // 2)``), then the 4 sonar ranges N, E, S, W; with the map prior its
    two bytes at ``src[hoff:hoff + 2]``. What the caller has at hand already: ``wd`` the
    water-directions byte (bit 0 water in a window row north of the robot's, 1 east of its
    column, 2 south, 3 west), ``ring`` :func:`wet_ring` (read by ``heading`` / ``compass``),
    ``fa``, ``prog`` :func:`west_plan` (read by ``plan`` / ``heading``), ``bins``
    :func:`sonar_bins` (read by ``route``, ``plan``, ``home``). The levels, as
    ``hazard_sim.sensors.key_abstraction`` documents them:

    * ``near``: the 3 x 3 codes round the robot (clipped to the window), ``wd``;
    * ``layout``: the window with water read as free, then ``near``;
    * ``route``: ``near``, a byte of west-open rows (bit ``i``: window row ``c - 3 + i`` free
      in every column west of the robot's), ``bins``;
    * ``plan``: ``near``, ``fa``, ``prog``, ``bins``;
    * ``heading``: ``fa``, ``prog``, ``wd``, ``ring``;
    * ``home``: ``near``, the map prior's two bytes, ``bins``;
    * ``compass``: the map prior's two bytes, ``wd``, ``ring``.

    Plain Python on bytes (the engine's learners) and compiled on arrays by the kernel."""
    c = n // 2
    nn = n * n
    L = 0
    if kind == LEVEL_COMPASS or kind == LEVEL_HEADING:
        out[0] = src[hoff] if kind == LEVEL_COMPASS else fa
        out[1] = src[hoff + 1] if kind == LEVEL_COMPASS else prog
        out[2] = wd
        out[3] = ring
        return 4
    if kind == LEVEL_LAYOUT:
        for j in range(nn):
            v = src[j]
            out[L] = 0 if v == HAZARD_CELL else v
            L += 1
    for r in range(max(0, c - 1), min(n, c + 2)):
        for col in range(max(0, c - 1), min(n, c + 2)):
            out[L] = src[r * n + col]
            L += 1
    out[L] = wd
    L += 1
    if kind == LEVEL_NEAR or kind == LEVEL_LAYOUT:
        return L
    if kind == LEVEL_PLAN:
        out[L] = fa
        out[L + 1] = prog
        L += 2
    elif kind == LEVEL_HOME:
        out[L] = src[hoff]
        out[L + 1] = src[hoff + 1]
        L += 2
    elif kind == LEVEL_ROUTE:
        rows = 0
        for i in range(7):  # window rows c-3 .. c+3, free west of the robot's column
            r = c - 3 + i
            if r < 0 or r >= n:
                continue
            clear = True
            for col in range(c):
                if src[r * n + col] != 0:
                    clear = False
                    break
            if clear:
                rows |= 1 << i
        out[L] = rows
        L += 1
    else:  # not a kind of level: the near key
        return L
    out[L] = bins
    return L + 1


def wet_ring(win, n: int) -> int:
    """Bit ``a`` set when the robot's neighbour in action ``a``'s direction holds water (code 2
    in the ``n x n`` window ``win``; neighbours outside the window read dry)."""
    c = n // 2
    ring = 0
    for a in range(8):
        x = c + _DX[a]
        y = c + _DY[a]
        if 0 <= x < n and 0 <= y < n and win[y * n + x] == 2:
            ring |= 1 << a
    return ring


def open_moves(win, n: int) -> int:
    """The moves the proximity window shows open: bit ``a`` set when action ``a``'s target
    cell next to the robot (window cell ``(c + dx, c + dy)``, ``c = n // 2``) is free now (code 0
    in ``win``, row-major; obstacles, water and cells outside the window are not) and, for a
    diagonal, not both orthogonal cells it passes are not free (the engine's no-squeeze rule,
    with water counted as closed). 0 when none is."""
    c = n // 2
    out = 0
    for a in range(8):
        dx = _DX[a]
        dy = _DY[a]
        x = c + dx
        y = c + dy
        if x < 0 or x >= n or y < 0 or y >= n or win[y * n + x] != 0:
            continue
        if dx != 0 and dy != 0 and win[c * n + x] != 0 and win[y * n + c] != 0:
            continue
        out |= 1 << a
    return out


def recall_observe(win, seen, zone, z0: int, zs: int, n: int, far: float, margin: int) -> bool:
    """The map prior's memory of water (``sensors.recall``): mark every cell the ``n x n``
    proximity window ``win`` (codes, row-major; window cell ``(r, col)`` is padded cell
    ``z0 + r * zs + col``) shows wet (code 2) in ``seen`` (one byte per padded cell, bit 0), and
    with ``margin`` > 0 (``sensors.recall_margin``) every cell within ``margin`` cells of it
    (Chebyshev distance, clipped to the padded grid) as near water (bit 1). Water never
    recedes, so a cell once seen wet stays closed to the way home, and water seen keeps
    spreading. Returns whether a newly marked cell was on a way home in ``zone`` (the distances
    in force, ``< far``): only then does :func:`recall_distance` change anything."""
    changed = False
    rows = len(seen) // zs
    for r in range(n):
        base = z0 + r * zs
        for c in range(n):
            if win[r * n + c] == 2:
                j = base + c
                if seen[j] & 1 == 0:
                    seen[j] = seen[j] | 1
                    if zone[j] < far:
                        changed = True
                    if margin > 0:
                        jr = j // zs
                        jc = j - jr * zs
                        for y in range(max(0, jr - margin), min(rows, jr + margin + 1)):
                            for x in range(max(0, jc - margin), min(zs, jc + margin + 1)):
                                k = y * zs + x
                                if seen[k] & 2 == 0:
                                    seen[k] = seen[k] | 2
                                    if zone[k] < far:
                                        changed = True
    return changed


def recall_distance(static, seen, safe, W: int, far: float, out, queue, cost: int,
                    pool_cell, pool_next) -> None:
    """The free-path distance [moves] to the safe zone on the static map with every cell seen
    wet (``seen`` bit 0) closed as well (padded grid, one value per cell in ``out``): a search
    from the safe cells that are neither obstacles (``static`` code 1; the padding is) nor seen
    wet, a diagonal refused when both orthogonal cells it passes are closed (the engine's move
    rule). Every move costs 1, and ``cost`` more [moves] onto a cell near water (``seen`` bit 1,
    ``sensors.recall_margin_cost``): counted for every cell of the way but the safe cell it
    ends on. Breadth-first when ``cost`` is 0 (``queue``: int scratch of one entry per cell),
    else Dijkstra with a bucket queue (Dial's algorithm: the costs are whole moves, so
    ``cost + 2`` circular buckets of entry lists; ``pool_cell`` / ``pool_next``: int scratch of
    ``9 * len(out)`` entries each). Shortest distances are unique, so the numbers do not
    depend on the queue (a binary heap gave the same). Unreached cells, and distances of
    ``far`` or more, read ``far``, as :func:`hazard_sim.world.zone_distance` on the padded grid
    does. With nothing seen it equals the static ``zone``."""
    P = static.shape[0]
    tail = 0
    for i in range(P):
        out[i] = -1.0
        if safe[i] != 0 and static[i] != 1 and seen[i] & 1 == 0:
            out[i] = 0.0
            queue[tail] = i
            tail += 1
    C = cost + 2  # buckets: more than the longest move (1 + cost), so distances never collide
    heads = np.full(max(C, 1), -1, np.int64)
    used = 0
    pending = 0
    if cost != 0:
        for k in range(tail):  # every source in bucket 0
            pool_cell[used] = queue[k]
            pool_next[used] = heads[0]
            heads[0] = used
            used += 1
        pending = tail
        tail = 0
    q = 0
    d = 0  # the bucket queue's distance now [moves]
    while q < tail or pending > 0:
        if cost == 0:  # breadth-first: the queue is in distance order
            cur = queue[q]
            q += 1
            dist = out[cur]
        else:  # the next entry of the least non-empty bucket; skip it if improved since
            e = heads[d % C]
            if e < 0:
                d += 1
                continue
            heads[d % C] = pool_next[e]
            pending -= 1
            cur = pool_cell[e]
            if out[cur] < d:
                continue
            dist = out[cur]
        for a in range(8):
            dx = _DX[a]
            dy = _DY[a]
            j = cur + dy * W + dx
            if static[j] == 1 or seen[j] & 1:
                continue
            if dx != 0 and dy != 0:
                o1 = cur + dx
                o2 = cur + dy * W
                if (static[o1] == 1 or seen[o1] & 1) and (static[o2] == 1 or seen[o2] & 1):
                    continue
            step = 1
            if seen[j] & 2:
                step += cost
            nd = dist + step
            if out[j] >= 0.0 and out[j] <= nd:
                continue
            out[j] = nd
            if cost == 0:
                queue[tail] = j
                tail += 1
            else:
                b2 = (d + step) % C
                pool_cell[used] = j
                pool_next[used] = heads[b2]
                heads[b2] = used
                used += 1
                pending += 1
    for i in range(P):
        if out[i] < 0.0 or out[i] > far:
            out[i] = far
