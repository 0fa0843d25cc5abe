from collections import deque

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hazard_sim import FloodConfig, GridMap, HazardWorld, generate_map
from hazard_sim.grid import HAZARD, OBSTACLE
from hazard_sim.replay import run_episode
from hazard_sim.world import ACTIONS
from hazard_sim.generator import benchmark_map
from hazard_sim.gridgraph import chebyshev_distance_to, dilate
from segway_agent import planner
from segway_agent.planner import action_towards, best_effort_action, plan, plan_reference
from segway_agent.policies import AStarPolicy, make_policy


def bfs_moves(codes, start, safe):
    """Reference: fewest moves to any safe cell, same move rules, hazard blocked."""
    h, w = codes.shape
    dist = {start: 0}
    q = deque([start])
    while q:
        x, y = q.popleft()
        if safe[y, x] and (x, y) != start:
            return dist[(x, y)]
        for dx, dy in ACTIONS:
            nx, ny = x + dx, y + dy
            if not (0 <= nx < w and 0 <= ny < h) or codes[ny, nx] != 0 or (nx, ny) in dist:
                continue
            if dx and dy and codes[y, nx] == OBSTACLE and codes[ny, x] == OBSTACLE:
                continue
            dist[(nx, ny)] = dist[(x, y)] + 1
            q.append((nx, ny))
    return None


def check_path(codes, start, path):
    cur = start
    for nxt in path:
        dx, dy = nxt[0] - cur[0], nxt[1] - cur[1]
        assert max(abs(dx), abs(dy)) == 1
        assert codes[nxt[1], nxt[0]] == 0, "path enters an obstacle or hazard"
        if dx and dy:
            assert not (codes[cur[1], nxt[0]] == OBSTACLE and codes[nxt[1], cur[0]] == OBSTACLE), \
                "path squeezes between two obstacles"
        cur = nxt


HAND = GridMap.from_text("""\
S.........
S.@@@@@@..
S.@....@..
S.@.@@.@..
S......@.R
""")


def test_hand_made_map_optimal_and_legal():
    codes = HAND.codes()
    p = plan(codes, (9, 4), HAND.safe)
    assert p.found
    check_path(codes, (9, 4), p.path)
    assert p.ticks == bfs_moves(codes, (9, 4), HAND.safe) == 11  # up the east side, over the top
    assert HAND.safe[p.path[-1][1], p.path[-1][0]]


def test_no_corner_cutting():
    m = GridMap.from_text("S.@\nS@.\n")
    p = plan(m.codes(), (2, 1), m.safe)
    assert not p.found  # the only way out is the diagonal between two obstacles


@given(seed=st.integers(0, 10**6), density=st.sampled_from(["sparse", "dense"]),
       wet=st.integers(0, 30))
def test_astar_matches_bfs_on_random_maps(seed, density, wet):
    m = generate_map(16, density=density, seed=seed)
    rng = np.random.default_rng(seed)
    codes = m.codes()
    free = np.argwhere((codes == 0) & ~m.safe)
    for y, x in free[rng.choice(len(free), size=min(wet, len(free) - 1), replace=False)]:
        codes[y, x] = HAZARD
    sy, sx = free[rng.integers(len(free))]
    codes[sy, sx] = 0
    p = plan(codes, (int(sx), int(sy)), m.safe)
    ref = bfs_moves(codes, (int(sx), int(sy)), m.safe)
    if ref is None:
        assert not p.found
    else:
        assert p.found and p.ticks == ref
        check_path(codes, (int(sx), int(sy)), p.path)


def test_forecast_avoids_water_that_has_not_arrived_yet():
    m = GridMap.from_text("S.......\nS.......\nS.......\n")
    arrival = np.full(m.shape, 2**31 - 1, np.int32)
    arrival[1, 4] = 3   # the straight path enters (4, 1) at tick 3: flooded by then
    arrival[1, 5] = 2
    p = plan(m.codes(), (7, 1), m.safe, arrival=arrival, t0=0)
    assert p.found and (4, 1) not in p.path and (5, 1) not in p.path
    no_fc = plan(m.codes(), (7, 1), m.safe)
    assert (4, 1) in no_fc.path or (5, 1) in no_fc.path  # without a forecast it walks into it


def test_goal_target_and_margin():
    m = GridMap.from_text("S.....\nS.....\nS.....\nS.....\n")
    p = plan(m.codes(), (5, 3), m.safe, goal=(0, 0))
    assert p.path[-1] == (0, 0) or m.safe[p.path[-1][1], p.path[-1][0]]
    codes = m.codes()
    codes[1, 3] = HAZARD
    p = plan(codes, (5, 1), m.safe, margin=1)
    assert all(max(abs(x - 3), abs(y - 1)) > 1 for x, y in p.path if not m.safe[y, x])
    with pytest.raises(ValueError, match="not a safe-zone cell"):
        plan(m.codes(), (5, 3), m.safe, goal=(3, 3))


def test_best_effort_moves_away_from_water():
    m = GridMap.from_text("S..@...\nS..@...\nS..@...\n")
    codes = m.codes()
    codes[1, 6] = HAZARD
    assert not plan(codes, (5, 1), m.safe).found
    a = best_effort_action(codes, (5, 1), m.safe)
    dx, dy = ACTIONS[a]
    assert dx <= 0  # never towards the water on the east


def test_helpers():
    mask = np.zeros((5, 5), bool)
    mask[2, 2] = True
    d = chebyshev_distance_to(mask)
    assert d[0, 0] == 2 and d[2, 4] == 2 and d[2, 2] == 0
    assert dilate(mask, 1).sum() == 9
    assert action_towards((3, 3), (2, 2)) == 7  # NW
    with pytest.raises(ValueError, match="not a neighbour"):
        action_towards((3, 3), (5, 3))


@pytest.mark.parametrize("flood", list("ABCDE"))
def test_astar_policy_with_forecast_rescues_on_benchmark(flood):
    bm = benchmark_map(32, "dense", 0)
    w = HazardWorld(bm.map, FloodConfig(flood))
    ok = 0
    for j in range(10):
        sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
        w.reset(np.random.default_rng(j), start=(sx, sy), goal=(gx, gy))
        pol = AStarPolicy(forecast=True)
        ep = run_episode(w, pol.act)
        ok += ep.success
        for x, y in ep.path:
            assert not bm.map.obstacles[y, x]
    assert ok == 10


def test_astar_now_replans_as_the_flood_grows():
    bm = benchmark_map(32, "sparse", 0)
    w = HazardWorld(bm.map, FloodConfig("A"))
    w.reset(0, start=tuple(int(v) for v in bm.pairs[0][:2]))
    pol = make_policy("a*-now")
    run_episode(w, pol.act)
    assert pol.replans >= 1
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("dijkstra")


# --- the compiled search against the Python reference ------------------------------------------
needs_numba = pytest.mark.skipif(planner.numba is None, reason="numba is not installed")


def same_plan(a, b):
    return (a.found, a.path, a.expanded, a.reason) == (b.found, b.path, b.expanded, b.reason)


@needs_numba
@given(seed=st.integers(0, 10**6), size=st.sampled_from([8, 16, 33]),
       density=st.sampled_from(["sparse", "dense"]), flood=st.sampled_from(list("ABCDE")),
       ticks=st.integers(0, 40), margin=st.integers(0, 2), forecast=st.booleans(),
       to_goal=st.booleans(), cap=st.sampled_from([None, 0, 5, 50]))
def test_compiled_plan_equals_the_reference(seed, size, density, flood, ticks, margin, forecast,
                                            to_goal, cap):
    """Same path, same expansions, on random maps part-flooded by every flood type, with and
    without the forecast, towards the zone or a goal, with margins and expansion caps."""
    m = generate_map(size, density=density, seed=seed)
    w = HazardWorld(m, FloodConfig(flood))
    rng = np.random.default_rng(seed)
    w.reset(rng)
    for _ in range(ticks):
        w.advance()
    codes = w.codes()
    free = np.argwhere((codes == 0) & ~m.safe)
    if not len(free):
        return
    sy, sx = free[rng.integers(len(free))]
    safe_cells = np.argwhere(m.safe)
    gy, gx = safe_cells[rng.integers(len(safe_cells))]
    kw = dict(goal=(int(gx), int(gy)) if to_goal else None,
              arrival=w.arrival if forecast else None, t0=w.tick, margin=margin,
              max_expansions=cap)
    a = plan(codes, (int(sx), int(sy)), m.safe, **kw)
    b = plan_reference(codes, (int(sx), int(sy)), m.safe, **kw)
    assert same_plan(a, b)
    if a.found:
        assert a.flat is not None and a.flat.tolist() == [y * size + x for x, y in a.path]


@needs_numba
@pytest.mark.parametrize("size,density", [(32, "dense"), (64, "sparse"), (128, "sparse")])
def test_compiled_plan_equals_the_reference_on_benchmark_maps(size, density):
    bm = benchmark_map(size, density, 1)
    for flood in "AE":
        w = HazardWorld(bm.map, FloodConfig(flood))
        zone = chebyshev_distance_to(bm.map.safe)
        for j in range(0, 100, 9):
            sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
            w.reset(np.random.default_rng(j), start=(sx, sy), goal=(gx, gy))
            for _ in range(j % 30):
                w.advance()
            for kw in ({}, {"arrival": w.arrival, "t0": w.tick}, {"goal": (gx, gy)},
                       {"margin": 1}, {"arrival": w.arrival, "t0": w.tick, "margin": 2}):
                a = plan(w.codes(), (sx, sy), bm.map.safe, zone_distance=zone, **kw)
                b = plan_reference(w.codes(), (sx, sy), bm.map.safe, zone_distance=zone, **kw)
                assert same_plan(a, b)


def play(world, policy, start, goal, seed):
    world.reset(np.random.default_rng(seed), start=start, goal=goal)
    policy.reset(world)
    actions = []
    while not world.done:
        actions.append(policy.act(world))
        world.step(actions[-1])
    return actions, world.status, policy.replans, policy.fallbacks


@needs_numba
@pytest.mark.parametrize("name", ["a*", "a*-now"])
@pytest.mark.parametrize("flood", list("ABCDE"))
def test_astar_policies_act_the_same_compiled_and_in_python(name, flood, monkeypatch):
    """Whole episodes of ``a*`` (forecast) and ``a*-now`` (replanning): the same actions, outcome,
    replans and fallbacks with the compiled planner and path check as with the reference."""
    bm = benchmark_map(32, "sparse", 2)
    w = HazardWorld(bm.map, FloodConfig(flood))
    for j in range(0, 100, 7):
        sx, sy, gx, gy = (int(v) for v in bm.pairs[j])
        monkeypatch.setenv("HAZARD_KERNEL", "1")
        fast = play(w, make_policy(name), (sx, sy), (gx, gy), j)
        monkeypatch.setenv("HAZARD_KERNEL", "0")
        slow = play(w, make_policy(name), (sx, sy), (gx, gy), j)
        assert fast == slow


def test_reference_is_used_without_the_compiled_search(monkeypatch):
    monkeypatch.setenv("HAZARD_KERNEL", "0")
    assert not planner.compiled()
    p = plan(HAND.codes(), (9, 4), HAND.safe)
    assert p.found and p.flat is None and p.ticks == 11


def test_plan_refuses_bad_shapes_and_goals():
    m = GridMap.from_text("S.....\nS.....\n")
    with pytest.raises(ValueError, match="not a safe-zone cell"):
        plan(m.codes(), (5, 1), m.safe, goal=(9, 9))
    with pytest.raises(ValueError, match="outside"):
        plan(m.codes(), (6, 1), m.safe)
    with pytest.raises(ValueError, match="arrival field has shape"):
        plan(m.codes(), (5, 1), m.safe, arrival=np.zeros((3, 3), np.int32))


# --- whole A* episodes compiled (segway_agent.baseline_episodes) against the Python loop ---------
def _astar_runs(make, scenario, kernel, maps=(0, 1, 2), pairs=20):
    import json
    from segway_agent.evaluation import evaluate
    pols = []

    def made():
        pols.append(make())
        return pols[-1]

    ev = evaluate(made, scenario, maps=maps, pairs=pairs, kernel=kernel)
    # as JSON: a NaN mean over no successes equals itself; the RNG state says every tie-break
    # draw was the same
    return json.dumps([ev.to_dict(), ev.steps,
                       [(p.replans, p.fallbacks, p.rng.bit_generator.state["state"]) for p in pols]])


ASTAR_CASES = [dict(forecast=True), dict(forecast=False), dict(forecast=True, target="goal"),
               dict(forecast=False, target="goal"), dict(forecast=True, margin=3)]


@pytest.mark.parametrize("flood", list("ABCDE"))
@pytest.mark.parametrize("speed", [0.0, 3.0])  # 3: fast water, no dry path: best-effort moves
def test_compiled_astar_episodes_equal_the_python_loop(flood, speed):
    from hazard_sim.scenario import Scenario
    from segway_agent import baseline_episodes as astar_episodes
    from hazard_sim import build
    sc = Scenario(size=32, density="dense", flood_type=flood, flood_speed=speed)
    world = HazardWorld(benchmark_map(32, "dense", 0).map, build.flood_config(sc))
    fallbacks = 0
    for kw in ASTAR_CASES:
        assert astar_episodes.applies(AStarPolicy(**kw), world)
        fast = _astar_runs(lambda: AStarPolicy(**kw), sc, None)
        slow = _astar_runs(lambda: AStarPolicy(**kw), sc, False)
        assert fast == slow, kw
        fallbacks += sum(p[1] for p in __import__("json").loads(fast)[2])
    if speed:
        assert fallbacks > 0  # the best-effort move and its random ties were exercised


def test_compiled_astar_episodes_gate():
    """The no-forecast margin (a dilated hazard), HAZARD_KERNEL=0 and kernel=False keep the
    Python loop; its results are the reference's either way."""
    from hazard_sim.scenario import Scenario
    from segway_agent import baseline_episodes as astar_episodes
    world = HazardWorld(benchmark_map(32, "sparse", 0).map, FloodConfig("A"))
    assert not astar_episodes.applies(AStarPolicy(forecast=False, margin=1), world)
    assert astar_episodes.applies(AStarPolicy(forecast=False), world)
    sc = Scenario(size=32, flood_type="B")
    a = _astar_runs(lambda: AStarPolicy(forecast=False, margin=1), sc, None, maps=(0,), pairs=10)
    b = _astar_runs(lambda: AStarPolicy(forecast=False, margin=1), sc, False, maps=(0,), pairs=10)
    assert a == b


def test_compiled_astar_episodes_on_a_larger_map():
    """128x128, the size the speed target is measured at: a* and a*-now, floods A and E."""
    from hazard_sim.scenario import Scenario
    for flood in "AE":
        sc = Scenario(size=128, flood_type=flood)
        for name in ("a*", "a*-now"):
            fast = _astar_runs(lambda: make_policy(name), sc, None, maps=(3,), pairs=8)
            slow = _astar_runs(lambda: make_policy(name), sc, False, maps=(3,), pairs=8)
            assert fast == slow, (flood, name)


def test_zone_cache_is_not_fooled_by_a_reused_array_id():
    """AStarPolicy caches the zone distance per safe mask; it keyed the cache by ``id(safe)``,
    which a new array takes once the old one is freed (the agent node builds a mask per
    message), and then planned with the old map's distances."""
    pol = AStarPolicy()
    a = np.zeros((6, 6), bool)
    a[0, 0] = True
    old = id(a)
    assert pol._zone(a)[5, 5] == 5
    del a
    for _ in range(1000):  # CPython hands the freed object's memory to the next array
        b = np.zeros((6, 6), bool)
        if id(b) == old:
            break
        del b
    else:  # none did (the cache holds the old one now): any new array must still be right
        b = np.zeros((6, 6), bool)
    b[5, 5] = True
    assert pol._zone(b)[5, 5] == 0 and pol._zone(b)[0, 0] == 5


@pytest.mark.parametrize("flood", list("ABCDE"))
def test_compiled_random_episodes_equal_the_python_loop(flood):
    """The random baseline compiled (segway_agent.baseline_episodes): the same outcomes, ticks
    and RNG state as RandomPolicy in the Python loop."""
    from hazard_sim.scenario import Scenario
    from segway_agent import baseline_episodes
    from segway_agent.policies import RandomPolicy
    sc = Scenario(size=32, flood_type=flood)
    assert baseline_episodes.applies(RandomPolicy(0), HazardWorld(benchmark_map(32, "sparse", 0).map,
                                                                  FloodConfig(flood)))
    fast = _astar_runs_random(sc, None)
    assert fast == _astar_runs_random(sc, False)


def _astar_runs_random(sc, kernel):
    import json
    from segway_agent.evaluation import evaluate
    from segway_agent.policies import RandomPolicy
    pols = []

    def made():
        pols.append(RandomPolicy(3))
        return pols[-1]

    ev = evaluate(made, sc, maps=(0, 1), pairs=15, kernel=kernel)
    return json.dumps([ev.to_dict(), ev.steps, [p.rng.bit_generator.state["state"] for p in pols]])
