"""The top-level API: an environment in one call, a batch of episodes in one ``jit``, a trained policy.

>>> env, params = swarmjax.make(scenarios="test")
>>> metrics = swarmjax.rollout(env, swarmjax.env.greedy_policy, jax.random.key(0), 4096, params=params)
>>> float(metrics["success"].mean())

:func:`make` is in the spirit of ``gymnax.make``: it opens the map, picks the scenarios and
returns the environment with its default parameters. :func:`rollout` plays whole episodes of a
policy as one batch; :func:`load_policy` is a finished training run's deterministic policy.
"""

from __future__ import annotations

import os
from typing import Callable

import jax
import jax.numpy as jnp

from swarmjax._compile import cpu_tuned_jit
from swarmjax.env import SwarmEnv
from swarmjax.env.make import make
from swarmjax.env.types import EnvParams, Observation
from swarmjax.errors import SwarmjaxError
from swarmjax.scenario.generator import BankGenerator

__all__ = ["make", "rollout", "load_policy"]

Policy = Callable[[jax.Array, Observation], jnp.ndarray]


def rollout(
    env: SwarmEnv,
    policy: Policy,
    key: jax.Array,
    episodes: int,
    params: EnvParams | None = None,
) -> dict[str, jax.Array]:
    """Play ``episodes`` whole episodes of ``policy(key, observation) -> action`` as one batch in
    one compiled program.

    On a scenario bank episode ``i`` plays scenario ``i mod S`` (so 4,096 episodes cover a bank
    evenly); on ``scenarios="sample"`` every episode draws its own scenario. A second call with the
    same ``env``, ``policy`` and ``episodes`` reuses the compiled program.

    Args:
        params: the talents every episode flies (default ``env.default_params()``).

    Returns:
        Per-episode arrays: ``success`` (bool), ``reward``, ``survival`` (fraction of robots
        alive), ``time_s`` (mission time), ``decisions`` and the critical path
        (:func:`swarmjax.env.timeline.episode_facts`).
    """
    if episodes < 1:
        raise SwarmjaxError(f"rollout needs at least one episode, got {episodes}")
    return _rollout(env, policy, episodes, key, env.default_params() if params is None else params)


def _play(env: SwarmEnv, policy: Policy, episodes: int, key: jax.Array, params: EnvParams) -> dict:
    """:func:`rollout`'s program: a bank's scenarios, or one drawn per episode made into a bank."""
    from swarmjax.study.evaluate import rollout as play_bank

    bank = env.generator
    if not isinstance(bank, BankGenerator):
        key, k_draw = jax.random.split(key)
        bank = BankGenerator(jax.vmap(env.generator)(jax.random.split(k_draw, episodes)))
    return play_bank(env, policy, bank, key, episodes, lambda _k: params)


_rollout = cpu_tuned_jit(_play, static_argnums=(0, 1, 2))


def load_policy(run_dir: str | os.PathLike, seed: int | None = None) -> tuple[Policy, EnvParams]:
    """A finished run's deterministic ``policy(key, observation) -> action`` and its talents as
    :class:`EnvParams`, ready for :func:`rollout` (``seed``: which training seed, default the one
    the run chose)."""
    from swarmjax.train.run import load_policy as load

    policy, talents = load(run_dir, seed)
    return policy, EnvParams(talents=jnp.asarray(talents))
