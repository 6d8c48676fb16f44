"""The Gymnasium adapter passes gymnasium's own environment checker and plays whole episodes."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from swarmjax.env import EnvConfig
from swarmjax.env.gym import SwarmGymEnv
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import sample_bank
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges


@pytest.fixture(scope="module")
def gym_env():
    city, _ = procedural_city(2)
    config = EnvConfig()
    return SwarmGymEnv(city, config, BankGenerator(sample_bank(city, config, ScenarioRanges(), 4, seed=3)))


def test_check_env_passes(gym_env):
    check_env(gym_env, skip_render_check=True)


def test_masked_random_episode_terminates(gym_env):
    obs, _ = gym_env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(500):
        valid = np.flatnonzero(gym_env.action_masks())
        obs, reward, terminated, truncated, info = gym_env.step(int(rng.choice(valid)))
        assert gym_env.observation_space.contains(obs)
        if terminated:
            break
    assert terminated and not truncated
    assert set(info) >= {"success", "survival", "time_s", "return"} and reward == info["return"]
