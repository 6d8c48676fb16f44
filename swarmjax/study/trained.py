"""Testing trained runs: every seed of a run on a scenario bank, in one compiled call.

The paper's testing phase uses deterministic actions and talents. Each training seed is an
independent replicate, so the 95 % intervals here are over training seeds, which is what a claim
like "co-design beats the fixed design" has to survive; episodes within a seed are pooled.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import TALENT_NAMES, EnvParams
from swarmjax.scenario.generator import BankGenerator
from swarmjax.study.evaluate import combine, rollout
from swarmjax.train.run import greedy_action, load_run


def evaluate_run(
    run_dir: str | Path, env: SwarmEnv, bank: BankGenerator, *, episodes: int, key: jax.Array
) -> dict:
    """Test every seed of ``run_dir`` for ``episodes`` episodes on ``bank``.

    Returns the SPEC section 7 evaluation keys pooled over seeds, ``ci95`` over the seeds' means,
    ``per_seed`` metrics, and the ``talents`` each seed flew with.
    """
    network, params, talents, chosen = load_run(run_dir)
    seeds = talents.shape[0]

    def one_seed(p, t, k):
        policy = lambda _key, obs: greedy_action(network, p, obs)  # noqa: E731
        return rollout(env, policy, bank, k, episodes, lambda _key: EnvParams(talents=t))

    outs = jax.tree.map(np.asarray, jax.jit(jax.vmap(one_seed))(params, jnp.asarray(talents), jax.random.split(key, seeds)))
    result = combine([jax.tree.map(lambda a: a[s], outs) for s in range(seeds)])
    result["talents"] = [{n: float(t[i]) for i, n in enumerate(TALENT_NAMES)} for t in talents]
    result["mode"] = chosen.get("mode")
    return result
