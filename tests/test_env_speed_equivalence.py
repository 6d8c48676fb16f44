"""The fast paths of the simulator change nothing: the batched tick loop (the unrolled Threefry is
``tests/test_rng.py``'s); and the critical path the batched loop records splits every mission time.

* ``run_until_decision`` under ``vmap`` packs the environments that still need ticks into a
  narrower batch (``dynamics._run_batched``), picked by index; every environment must come out
  the same whatever the other environments of the batch and its place in it (the batch is
  replayed in another order; ``test_env_api`` compares a small batch with single environments).
* Outcomes of random and greedy policies on the shipped train and test banks are recorded (JAX
  0.10.2), a regression guard for the simulator as calibrated in ``docs/simulator.md``: with that
  JAX version they must be reproduced exactly; with another one (whose random streams or float
  rounding may differ) only up to noise. A bank rebuilt since (its fingerprint differs) is not
  compared, and then the record is to be made again.
"""

import functools
import hashlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.env import EnvConfig, SwarmEnv, greedy_policy, random_policy
from swarmjax.env import dynamics
from swarmjax.env.timeline import episode_facts
from swarmjax.env.types import DEAD, FAILURE_CAUSES, NO_FAILURE, TIME_LIMIT, UGVS_LOST_BOMB, UGVS_LOST_RANGE
from swarmjax.maps import default_map
from swarmjax.scenario.banks import scenario_bank
from swarmjax.scenario.types import SPEC_FIELDS

PER_GROUP = 64  # episodes per (bank, policy)
GROUPS = (("train", "random"), ("train", "greedy"), ("test", "random"), ("test", "greedy"))
MAX_DECISIONS = 120

# Per group: successes, total decisions, total ticks, sum of episode returns and of mission times.
RECORDED_JAX = "0.10.2"
RECORDED_BANKS = {"train": "7cc81b36fecf1eb9", "test": "314e50d24fd33fa4"}
RECORDED = {
    ("train", "random"): (60, 1034, 5202, 101.62037, 8183.465),
    ("train", "greedy"): (60, 1030, 5076, 108.71180, 7865.766),
    ("test", "random"): (46, 945, 4891, 59.96444, 9629.211),
    ("test", "greedy"): (55, 1004, 4989, 88.83274, 9993.984),
}


def fingerprint(bank) -> str:
    """A digest of a bank's mission arrays (``Scenario`` fields without the routes)."""
    digest = hashlib.sha1()
    for name in SPEC_FIELDS:
        digest.update(np.ascontiguousarray(np.asarray(getattr(bank, name))).tobytes())
    return digest.hexdigest()[:16]


def episodes_setup(per_group=PER_GROUP):
    """The env, a stacked bank (train then test scenarios) and per-episode (scenario, greedy?, key)."""
    city, _ = default_map()
    config = EnvConfig()
    train, test = scenario_bank(city, config, "train").generator(), scenario_bank(city, config, "test").generator()
    bank = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), train.bank, test.bank)
    offset = {"train": 0, "test": train.num_scenarios}
    size = {"train": train.num_scenarios, "test": test.num_scenarios}
    index, greedy = [], []
    for split, policy in GROUPS:
        index += [offset[split] + i % size[split] for i in range(per_group)]
        greedy += [policy == "greedy"] * per_group
    keys = jax.random.split(jax.random.key(2024), len(index))
    prints = {"train": fingerprint(train.bank), "test": fingerprint(test.bank)}
    return SwarmEnv(city, config), bank, jnp.asarray(index), jnp.asarray(greedy), keys, prints


def play(env, bank, index, greedy, key):
    """One episode to the end (or ``MAX_DECISIONS``): outcome numbers and the final state."""
    k_reset, k_act = jax.random.split(key)
    state, ts = env.reset_to(k_reset, env.default_params(), jax.tree.map(lambda x: x[index], bank))

    def cond(carry):
        state, _, t, _ = carry
        return ~state.done & (t < MAX_DECISIONS)

    def body(carry):
        state, ts, t, ticks = carry
        k = jax.random.fold_in(k_act, t)
        action = jnp.where(greedy, greedy_policy(k, ts.observation), random_policy(k, ts.observation))
        state, ts = env.step(state, action)
        return state, ts, t + 1, ticks + ts.extras["ticks"]

    state, ts, t, ticks = jax.lax.while_loop(cond, body, (state, ts, jnp.int32(0), ts.extras["ticks"]))
    out = {
        "success": state.search.rescued,
        "decisions": state.steps,
        "ticks": ticks,
        "return": env.final_reward(state),
        "time_s": state.time,
    }
    return out, state


def summarize(out):
    """Per group: successes, decisions, ticks, sum of returns, sum of times."""
    out = jax.tree.map(np.asarray, out)
    res = {}
    for g, group in enumerate(GROUPS):
        sl = slice(g * PER_GROUP, (g + 1) * PER_GROUP)
        res[group] = (
            int(out["success"][sl].sum()),
            int(out["decisions"][sl].sum()),
            int(out["ticks"][sl].sum()),
            float(out["return"][sl].astype(np.float64).sum()),
            float(out["time_s"][sl].astype(np.float64).sum()),
        )
    return res


@pytest.fixture(scope="module")
def batched():
    env, bank, index, greedy, keys, prints = episodes_setup()
    run = jax.jit(jax.vmap(lambda i, g, k: play(env, bank, i, g, k)))
    perm = np.random.default_rng(0).permutation(len(index))
    return run(index, greedy, keys), perm, run(index[perm], greedy[perm], keys[perm]), prints


def _leaves(tree):
    return [np.asarray(jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x)
            for x in jax.tree.leaves(tree)]


def test_batched_loop_is_per_environment(batched):
    (out, state), perm, (out_p, state_p), _ = batched
    assert dynamics.loop_width(len(perm)) < len(perm)  # the packed loop is the one under test
    for a, b in zip(_leaves((out, state)), _leaves((out_p, state_p))):
        np.testing.assert_array_equal(a[perm], b)


def test_outcomes_match_the_recorded_simulator(batched):
    (out, _), _, _, prints = batched
    got = summarize(out)
    compared = [group for group in RECORDED if prints[group[0]] == RECORDED_BANKS[group[0]]]
    if not compared:
        pytest.skip("both banks were rebuilt since the outcomes were recorded")
    for group in compared:
        ref, (succ, dec, ticks, ret, t) = RECORDED[group], got[group]
        if jax.__version__ == RECORDED_JAX:
            assert (succ, dec, ticks) == ref[:3], (group, got[group], ref)
            np.testing.assert_allclose((ret, t), ref[3:], rtol=1e-4, err_msg=str(group))
        else:  # other random streams: the same simulator up to noise
            assert abs(succ - ref[0]) <= 0.2 * PER_GROUP, (group, got[group], ref)
            assert abs(dec - ref[1]) <= 0.2 * ref[1], (group, got[group], ref)


def test_the_critical_path_splits_every_mission_time(batched):
    """Rescues and failures of the batched loop: the split's parts are non-negative and sum to the
    mission time, a failure cause is given exactly for the failures, and it agrees with the end state."""
    (out, state), _, _, _ = batched
    config = EnvConfig()
    facts = jax.tree.map(np.asarray, jax.jit(jax.vmap(functools.partial(episode_facts, config)))(state))
    ok, time_s = np.asarray(out["success"]), np.asarray(out["time_s"])
    assert np.asarray(state.done).all() and ok.any() and not ok.all()
    split = facts["split_s"]
    assert (split >= 0).all()
    np.testing.assert_allclose(split.sum(axis=-1), time_s, rtol=1e-5, atol=1e-3)
    cause = facts["failure_cause"]
    np.testing.assert_array_equal(cause == NO_FAILURE, ok)
    assert ((cause >= 0) & (cause < len(FAILURE_CAUSES))).all()
    ugv_dead = (np.asarray(state.platoons.status)[:, config.n_uav :] == DEAD).all(axis=-1)
    lost = (cause >= UGVS_LOST_BOMB) & (cause <= UGVS_LOST_RANGE)
    np.testing.assert_array_equal(lost, ~ok & ugv_dead)
    assert (time_s[cause == TIME_LIMIT] >= np.asarray(state.scenario.t_max)[cause == TIME_LIMIT] - 1e-3).all()
    # A rescue: located first, then reached by a UGV platoon, whose part closes the path.
    finisher, detector = facts["finisher"][ok], facts["detector"][ok]
    assert (finisher >= config.n_uav).all() and (detector >= 0).all()
    assert (facts["detection_s"][ok] <= time_s[ok] + 1e-3).all()
    critical = facts["critical_platoon"]
    assert ((critical == facts["detector"]) | (critical == facts["finisher"])).all()
