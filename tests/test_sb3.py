"""Stable-Baselines3 through both Gymnasium adapters (skipped without torch): SB3's environment
checker passes the single env, PPO learns through it and through the vector env's SB3 ``VecEnv``,
and that ``VecEnv`` plays what SB3's own ``DummyVecEnv`` of single envs plays, step for step."""

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from swarmjax.env.gym import SwarmGymEnv  # noqa: E402
from swarmjax.env.sb3 import SwarmSB3VecEnv  # noqa: E402
from adapter_env import small_env_setup  # noqa: E402


@pytest.fixture(scope="module")
def setup():
    return small_env_setup()


@pytest.fixture(scope="module")
def batch(setup):
    """Two environments, one compiled batch for the tests that share it."""
    return SwarmSB3VecEnv(2, **setup)


def _learn(env, n_steps: int) -> PPO:
    model = PPO("MultiInputPolicy", env, n_steps=n_steps, batch_size=16, n_epochs=1, device="cpu", seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # else SB3 leaves an empty SB3-<time> directory
    return model.learn(total_timesteps=n_steps * model.n_envs)


def test_sb3_checker_passes_the_single_env(setup):
    check_env(SwarmGymEnv(**setup), skip_render_check=True)


def test_ppo_learns_through_the_single_env(setup):
    model = _learn(SwarmGymEnv(**setup), n_steps=32)
    assert model.num_timesteps == 32


def test_ppo_learns_through_the_vector_env(batch):
    model = _learn(batch, n_steps=32)
    assert model.n_envs == 2 and model.num_timesteps == 64


def test_the_vector_env_plays_what_a_dummy_vec_env_of_single_envs_plays(setup, batch):
    single = DummyVecEnv([lambda: SwarmGymEnv(**setup) for _ in range(2)])
    batch.seed(5), single.seed(5)
    obs, want = batch.reset(), single.reset()
    ended = np.zeros(2, int)
    for t in range(400):
        for name, x in want.items():
            np.testing.assert_allclose(obs[name], x, rtol=1e-5, atol=1e-5, err_msg=f"{name} at step {t}")
        if ended.min() >= 2:  # two episodes each: the reset in between is SB3's same-step one
            break
        masks = np.stack(batch.env_method("action_masks"))
        np.testing.assert_array_equal(masks, np.stack(single.env_method("action_masks")))
        actions = np.argmax(masks, axis=-1)
        obs, reward, done, infos = batch.step(actions)
        want, want_reward, want_done, want_infos = single.step(actions)
        np.testing.assert_allclose(reward, want_reward, atol=1e-5)
        np.testing.assert_array_equal(done, want_done)
        for i in np.flatnonzero(done):
            for key in ("success", "survival", "time_s", "return"):
                assert np.isclose(infos[i][key], want_infos[i][key], atol=1e-5), (key, i, t)
            for name, x in want_infos[i]["terminal_observation"].items():
                np.testing.assert_allclose(infos[i]["terminal_observation"][name], x, rtol=1e-5, atol=1e-5)
        ended += done
    assert ended.min() >= 2
