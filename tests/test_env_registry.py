"""Every registered Gymnasium id passes the env checker and runs vectorised (MiniGrid's habit:
a configuration is tested the moment it is registered)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hazard_sim  # noqa: F401  (registers the ids)

IDS = sorted(i for i in gym.registry if i.startswith("HazardRelocation"))


def test_every_benchmark_cell_is_registered():
    assert len(IDS) == 1 + 3 * 2 * 5


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_and_make_vec(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync")
    obs, _ = vec.reset(seed=3)
    assert obs["proximity"].shape[0] == 2
    for _ in range(5):
        obs, reward, term, trunc, _ = vec.step(np.array([6, 6]))
    assert reward.shape == (2,)
    vec.close()
