import numpy as np
import pytest
from hypothesis import given, strategies as st

from hazard_sim import FloodConfig, HazardWorld, SensorConfig, generate_map
from hazard_sim.sensors import ObservationStation, observation_key, region_bounds, sonar_table

import reference


@given(seed=st.integers(0, 10**6), kind=st.sampled_from("ABCDE"), window=st.integers(1, 10),
       sonar_range=st.integers(1, 12), regions=st.integers(1, 6), forecast=st.integers(0, 20),
       size=st.integers(8, 30), ticks=st.integers(0, 40),
       density=st.sampled_from(["sparse", "dense"]))
def test_sensors_match_naive_reference(seed, kind, window, sonar_range, regions, forecast, size,
                                       ticks, density):
    m = generate_map(size, density=density, seed=seed)
    sensors = SensorConfig(window=window, sonar_range=sonar_range, regions=regions,
                           forecast=forecast, station=True)
    w = HazardWorld(m, FloodConfig(kind), sensors, max_steps=200)
    rng = np.random.default_rng(seed)
    w.reset(rng)
    for _ in range(ticks):
        if w.done:
            break
        w.step(int(rng.integers(8)))
        hazard_now = w.arrival <= w.tick
        ref = reference.proximity(m.obstacles, hazard_now, w.agent, window)
        assert np.array_equal(w.proximity(), ref)
        assert np.array_equal(w.sonar(), reference.sonar(m.obstacles, w.agent, sonar_range))
        ref = reference.station(w.arrival, w.tick, regions, forecast)
        assert np.array_equal(w.station_vector(), ref)
        key = w.key()
        assert len(key) == sensors.key_size
        assert key == observation_key(w.proximity().ravel().tolist(), w.sonar().tolist(),
                                      w.station_vector().tolist())


def test_even_window_placement_is_as_documented():
    m = generate_map(16, seed=0)
    w = HazardWorld(m, FloodConfig("A"), SensorConfig(window=4))
    w.reset(0, start=(12, 7))
    # F[i, j] = cell (x - 2 + j, y - 2 + i): two cells north/west, one south/east
    expect = m.obstacles[5:9, 10:14].astype(np.uint8)
    assert np.array_equal(w.proximity(), expect)


def test_off_map_reads_as_obstacle_and_sonar_caps():
    m = generate_map(16, seed=0)
    w = HazardWorld(m, FloodConfig("A"), SensorConfig(window=8, sonar_range=3))
    w.reset(0, start=(15, 0) if not m.obstacles[0, 15] else None)
    x, y = w.agent
    f = w.proximity()
    assert (f[: 4 - y, :] == 1).all() if y < 4 else True
    assert (f[:, 4 + (15 - x) + 1:] == 1).all()
    assert w.sonar().max() <= 3 and w.sonar().min() >= 1


def test_sonar_table_directions():
    obst = np.zeros((5, 5), bool)
    obst[0, 2] = True
    t = sonar_table(obst, 10)
    assert t[2, 2].tolist() == [2, 3, 3, 3]  # N obstacle 2 away; E, S, W edges 3 away
    assert t[1, 2, 0] == 1


def test_station_regions_and_forecast():
    arrival = np.full((8, 8), 2**31 - 1, np.int32)
    arrival[0, 7] = 10  # north-east region of a 2x2 partition
    st = ObservationStation((8, 8), regions=2, forecast=5)
    st.prepare(arrival)
    assert st.vector(0).tolist() == [0, 0, 0, 0]
    assert st.vector(5).tolist() == [0, 1, 0, 0]
    assert st.vector(10).tolist() == [0, 2, 0, 0]
    assert st.vector(4).tolist() == [0, 0, 0, 0]  # cache works backwards too


def test_region_bounds_cover_the_side():
    for n in range(1, 40):
        for k in range(1, n + 3):
            b = region_bounds(n, k)
            assert b[0][0] == 0 and b[-1][1] == n
            assert all(b[i][1] == b[i + 1][0] for i in range(k - 1))
            for c in range(n):
                lo, hi = b[c * k // n]
                assert lo <= c < hi
    assert region_bounds(2, 4) == [(0, 1), (1, 1), (1, 2), (2, 2)]  # empty blocks allowed


@pytest.mark.parametrize("kwargs, match", [
    (dict(window=0), r"sensor window must be in \[1, 64\]"), (dict(sonar_range=0), "sonar_range"),
    (dict(regions=0), "regions"), (dict(forecast=-1), "forecast"), (dict(window=2.5), "window"),
])
def test_bad_sensor_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SensorConfig(**kwargs)
