"""Policy evaluation on a scenario bank: the metrics of the paper's Table/Fig. (success, reward,
survival, completion time) with 95 % confidence intervals over seeds.

A policy is any pure function ``policy(key, observation) -> action`` on one observation; it is
``vmap``ped over the episodes, so a trained network (``lambda k, o: net.apply(params, k, o)``)
plugs in as it is. All episodes of one seed run as one batch in a ``lax.while_loop``.
"""

from __future__ import annotations

import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import EnvParams, Observation
from swarmjax.errors import SwarmjaxError
from swarmjax.scenario.banks import ScenarioBank
from swarmjax.scenario.generator import BankGenerator

Policy = Callable[[jax.Array, Observation], jnp.ndarray]
METRICS = ("success_rate", "reward_mean", "survival_rate", "completion_time_s")

# Two-sided 97.5 % Student-t quantiles by degrees of freedom (normal beyond the table).
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


def rollout(env: SwarmEnv, policy: Policy, bank: BankGenerator, key: jax.Array, episodes: int, params_fn=None):
    """Play ``episodes`` episodes, episode ``i`` on bank scenario ``i mod S``, to the end.

    Returns a dict of per-episode arrays: ``success``, ``reward``, ``survival``, ``time_s``,
    ``decisions``.
    """
    k_reset, k_params, k_act = jax.random.split(key, 3)
    index = jnp.arange(episodes) % bank.num_scenarios
    if params_fn is None:
        params = jax.tree.map(lambda x: jnp.broadcast_to(x, (episodes, *x.shape)), env.default_params())
    else:
        params = jax.vmap(params_fn)(jax.random.split(k_params, episodes))
    reset = jax.vmap(lambda k, p, i: env.reset_to(k, p, bank.get(i)))
    state, ts = reset(jax.random.split(k_reset, episodes), params, index)

    def cond(carry):
        return ~jnp.all(carry[0].done)

    def body(carry):
        state, ts, key = carry
        key, sub = jax.random.split(key)
        action = jax.vmap(policy)(jax.random.split(sub, episodes), ts.observation)
        state, ts = jax.vmap(env.step)(state, action)
        return state, ts, key

    state, _, _ = jax.lax.while_loop(cond, body, (state, ts, k_act))
    return {
        "success": state.search.rescued,
        "reward": jax.vmap(env.final_reward)(state),
        "survival": jax.vmap(env.survival)(state),
        "time_s": state.time,
        "decisions": state.steps,
    }


def interval95(values: list[float]) -> list[float | None]:
    """95 % Student-t interval of the mean of ``values`` (a point interval for one value)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return [None, None]
    if v.size == 1:
        return [float(v[0]), float(v[0])]
    half = _T975.get(v.size - 1, 1.96) * v.std(ddof=1) / math.sqrt(v.size)
    return [float(v.mean() - half), float(v.mean() + half)]


def summarize(out: dict[str, np.ndarray]) -> dict[str, float | None]:
    ok = out["success"].astype(bool)
    return {
        "success_rate": float(ok.mean()),
        "reward_mean": float(out["reward"].mean()),
        "survival_rate": float(out["survival"].mean()),
        "completion_time_s": float(out["time_s"][ok].mean()) if ok.any() else None,
    }


def evaluate(
    env: SwarmEnv,
    policy: Policy,
    *,
    scenarios: ScenarioBank | BankGenerator,
    episodes: int = 250,
    seeds: int = 5,
    key: jax.Array,
    params_fn: Callable[[jax.Array], EnvParams] | None = None,
) -> dict:
    """Evaluate ``policy`` on ``episodes`` episodes per seed over the bank's scenarios.

    Args:
        env: the environment (its own generator is not used; scenarios come from ``scenarios``).
        policy: ``policy(key, observation) -> action`` for one observation.
        scenarios: the bank; episode ``i`` plays scenario ``i mod S``.
        episodes: episodes per seed.
        seeds: independent repetitions (different keys); the intervals are over their means.
        key: PRNG key.
        params_fn: ``params_fn(key) -> EnvParams`` per episode (e.g. talents sampled by a
            co-design policy); default ``env.default_params()``.

    Returns:
        ``episodes`` (total), ``success_rate``, ``reward_mean``, ``survival_rate``,
        ``completion_time_s`` (mean over successful episodes, ``None`` if none), ``ci95``
        (per metric ``[low, high]`` over seeds), ``seeds``, ``per_seed`` (the metrics of each
        seed) and ``decisions_mean`` (decisions per episode).
    """
    if episodes < 1 or seeds < 1:
        raise SwarmjaxError(f"evaluate needs at least one episode and one seed, got {episodes} and {seeds}")
    bank = scenarios.generator() if isinstance(scenarios, ScenarioBank) else scenarios
    run = jax.jit(lambda k: rollout(env, policy, bank, k, episodes, params_fn))
    return combine([jax.tree.map(np.asarray, run(k)) for k in jax.random.split(key, seeds)])


def combine(outs: list[dict[str, np.ndarray]]) -> dict:
    """The evaluation result of per-seed episode arrays (each a :func:`rollout` output): metrics
    pooled over all episodes, ``ci95`` over the seeds' means, ``per_seed``, ``decisions_mean``."""
    per_seed = [summarize(out) for out in outs]
    pooled = {name: np.concatenate([o[name] for o in outs]) for name in outs[0]}
    result = {"episodes": int(sum(len(o["success"]) for o in outs)), **summarize(pooled)}
    result["ci95"] = {m: interval95([s[m] for s in per_seed]) for m in METRICS}
    result["seeds"] = len(outs)
    result["per_seed"] = per_seed
    result["decisions_mean"] = float(pooled["decisions"].mean())
    return result
