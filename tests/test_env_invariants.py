"""Invariants of the simulator over thousands of random-policy episodes (one vmapped, jitted scan).

Each scan step checks, for every environment, the transition it just made; the flags are reduced
inside ``jit`` so the host only reads a handful of booleans.
"""

import jax
import jax.numpy as jnp
import pytest

from swarmjax.env import AutoResetWrapper, EnvConfig, SwarmEnv, random_policy
from swarmjax.env.types import DEAD, IDLE
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import sample_bank
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges

BATCH, STEPS = 512, 64


@pytest.fixture(scope="module")
def report():
    city, _ = procedural_city(3)
    config = EnvConfig()
    # A bank of sampled scenarios keeps the auto-resets cheap (no Floyd-Warshall per step).
    bank = sample_bank(city, config, ScenarioRanges(), 64, seed=7)
    env = SwarmEnv(city, config, BankGenerator(bank))
    auto = AutoResetWrapper(env)

    def checks(prev, state, ts, action):
        last = ts.last()
        p0, p1 = prev.platoons, state.platoons
        same = ~last  # after a LAST step the state is a new episode
        obs = ts.observation
        floats = jax.tree.leaves(obs)
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in floats if x.dtype == jnp.float32]))
        belief = state.search.belief
        active = state.scenario.bld_mask
        mask = obs.action_mask.reshape(3, -1)
        acting_ok = ~jnp.any(mask) | (
            (p1.status[state.acting] == IDLE) & jnp.all(~mask | active[None, :])
        )
        # The order that was executed went to an active slot reachable on its class within range.
        who, cls, slot = prev.acting, action // config.n_bld, action % config.n_bld
        dist = prev.scenario.route_dist[cls, p0.node[who], slot]
        chosen_ok = prev.done | (
            prev.scenario.bld_mask[slot] & jnp.isfinite(dist) & (dist <= p0.range[who])
        )
        bomb_route = obs.bomb_route
        return {
            "finite": finite,
            "bomb_route_is_a_flag_of_real_slots": jnp.all(
                ((bomb_route == 0.0) | (bomb_route == 1.0)) & (active | (bomb_route == 0.0))
            ),
            "belief_sums_to_one": jnp.abs(jnp.sum(jnp.where(active, belief, 0.0)) - 1.0) < 1e-4,
            "belief_zero_outside": jnp.all(jnp.where(active, True, belief == 0.0)),
            "range_never_increases": ~same | jnp.all(p1.range <= p0.range + 1e-3),
            "robots_never_increase": ~same | jnp.all(p1.robots <= p0.robots),
            "dead_stay_dead": ~same | jnp.all((p0.status != DEAD) | (p1.status == DEAD)),
            "time_advances": ~same | (state.time >= prev.time),
            "within_t_max": ts.extras["time_s"] <= prev.scenario.t_max + 1e-3,
            "mask_is_sound": acting_ok,
            "executed_order_valid": chosen_ok,
            "tick_bound_not_hit": ts.extras["ticks"] < config.max_ticks,
            "reward_only_at_last": last | (ts.reward == 0.0),
            "auto_reset_starts_fresh": ~last
            | ((state.time == 0.0) & (state.steps == 0) & ~state.done & jnp.any(obs.action_mask)),
            "last_carries_outcome": ~last | ((ts.discount == 0.0) & (ts.reward == ts.extras["return"])),
        }

    def run(key):
        k_reset, k_run = jax.random.split(key)
        params = env.default_params()
        state, ts = jax.vmap(auto.reset, in_axes=(0, None))(jax.random.split(k_reset, BATCH), params)

        def body(carry, key):
            state, ts = carry
            action = jax.vmap(random_policy)(jax.random.split(key, BATCH), ts.observation)
            new, ts = jax.vmap(auto.step)(state, action)
            flags = jax.vmap(checks)(state, new, ts, action)
            stats = {
                "episodes": jnp.sum(ts.last()),
                "successes": jnp.sum(ts.last() & ts.extras["success"]),
                "max_time_over_t_max": jnp.max(jnp.where(ts.last(), ts.extras["time_s"] / state.scenario.t_max, 0)),
            }
            return (new, ts), ({k: jnp.all(v) for k, v in flags.items()}, stats)

        _, (flags, stats) = jax.lax.scan(body, (state, ts), jax.random.split(k_run, STEPS))
        return {k: jnp.all(v) for k, v in flags.items()}, {
            "episodes": jnp.sum(stats["episodes"]),
            "successes": jnp.sum(stats["successes"]),
            "max_time_over_t_max": jnp.max(stats["max_time_over_t_max"]),
        }

    flags, stats = jax.jit(run)(jax.random.key(0))
    return {k: bool(v) for k, v in flags.items()}, {k: float(v) for k, v in stats.items()}


def test_thousands_of_episodes_finish(report):
    _, stats = report
    assert stats["episodes"] >= 2000
    # The random policy succeeds sometimes, and never runs past T_max.
    assert 0 < stats["successes"] < stats["episodes"]
    assert stats["max_time_over_t_max"] <= 1.0 + 1e-6


@pytest.mark.parametrize(
    "name",
    [
        "finite",
        "bomb_route_is_a_flag_of_real_slots",
        "belief_sums_to_one",
        "belief_zero_outside",
        "range_never_increases",
        "robots_never_increase",
        "dead_stay_dead",
        "time_advances",
        "within_t_max",
        "mask_is_sound",
        "executed_order_valid",
        "tick_bound_not_hit",
        "reward_only_at_last",
        "auto_reset_starts_fresh",
        "last_carries_outcome",
    ],
)
def test_invariant(report, name):
    flags, _ = report
    assert flags[name], name
