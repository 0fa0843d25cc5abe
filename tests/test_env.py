import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hazard_sim  # noqa: F401  (registers the ids)
from hazard_sim.env import HazardRelocationEnv
from hazard_sim.generator import benchmark_map
from hazard_sim.grid import GridMap


@pytest.mark.parametrize("flood", list("ABCDE"))
def test_check_env_passes(flood):
    check_env(gym.make("HazardRelocation-v0", size=32, flood=flood,
                       render_mode="ansi").unwrapped, skip_render_check=False)


def test_make_with_kwargs_and_named_ids():
    env = gym.make("HazardRelocation-v0", size=64, density="dense", flood="E")
    obs, info = env.reset(seed=0)
    assert env.unwrapped.world.map.shape == (64, 64)
    assert env.unwrapped.flood.kind == "E" and env.unwrapped.density == "dense"
    assert set(obs) == {"proximity", "sonar", "station"}
    assert obs["proximity"].shape == (8, 8) and obs["station"].shape == (4,)
    assert isinstance(info["key"], bytes) and len(info["key"]) == 68  # E = (F, S) by default
    for i in ("HazardRelocation-32x32-sparse-A-v0", "HazardRelocation-128x128-dense-E-v0"):
        assert i in gym.registry
    e2 = gym.make("hazard_sim:HazardRelocation-v0", size=32, flood="d")
    assert e2.unwrapped.flood.kind == "D"


def test_seeded_reset_gives_the_same_episode():
    def run(seed):
        env = gym.make("HazardRelocation-32x32-dense-E-v0")
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        keys = [info["key"]]
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            keys.append(info["key"])
            done = term or trunc
        return keys, info["status"]
    assert run(4) == run(4)


def test_benchmark_pairs_and_options():
    env = HazardRelocationEnv(size=32, density="dense")
    bm = benchmark_map(32, "dense", 3)
    _, info = env.reset(seed=1, options={"map_index": 3, "pair_index": 7})
    sx, sy, gx, gy = bm.pairs[7]
    assert info["map_index"] == 3 and info["agent"] == (sx, sy) and info["goal"] == (gx, gy)
    _, info = env.reset(seed=1)
    idx = info["map_index"]
    pairs = {tuple(p[:2]) for p in benchmark_map(32, "dense", idx).pairs}
    assert info["agent"] in pairs
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['pair'\]"):
        env.reset(options={"pair": 1})
    with pytest.raises(ValueError, match=r"pair_index must be an int in \[0, 99\]"):
        env.reset(options={"pair_index": 100})


def test_custom_map_file(tmp_path):
    p = tmp_path / "tiny.map"
    p.write_text("S.....\nS.@..R\nS.....\n")
    env = HazardRelocationEnv(map=str(p), flood="D", sensors={"regions": 2})
    _, info = env.reset(seed=0)
    assert info["agent"] == (5, 1)
    obs, r, term, trunc, info = env.step(6)
    assert info["agent"] == (4, 1)


def test_render_modes():
    env = HazardRelocationEnv(size=32, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    lines = text.splitlines()
    assert len(lines) == 32 and all(len(l) == 32 for l in lines)
    assert text.count("R") == 1 and text.count("G") == 1 and "S" in text
    env = HazardRelocationEnv(size=32, render_mode="rgb_array", cell_pixels=5)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (160, 160, 3) and img.dtype == np.uint8


@pytest.mark.parametrize("kwargs, match", [
    (dict(size=4), r"size must be in \[8, 1024\] \[cells\]"),
    (dict(density="x"), "density must be one of"),
    (dict(flood="Z"), "flood type must be one of"),
    (dict(flood_params={"spede": 1}), "unknown flood parameter"),
    (dict(render_mode="human"), "render_mode must be one of"),
    (dict(pairs="all"), "pairs must be one of"),
    (dict(map_index=10), r"map_index must be an int in \[0, 9\]"),
    (dict(map_index=2.7), r"map_index must be an int in \[0, 9\], got 2.7"),
    (dict(map_index=True), r"map_index must be an int in \[0, 9\], got True"),
    (dict(sensors={"window": 0}), "window"),
])
def test_bad_env_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HazardRelocationEnv(**kwargs)


def test_bad_action():
    env = HazardRelocationEnv(size=32)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be an int in"):
        env.step(8)
    env.step(np.int64(3))  # numpy ints are fine


def test_env_refuses_bool_actions_fractional_cells_and_indices():
    env = HazardRelocationEnv(size=32)
    env.reset(seed=0)
    for bad in (True, False, np.bool_(True), 2.0, 8, -1):
        with pytest.raises(ValueError, match="action must be an int in"):
            env.step(bad)
    with pytest.raises(ValueError, match=r"map_index must be an int in \[0, 9\], got 2.7"):
        env.reset(options={"map_index": 2.7})
    with pytest.raises(ValueError, match=r"pair_index must be an int in \[0, 99\], got 1.5"):
        env.reset(options={"map_index": 0, "pair_index": 1.5})
    with pytest.raises(ValueError, match=r"start must be an \(x, y\) pair of ints, got \(30.5, 5\)"):
        env.reset(options={"start": (30.5, 5), "goal": (0, 5)})


def test_env_refuses_unplayable_map_with_file_and_reason(tmp_path):
    p = tmp_path / "walled.map"
    p.write_text("S@...\nS@...\nS@..R\n")
    with pytest.raises(ValueError, match=f"{p}: the safe zone cannot be reached from the start"):
        HazardRelocationEnv(map=str(p))
    p.write_text("SS\nSS\n")
    with pytest.raises(ValueError, match="no open start cell"):
        HazardRelocationEnv(map=p)
    with pytest.raises(ValueError, match="no open start cell"):
        HazardRelocationEnv(map=GridMap.from_text("SS\nSS\n"))
