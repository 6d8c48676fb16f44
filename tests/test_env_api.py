"""The environment API: jit vs eager, vmap vs a Python loop (over the environments of one city),
determinism, no retracing, specs.

(The auto-reset wrapper is checked inside the invariant scan of ``test_env_invariants``.)"""

import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.env import AutoResetWrapper, EnvConfig, SwarmEnv, dynamics, greedy_policy
from swarmjax.env import wrappers
from swarmjax.env.types import EnvParams
from swarmjax.env.wrappers import reset_width
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import sample_bank
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges


@pytest.fixture(scope="module")
def setup():
    city, _ = procedural_city(5)
    config = EnvConfig()
    bank = BankGenerator(sample_bank(city, config, ScenarioRanges(), 6, seed=11))
    env = SwarmEnv(city, config, bank)
    return env, bank, jax.jit(env.reset), jax.jit(env.step)


def _play(reset, step, key, params, n):
    state, ts = reset(key, params)
    out = [ts]
    for _ in range(n):
        state, ts = step(state, greedy_policy(None, ts.observation))
        out.append(ts)
    return state, out


def _assert_trees_close(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            x, y = jax.random.key_data(x), jax.random.key_data(y)
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-5)


def test_jit_matches_eager(setup):
    env, _, reset, step = setup
    key, params = jax.random.key(0), env.default_params()
    jit_state, jit_ts = _play(reset, step, key, params, 1)
    with jax.disable_jit():
        eager_state, eager_ts = _play(env.reset, env.step, key, params, 1)
    _assert_trees_close(jit_state, eager_state)
    _assert_trees_close(jit_ts, eager_ts)


def test_vmap_matches_python_loop(setup):
    env, _, reset, step = setup
    keys = jax.random.split(jax.random.key(1), 3)
    talents = jnp.stack([env.default_params().talents * s for s in (0.8, 1.0, 1.1)])
    params = jax.vmap(lambda t: env.default_params().replace(talents=t))(talents)
    vreset, vstep = jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))
    policy = jax.vmap(greedy_policy, in_axes=(None, 0))
    batch_state, ts = vreset(keys, params)
    for _ in range(5):
        batch_state, ts = vstep(batch_state, policy(None, ts.observation))
    for i in range(3):
        single, _ = _play(reset, step, keys[i], jax.tree.map(lambda x: x[i], params), 5)
        _assert_trees_close(single, jax.tree.map(lambda x: x[i], batch_state))


def test_a_batch_of_environments_shares_one_city(setup):
    env = setup[0]
    state = jax.eval_shape(env.reset, jax.random.key(0), env.default_params())[0]
    cities = jax.tree.map(lambda x: jnp.stack([x, x]), env.city)
    states = jax.tree.map(lambda x: jax.ShapeDtypeStruct((2, *x.shape), x.dtype), state)
    run = functools.partial(dynamics.run_until_decision, env.config)
    with pytest.raises(ValueError, match="one city"):
        jax.eval_shape(jax.vmap(run), cities, states)


def test_same_key_same_episode(setup):
    env, _, reset, step = setup
    a, _ = _play(reset, step, jax.random.key(7), env.default_params(), 30)
    b, _ = _play(reset, step, jax.random.key(7), env.default_params(), 30)
    _assert_trees_close(a, b)
    c, _ = _play(reset, step, jax.random.key(8), env.default_params(), 30)
    assert not np.array_equal(np.asarray(a.search.u_out), np.asarray(c.search.u_out))


def test_no_retracing_when_scenarios_change(setup):
    env, bank, _, _ = setup

    @jax.jit
    @chex.assert_max_traces(n=1)
    def episode_start(key, scenario):
        state, ts = env.reset_to(key, env.default_params(), scenario)
        return env.step(state, jnp.argmax(ts.observation.action_mask))

    for i in range(bank.num_scenarios):
        state, _ = episode_start(jax.random.key(i), bank.get(i))
        assert int(state.scenario.goal) == int(bank.bank.goal[i])


def test_an_episode_starts_where_running_the_clock_would_leave_it(setup):
    # A reset finds its first decision without the tick loop (`dynamics.first_decision`): nobody is
    # busy at the start, so the loop could not tick. Run the clock from reset states, in a batch
    # (the packed loop) and one at a time: the bank's scenarios, with UAV ranges from too short for
    # any suspect to long enough for all, and missions over at once (no UGV robots, no suspects).
    env, bank, _, _ = setup
    n = 48
    scenario = jax.vmap(bank.get)(jnp.arange(n) % bank.num_scenarios)
    ugv = ~dynamics.is_uav(env.config)
    case = np.arange(n) % 3
    scenario = scenario.replace(
        robots=jnp.where(jnp.asarray(case == 1)[:, None] & ugv, 0, scenario.robots),
        bld_mask=scenario.bld_mask & jnp.asarray(case != 2)[:, None],
    )
    talents = jnp.tile(env.default_params().talents, (n, 1))
    talents = talents.at[:, 2].set(jnp.geomspace(1.0, 3e4, n, dtype=jnp.float32))
    keys = jax.random.split(jax.random.key(3), n)
    state, ts = jax.jit(jax.vmap(env.reset_to))(keys, EnvParams(talents=talents), scenario)
    done = np.asarray(state.done)
    assert not done[case == 0].any() and done[case > 0].all()

    def clock_from(s):
        return dynamics.run_until_decision(env.config, env.city, s.replace(done=jnp.array(False), acting=jnp.int32(0)))

    batched, one_at_a_time = jax.jit(jax.vmap(clock_from)), jax.jit(lambda s: jax.lax.map(clock_from, s))
    for ran, masks, ticks in (batched(state), one_at_a_time(state)):
        assert not np.asarray(ticks).any()
        acting = np.asarray(masks)[np.arange(n), np.asarray(state.acting)].reshape(n, -1) & ~done[:, None]
        np.testing.assert_array_equal(acting, np.asarray(ts.observation.action_mask))
        for x, y in zip(jax.tree.leaves(ran), jax.tree.leaves(state)):
            if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
                x, y = jax.random.key_data(x), jax.random.key_data(y)
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_specs_match_observations(setup):
    env, _, reset, _ = setup
    _, ts = reset(jax.random.key(2), env.default_params())
    spec = env.observation_spec()
    is_spec = lambda n: hasattr(n, "shape") and hasattr(n, "name")  # noqa: E731
    for s, x in zip(jax.tree.leaves(spec, is_leaf=is_spec), jax.tree.leaves(ts.observation)):
        assert s.shape == x.shape and jnp.dtype(s.dtype) == x.dtype, s.name
    assert env.action_spec().num_values == env.num_actions == 3 * env.config.n_bld
    assert ts.first() and bool(jnp.any(ts.observation.action_mask))


def test_the_batched_auto_reset_resets_what_each_environment_resets_alone(setup, monkeypatch):
    # Twelve environments from one key end their episodes at the same step, more than one
    # gather of the batched reset takes (`reset_width`), so its loop runs several times.
    monkeypatch.setattr(wrappers, "COMPACT_RESET_MIN_BATCH", 1)  # the compact reset at this small batch
    env = setup[0]
    auto = AutoResetWrapper(env)
    keys = jnp.concatenate([jnp.broadcast_to(jax.random.key(3), (12,)), jax.random.split(jax.random.key(4), 8)])
    params = env.default_params()
    assert reset_width(len(keys)) < 12
    step_one, step_all = jax.jit(auto.step), jax.jit(jax.vmap(auto.step))
    batch, ts = jax.jit(jax.vmap(auto.reset, in_axes=(0, None)))(keys, params)
    reset_one = jax.jit(auto.reset)
    alone = [reset_one(k, params) for k in keys]
    policy = jax.vmap(greedy_policy, in_axes=(None, 0))
    ended = 0
    for _ in range(40):
        batch, ts = step_all(batch, policy(None, ts.observation))
        ended += int(ts.last().sum())
        alone = [step_one(s, greedy_policy(None, t.observation)) for s, t in alone]
    assert ended > 12  # the twelve ended together, and others ended too
    for i, (state, t) in enumerate(alone):  # exactly: the same ticks, keys and floats
        for a, b in zip(jax.tree.leaves((state, t.observation)), jax.tree.leaves((batch, ts.observation))):
            if jnp.issubdtype(a.dtype, jax.dtypes.prng_key):
                a, b = jax.random.key_data(a), jax.random.key_data(b)
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b)[i])
