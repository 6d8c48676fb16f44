"""The Gymnasium adapters: registered by ``import swarmjax``, gymnasium's own environment checker
passes, whole episodes play, seeding follows Gymnasium, and the vector env matches the single env
step for step."""

import subprocess
import sys
import textwrap

import gymnasium as gym
import jax
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from swarmjax.env.gym import SwarmGymEnv, SwarmVectorEnv
from adapter_env import small_env_setup

ENV_ID = "swarmjax/SwarmCAE-v0"


@pytest.fixture(scope="module")
def setup():
    return small_env_setup()


@pytest.fixture(scope="module")
def gym_env(setup):
    return gym.make(ENV_ID, **setup)


def _python(code: str) -> None:
    """Runs ``code`` in a fresh interpreter, which fails the test if the code fails."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


def test_import_gymnasium_and_swarmjax_is_all_gym_make_needs():
    _python("""
        import gymnasium, swarmjax
        from gymnasium.utils.env_checker import check_env

        env = gymnasium.make("swarmjax/SwarmCAE-v0")
        check_env(env.unwrapped, skip_render_check=True)
    """)


def test_import_swarmjax_registers_on_gymnasium_import_without_loading_the_adapter():
    _python("""
        import sys, warnings
        import swarmjax
        assert not {"gymnasium", "jax", "swarmjax.env.gym"} & set(sys.modules)

        import gymnasium

        spec = gymnasium.spec("swarmjax/SwarmCAE-v0")
        assert (spec.entry_point, spec.vector_entry_point) == (
            "swarmjax.env.gym:SwarmGymEnv", "swarmjax.env.gym:SwarmVectorEnv"
        )
        assert gymnasium.__spec__.loader is gymnasium.__loader__ and "swarmjax.env.gym" not in sys.modules
        with warnings.catch_warnings(record=True) as caught:  # registering again changes nothing
            warnings.simplefilter("always")
            swarmjax._register_gym_env()
        assert not caught, [str(w.message) for w in caught]
        assert gymnasium.spec("swarmjax/SwarmCAE-v0") is spec
    """)


def test_a_module_prefixed_id_imports_swarmjax_and_reaches_the_adapter():
    _python("""
        import gymnasium
        from swarmjax.errors import SwarmjaxError

        try:  # an unknown map: the adapter is found and raises before building anything
            gymnasium.make("swarmjax:swarmjax/SwarmCAE-v0", city="atlantis")
        except SwarmjaxError as e:
            assert "atlantis" in str(e)
        else:
            raise AssertionError("the adapter did not run")
    """)


def test_check_env_passes(gym_env):
    check_env(gym_env.unwrapped, skip_render_check=True)


def test_masked_random_episode_terminates(gym_env):
    obs, _ = gym_env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(500):
        valid = np.flatnonzero(gym_env.unwrapped.action_masks())
        obs, reward, terminated, truncated, info = gym_env.step(int(rng.choice(valid)))
        assert gym_env.observation_space.contains(obs)
        if terminated:
            break
    assert terminated and not truncated
    assert set(info) >= {"success", "survival", "time_s", "return"} and reward == info["return"]


def test_a_seed_repeats_and_no_seed_draws_fresh_entropy(setup):
    def first_key(seed):
        env = SwarmGymEnv(**setup)
        env.reset(seed=seed)
        return np.asarray(jax.random.key_data(env._key))

    np.testing.assert_array_equal(first_key(7), first_key(7))
    assert not np.array_equal(first_key(None), first_key(None))


def test_vector_env_matches_the_single_env_step_for_step(setup, gym_env):
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **setup)
    assert isinstance(vec.unwrapped, SwarmVectorEnv) and vec.observation_space.contains(vec.reset(seed=5)[0])
    obs, _ = vec.reset(seed=5)
    steps, autoreset = [(obs, None, None, np.zeros(2, bool))], np.zeros(2, bool)
    ended = np.zeros(2, int)
    while ended.min() < 2 and len(steps) < 400:  # two episodes each, so an autoreset step in between
        actions = np.argmax(vec.unwrapped.action_masks(), axis=-1)
        obs, reward, terminated, truncated, info = vec.step(actions)
        steps.append((obs, actions, (reward, terminated), autoreset))
        autoreset = terminated
        ended += terminated
        assert not truncated.any() and (not terminated.any() or (info["_success"] == terminated).all())
    assert ended.min() >= 2
    single = gym_env.unwrapped
    for i in range(2):
        for t, (vec_obs, actions, outcome, was_reset) in enumerate(steps):
            if t == 0 or was_reset[i]:
                obs, _ = single.reset(seed=5 + i) if t == 0 else single.reset()
                mine = (0.0, False)
            else:
                obs, reward, terminated, _, _ = single.step(actions[i])
                mine = (reward, terminated)
            if outcome is not None:
                assert np.isclose(outcome[0][i], mine[0], atol=1e-5) and outcome[1][i] == mine[1], (i, t)
            for name, x in obs.items():
                np.testing.assert_allclose(vec_obs[name][i], x, rtol=1e-5, atol=1e-5, err_msg=f"{name} {i} {t}")


def test_the_vector_env_takes_the_two_autoreset_modes_it_implements():
    from swarmjax.errors import SwarmjaxError

    with pytest.raises(SwarmjaxError, match="NextStep or SameStep"):
        SwarmVectorEnv(2, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
