"""Testing trained runs: every seed of a run on a scenario bank, in one compiled call.

The paper's testing phase uses deterministic actions and talents. Each training seed is an
independent replicate, which is what a claim like "co-design beats the fixed design" has to survive,
so the 95 % intervals here resample the training seeds as well as the test scenarios and their
episodes (``ci95``); ``ci95_seeds`` is the Student-t interval over the seeds' means alone.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import TALENT_NAMES
from swarmjax.scenario.generator import BankGenerator
from swarmjax.study.evaluate import Entrant, evaluate_entrants
from swarmjax.train.run import greedy_action, load_run


def run_entrant(run_dir: str | Path) -> tuple[Entrant, dict]:
    """A finished run as an :class:`Entrant` (every seed, deterministic actions, its talents),
    and its ``talents.json``."""
    network, params, talents, chosen = load_run(run_dir)
    entrant = Entrant(
        _deterministic_policy(network),
        seeds=talents.shape[0],
        policy_params=params,
        talents=jnp.asarray(talents),
    )
    return entrant, chosen


@functools.lru_cache(maxsize=8)
def _deterministic_policy(network) -> Callable:
    """One policy function per network (flax modules compare by their fields), so runs of the same
    network tested together act as one batch (:func:`~swarmjax.study.evaluate.play`)."""
    return lambda params, _key, obs: greedy_action(network, params, obs)


def run_result(result: dict, entrant: Entrant, chosen: dict) -> dict:
    """An evaluation result with the talents each seed flew with and the run's mode."""
    talents = np.asarray(entrant.talents)
    flown = [{n: float(t[i]) for i, n in enumerate(TALENT_NAMES)} for t in talents]
    return dict(result, talents=flown, mode=chosen.get("mode"))


def evaluate_run(
    run_dir: str | Path, env: SwarmEnv, bank: BankGenerator, *, episodes: int, key: jax.Array, replay: int | None = None
) -> dict:
    """Test every seed of ``run_dir`` for ``episodes`` episodes on ``bank``.

    Returns the SPEC section 7 evaluation keys pooled over seeds, ``ci95`` and ``ci95_seeds``,
    ``per_seed`` metrics, and the ``talents`` each seed flew with; with ``replay`` (an episode
    index), also that episode of the run's chosen seed, recorded under ``"replay"``.
    """
    entrant, chosen = run_entrant(run_dir)
    replays = None if replay is None else {"run": (chosen["seed"], replay)}
    result = evaluate_entrants(env, {"run": entrant}, scenarios=bank, episodes=episodes, key=key, replay=replays)["run"]
    return run_result(result, entrant, chosen)
