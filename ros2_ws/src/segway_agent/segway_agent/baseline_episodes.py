"""The baselines' evaluation episodes compiled: :class:`~.policies.AStarPolicy` and
:class:`~.policies.RandomPolicy` in numba.

A fast path, not a second definition (as :mod:`.kernel` is for the learned policies). The
policy (:meth:`~.policies.AStarPolicy.act_full`), the planner (:func:`.planner.plan_reference`,
compiled as :func:`.planner._astar`) and the world (:class:`hazard_sim.world.HazardWorld`) stay
the readable reference. Here one call plays all of a map's episodes: per step the policy's
"does the rest of the plan still hold" test, a replan when it does not (the planner's own
:func:`.planner._astar`, with ``coded``: it reads the cell codes of the current tick from the
static codes and the episode's arrival field instead of a codes array, a cell being hazard at
tick ``t`` when its arrival is ``<= t``, as ``HazardWorld.codes()`` marks it), the best-effort move when no dry
path exists (:func:`.planner.best_effort_action`, its ties broken by the policy's own NumPy
``Generator``, drawn with numba's implementation, checked by :func:`.kernel.draws_match`), and
the engine's step (:func:`.kernel._step`, :mod:`hazard_sim.core`'s functions). The Python
episode loop spent about 8 microseconds a step in ``HazardWorld.step`` and the policy's
``act``; the planner itself was a fifth of it.

Results are the same as the Python loop's, action for action (``tests/test_planner.py``
compares whole episodes, outcomes, ticks, replans and fallbacks on every flood type, with and
without the forecast, both targets). The gate (:func:`applies`): numba, ``HAZARD_KERNEL`` not 0,
the world's settings in the kernel's gate, NumPy's draws reproduced, and a margin only with the
forecast (the no-forecast margin dilates the hazard: the Python loop runs it).

The random baseline (:func:`random_episodes`) is the same engine step with one
``rng.integers(8)`` per step from the policy's ``Generator``; its episodes run to the step
limit or the water, and were the slowest of the baselines in the Python loop.
"""

from __future__ import annotations

import numpy as np

from hazard_sim.core import RUNNING
from hazard_sim.floods import NEVER
from hazard_sim.grid import HAZARD, OBSTACLE

from hazard_sim.world import N_ACTIONS

from . import kernel as K
from .planner import _DUMMY_B as _NO_WET
from .planner import _DX, _DY, DIAGONAL_COST, _astar, compiled

njit = K.njit


@njit(cache=True)
def _hazard(sta, fld, tick, y, x):
    """Whether cell ``(x, y)`` is hazard at ``tick`` (``HazardWorld.codes()`` == HAZARD: the
    world marks every cell whose arrival has come, over its static code)."""
    return sta[y, x] == HAZARD or fld[y, x] <= tick


@njit(cache=True)
def _obstacle(sta, fld, tick, y, x):
    """Whether ``HazardWorld.codes()`` says OBSTACLE at ``(x, y)`` at ``tick`` (obstacles never
    flood in the engine's fields, but the codes are what the policy reads)."""
    return sta[y, x] == OBSTACLE and fld[y, x] > tick


@njit(cache=True)
def _holds(sta, fld, path, k0, n, ax, ay, forecast, tick, margin):
    """:func:`.planner._path_ok` on the codes of ``tick``: the rest ``path[k0:n]`` starts next
    to the agent, no cell of it is closed now, and (forecast) each is entered before its water."""
    if k0 >= n:
        return False
    w = sta.shape[1]
    if max(abs(path[k0] % w - ax), abs(path[k0] // w - ay)) != 1:
        return False
    for k in range(k0, n):
        x = path[k] % w
        y = path[k] // w
        if sta[y, x] != 0 or fld[y, x] <= tick:
            return False
        if forecast and fld[y, x] <= tick + (k - k0 + 1) + margin:
            return False
    return True


@njit(cache=True)
def _towards(x, y, c, w):
    """:func:`.planner.action_towards` from ``(x, y)`` to the neighbouring flat cell ``c``."""
    dx = c % w - x
    dy = c // w - y
    for a in range(8):
        if _DX[a] == dx and _DY[a] == dy:
            return a
    return -1


@njit(cache=True)
def _shut(sta, fld, tick, cx, cy):
    h, w = sta.shape
    return cx < 0 or cx >= w or cy < 0 or cy >= h or _obstacle(sta, fld, tick, cy, cx)


@njit(cache=True)
def _best_effort(sta, fld, tick, safe, zone, forecast, x, y, rng, cands):
    """:func:`.planner.best_effort_action` (``target_distance`` = the zone distance, ties at
    random from the policy's ``rng``)."""
    h, w = sta.shape
    nc = 0
    best_d = 0
    best_t = 0.0
    for a in range(8):
        dx = _DX[a]
        dy = _DY[a]
        nx = x + dx
        ny = y + dy
        if _shut(sta, fld, tick, nx, ny):
            continue
        if dx != 0 and dy != 0 and _shut(sta, fld, tick, nx, y) and _shut(sta, fld, tick, x, ny):
            continue  # no squeezing between two obstacles
        if _hazard(sta, fld, tick, ny, nx):  # codes != 0: only free cells
            continue
        if forecast:
            danger = -min(int(fld[ny, nx]), NEVER)
        else:
            danger = 0
            for yy in range(max(0, ny - 3), min(h, ny + 4)):
                for xx in range(max(0, nx - 3), min(w, nx + 4)):
                    if _hazard(sta, fld, tick, yy, xx):
                        danger += 1
        tgt = zone[ny, nx]
        if nc == 0 or danger < best_d or (danger == best_d and tgt < best_t):
            best_d, best_t = danger, tgt
            cands[0] = a
            nc = 1
        elif danger == best_d and tgt == best_t:
            cands[nc] = a
            nc += 1
    if nc == 0:
        return 0  # boxed in: the engine leaves the agent in place
    if nc == 1:
        return cands[0]
    return cands[rng.integers(0, nc)]


@njit(cache=True)
def _episodes(cw, fields, field_of, starts, goals, safe, zone, forecast, use_goal, margin, rng,
              out_status, out_ticks, counts):
    """Every episode ``ep`` from cell ``starts[ep]`` (goal ``goals[ep]``) on arrival field
    ``fields[field_of[ep]]`` (padded as the kernel's); ``counts`` += [replans, fallbacks]."""
    h, w, W, pad = cw.height, cw.width, cw.W, cw.pad
    H = fields.shape[1] // W
    sta_p, allo, saf, zon_p = cw.static[0], cw.allowed[0], cw.safe[0], cw.zone[0]
    sta = sta_p.reshape(H, W)[pad:pad + h, pad:pad + w]
    n = h * w
    cap = 4 * h * w + 16
    stamp = np.zeros(n, np.int32)
    g = np.empty(n, np.float64)
    f = np.empty(n, np.float64)
    ticks = np.empty(n, np.int64)
    parent = np.empty(n, np.int64)
    pos = np.empty(n, np.int64)
    heap = np.empty(n, np.int64)
    path = np.empty(n, np.int64)
    cands = np.zeros(8, np.int64)
    st = np.zeros(6, np.int64)
    gen = 0
    for ep in range(starts.shape[0]):
        field = fields[field_of[ep]]
        fld = field.reshape(H, W)[pad:pad + h, pad:pad + w]
        x, y = starts[ep, 0], starts[ep, 1]
        gx, gy = goals[ep, 0], goals[ep, 1]
        st[0] = (y + pad) * W + x + pad
        st[1], st[2], st[3], st[4], st[5] = x, y, 0, RUNNING, 0
        plan_n = -1  # no plan (the policy's reset); else the plan's length, ``k`` its next cell
        k = 0
        while st[4] == RUNNING:
            ax, ay, tick = st[1], st[2], st[3]
            if plan_n >= 0 and _holds(sta, fld, path, k, plan_n, ax, ay, forecast, tick, margin):
                a = _towards(ax, ay, path[k], w)
                k += 1
            else:
                counts[0] += 1
                k = 0
                if safe[ay, ax]:
                    plan_n = 0  # already safe: an empty plan, stay
                    a = 0
                else:
                    gen += 1
                    # the planner's own search, on the codes of this tick
                    found, _, out = _astar(sta, safe, use_goal, gx, gy, zone, forecast, fld,
                                           tick, margin, False, _NO_WET, ax, ay, cap,
                                           DIAGONAL_COST, stamp, gen, g, f, ticks, parent, pos,
                                           heap, True)
                    if found:
                        m = out.shape[0]
                        path[:m] = out
                        plan_n = m
                        a = _towards(ax, ay, path[0], w)
                        k = 1
                    else:
                        plan_n = -1
                        counts[1] += 1
                        a = _best_effort(sta, fld, tick, safe, zone, forecast, ax, ay, rng,
                                         cands)
            K._step(cw, sta_p, allo, saf, field, zon_p, zon_p, st, a)
        out_status[ep] = st[4]
        out_ticks[ep] = st[3]


@njit(cache=True)
def _random_episodes(cw, fields, field_of, starts, rng, n_actions, out_status, out_ticks):
    """:class:`~.policies.RandomPolicy`'s episodes: one ``rng.integers(n_actions)`` a step."""
    pad, W = cw.pad, cw.W
    sta_p, allo, saf, zon_p = cw.static[0], cw.allowed[0], cw.safe[0], cw.zone[0]
    st = np.zeros(6, np.int64)
    for ep in range(starts.shape[0]):
        field = fields[field_of[ep]]
        x, y = starts[ep, 0], starts[ep, 1]
        st[0] = (y + pad) * W + x + pad
        st[1], st[2], st[3], st[4], st[5] = x, y, 0, RUNNING, 0
        while st[4] == RUNNING:
            K._step(cw, sta_p, allo, saf, field, zon_p, zon_p, st, rng.integers(0, n_actions))
        out_status[ep] = st[4]
        out_ticks[ep] = st[3]


def applies(policy, world) -> bool:
    """Whether ``policy``'s episodes on ``world`` run compiled (see the module docstring)."""
    from .policies import AStarPolicy, RandomPolicy
    if type(policy) is AStarPolicy:
        if not (compiled() and (policy.forecast or policy.margin == 0)):
            return False
    elif type(policy) is not RandomPolicy:
        return False
    return (K.numba is not None and not K.disabled_by_env()
            and K._within(K.WORLD_SETTINGS, K.world_settings(world)) and K.draws_match())


def episodes(policy, world, pairs, rngs) -> tuple[np.ndarray, np.ndarray]:
    """``policy``'s episodes on ``world`` (an A* or the random policy, :func:`applies`), as
    :func:`astar_episodes` plays them."""
    from .policies import RandomPolicy
    if type(policy) is RandomPolicy:
        return random_episodes(policy, world, pairs, rngs)
    return astar_episodes(policy, world, pairs, rngs)


def _fields(wa, world, rngs, n):
    """The episodes' padded arrival fields and which one each episode reads."""
    if world.flood.kind == "E":  # a field per episode, from the world's own draws
        fields = np.stack([wa._padded(world.flood_field(r)) for r in rngs]) if n else \
            np.zeros((0, wa.fields.shape[1]), np.int32)
        return np.ascontiguousarray(fields), np.arange(n, dtype=np.int64)
    return wa.fields[:1], np.zeros(n, np.int64)  # A-D: the map's one field


def _prepare(world, pairs, rngs):
    """What both baselines' episodes start from: the pairs as ``int64 (n, 4)``, the world's
    arrays, the episodes' fields (:func:`_fields`) and zeroed ``status`` / ``ticks``."""
    pairs = np.asarray(pairs, np.int64).reshape(-1, 4)
    n = len(pairs)
    wa = K.WorldArrays([world])
    fields, field_of = _fields(wa, world, rngs, n)
    return pairs, wa, fields, field_of, np.zeros(n, np.int64), np.zeros(n, np.int64)


def random_episodes(policy, world, pairs, rngs) -> tuple[np.ndarray, np.ndarray]:
    """:class:`~.policies.RandomPolicy`'s episodes (its ``rng`` advances as in the loop)."""
    pairs, wa, fields, field_of, status, ticks = _prepare(world, pairs, rngs)
    _random_episodes(wa.cell, fields, field_of, np.ascontiguousarray(pairs[:, :2]), policy.rng,
                     N_ACTIONS, status, ticks)
    return status, ticks


def astar_episodes(policy, world, pairs, rngs) -> tuple[np.ndarray, np.ndarray]:
    """``policy``'s episodes on ``world``, episode ``i`` from pair ``pairs[i]`` (start x, y,
    safe point x, y) with its flood drawn from ``rngs[i]`` as ``world.reset(rngs[i], ...)``
    draws it, the policy reset before each, as :func:`~.evaluation.evaluate`'s loop plays them.
    Returns ``(status, ticks)`` per episode; the policy's ``replans``, ``fallbacks`` and RNG
    advance as they would there (its ``last_plan`` is not kept)."""
    pairs, wa, fields, field_of, status, ticks = _prepare(world, pairs, rngs)
    counts = np.zeros(2, np.int64)
    policy.reset(world)
    safe = np.ascontiguousarray(world.map.safe)
    zone = np.ascontiguousarray(policy._zone(world.map.safe), np.float64)
    _episodes(wa.cell, fields, field_of,
              np.ascontiguousarray(pairs[:, :2]), np.ascontiguousarray(pairs[:, 2:]), safe, zone,
              bool(policy.forecast), policy.target == "goal", int(policy.margin), policy.rng,
              status, ticks, counts)
    policy.replans += int(counts[0])
    policy.fallbacks += int(counts[1])
    policy.reset(world)
    return status, ticks
