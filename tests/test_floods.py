import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hazard_sim import FloodConfig, GridMap, HazardWorld, NEVER, generate_map
from hazard_sim.floods import _geodesic, _seed_cells
from hazard_sim.generator import benchmark_map

import reference

OPEN = GridMap(np.zeros((24, 30), bool), np.pad(np.ones((24, 1), bool), ((0, 0), (0, 29))))


def _masks(world, ticks):
    out = [world.hazard_mask().copy()]
    for _ in range(ticks):
        world.advance()
        out.append(world.hazard_mask().copy())
    return out


@given(kind=st.sampled_from("ABCDE"), seed=st.integers(0, 10**6),
       spread=st.sampled_from(["euclidean", "geodesic"]))
def test_floods_are_monotone_and_spare_safe_zone_and_obstacles(kind, seed, spread):
    m = generate_map(24, density="dense", seed=seed)
    w = HazardWorld(m, FloodConfig(kind, spread=spread), max_steps=60)
    w.reset(seed)
    masks = _masks(w, 60)
    assert not masks[0].any()
    for a, b in zip(masks, masks[1:]):
        assert not (a & ~b).any(), "water receded"
    assert not (masks[-1] & (m.safe | m.obstacles)).any()
    # the field and the simulation agree
    for t, mask in enumerate(masks):
        assert np.array_equal(mask, w.arrival <= t)


@pytest.mark.parametrize("kind, centre", [("A", (15, 12)), ("B", (29, 0)), ("C", (29, 23))])
def test_pings_grow_from_their_origin(kind, centre):
    fc = FloodConfig(kind, onset=3)
    field = fc.arrival(OPEN)
    open_ = ~(OPEN.obstacles | OPEN.safe)
    ref = reference.ping_arrival(OPEN.shape, centre, fc.speed, born=4, open_=open_)
    ref[~open_] = NEVER
    assert np.array_equal(field, ref)
    assert field[centre[1], centre[0]] == 4  # the origin floods first, at onset + 1
    # at every tick the flooded set is a disc: radius speed * (t - born)
    yy, xx = np.mgrid[:24, :30]
    d = np.hypot(xx - centre[0], yy - centre[1])
    for t in (4, 10, 30):
        assert np.array_equal(field <= t, open_ & (d <= fc.speed * (t - 4) + 1e-9))


@pytest.mark.parametrize("edge", ["right", "left", "top", "bottom"])
@pytest.mark.parametrize("speed", [0.5, 1.0, 1.5])
def test_linear_front_is_straight_and_advances_dd_per_tick(edge, speed):
    m = GridMap(np.zeros((20, 20), bool), _corner())
    field = FloodConfig("D", speed=speed, edge=edge).arrival(m)
    lines = field if edge in ("top", "bottom") else field.T  # rows of equal distance
    if edge in ("right", "bottom"):
        lines = lines[::-1]
    open_lines = [row[row < NEVER] for row in lines]
    for dist, row in enumerate(open_lines):
        assert len(set(row.tolist())) == 1, "front is not straight"
        assert row[0] == math.floor(dist / speed + 1e-9) + 1
    for t in range(1, 15):
        covered = sum(1 for row in open_lines if row[0] <= t)
        assert covered == min(20, math.ceil(speed * t - 1e-9))


def _corner():
    s = np.zeros((20, 20), bool)
    s[10, 10] = True  # one safe cell in the middle; the front must skip it
    return s


def test_random_pings_burst_and_lull():
    fc = FloodConfig("E", ping_rate=0.4)
    pings = fc.pings(OPEN, np.random.default_rng(0), horizon=400)
    per_tick = np.bincount([b for _, _, b in pings], minlength=402)[1:401]
    assert (per_tick == 0).sum() > 50, "no lulls"
    assert (per_tick >= 2).sum() > 10, "no bursts"
    assert abs(per_tick.mean() - 0.4) < 0.1
    for x, y, _ in pings:
        assert not OPEN.safe[y, x]


def test_random_pings_grow_like_a_up_to_max_radius():
    fc = FloodConfig("E", ping_rate=0.02, max_radius=3)
    rng = np.random.default_rng(7)
    pings = fc.pings(OPEN, np.random.default_rng(7), horizon=100)
    field = fc.arrival(OPEN, rng, horizon=100)
    open_ = ~OPEN.safe
    ref = np.full(OPEN.shape, NEVER, np.int64)
    for cx, cy, b in pings:
        ping = reference.ping_arrival(OPEN.shape, (cx, cy), fc.speed, b, open_, cap=3)
        ref = np.minimum(ref, ping)
    assert len(pings) > 0
    assert np.array_equal(field, ref)


def test_geodesic_water_goes_around_walls():
    obst = np.zeros((15, 15), bool)
    obst[2:15, 7] = True  # a wall with a gap at the top
    safe = np.zeros_like(obst)
    safe[:, 0] = True
    m = GridMap(obst, safe)
    euc = FloodConfig("C", speed=1.0).arrival(m)
    geo = FloodConfig("C", speed=1.0, spread="geodesic").arrival(m)
    assert (geo >= euc).all()
    # behind the wall, low down, geodesic water comes much later (it must go over the top)
    assert geo[14, 5] - euc[14, 5] >= 10
    assert np.array_equal(geo[:, 7][obst[:, 7]], np.full(13, NEVER))


def test_geodesic_unbounded_multi_source_matches_min_of_single_sources():
    m = benchmark_map(32, "dense", 1).map
    fc = FloodConfig("E", spread="geodesic", max_radius=math.inf, ping_rate=0.05)
    multi = fc.arrival(m, np.random.default_rng(3), horizon=60)
    pings = fc.pings(m, np.random.default_rng(3), horizon=60)
    single = np.full(m.shape, NEVER, np.int64)
    for cx, cy, b in pings:
        open_ = ~(m.obstacles | m.safe)
        d = _geodesic(open_, _seed_cells(open_, cx, cy))
        t = np.where(np.isfinite(d), b + np.ceil(d / fc.speed - 1e-9), NEVER)
        single = np.minimum(single, t)
    single[m.obstacles | m.safe] = NEVER
    assert np.array_equal(multi, single)


@pytest.mark.parametrize("kwargs, match", [
    (dict(kind="F"), "flood type must be one of A, B, C, D, E"),
    (dict(kind="A", speed=0), "flood speed must be > 0"),
    (dict(kind="A", speed=float("nan")), "speed"),
    (dict(kind="A", onset=-1), r"flood onset must be in \[0, 10000000\] \[ticks\]"),
    (dict(kind="D", edge="up"), "edge must be one of"),
    (dict(kind="E", ping_rate=-0.1), "ping_rate"),
    (dict(kind="E", max_radius=-1), "max_radius"),
    (dict(kind="A", spread="fast"), "spread must be one of"),
])
def test_bad_flood_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FloodConfig(**kwargs)


def test_flood_from_dict_rejects_unknown_keys():
    assert FloodConfig.from_dict({"kind": "b", "speed": 1}).kind == "B"
    with pytest.raises(ValueError, match=r"unknown flood parameter\(s\) \['sped'\]"):
        FloodConfig.from_dict({"kind": "A", "sped": 1})


def test_initial_hazard_cells_are_flooded_from_tick_zero():
    m = GridMap.from_text("S.....\nS..#..\nS.....\n")
    f = FloodConfig("B", onset=50).arrival(m)
    assert f[1, 3] == 0 and (np.delete(f.ravel(), 9) > 50).all()
