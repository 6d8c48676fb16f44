"""Reference policies: ``policy(key, observation) -> action`` on one observation (``vmap`` to batch).

* :func:`random_policy`: uniform over the valid actions.
* :func:`greedy_policy`: a hand-written commander. It sends the acting platoon to the most probable
  building that no platoon of its type is already heading for (nearer first on ties; UGVs put off
  buildings reachable only through danger until the victim is located), by a path class that avoids bombs and patrols
  (normal, else cautious) when one reaches it.
  UAVs thus fan out over the suspects outside, and once they have located the victim every UGV
  converges on it, avoiding bombs and patrols where it can.

Both read only the observation, like a learned policy, and return an ``i32[]`` action. With an
all-false mask (a finished episode) they return 0, which the environment ignores.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from swarmjax.env.observe import platoons_heading_to
from swarmjax.env.types import Observation


def random_policy(key: jax.Array, obs: Observation) -> jnp.ndarray:
    """A uniformly random valid action."""
    return jax.random.categorical(key, jnp.where(obs.action_mask, 0.0, -1e9)).astype(jnp.int32)


def greedy_policy(key: jax.Array, obs: Observation) -> jnp.ndarray:
    """The heuristic commander described in the module docstring (``key`` is unused)."""
    del key
    n_b = obs.buildings.shape[0]
    mask = obs.action_mask.reshape(3, n_b)
    uav = obs.acting[2] > 0.5
    # Slots already ordered to platoons of the acting platoon's type.
    uav_bound = platoons_heading_to(obs.uav[:, 4], obs.uav_mask, n_b)
    ugv_bound = platoons_heading_to(obs.ugv[:, 5], obs.ugv_mask, n_b)
    taken = jnp.where(uav, uav_bound, ugv_bound) > 0
    prob = obs.buildings[:, 2]
    dist = jnp.linalg.norm(obs.buildings[:, :2] - obs.acting[:2], axis=-1)
    # Normal routes avoid bombs and patrols, which is all that can hurt a platoon (smoke only
    # slows UAVs, and hides them); cautious ones also detour around smoke, costing time, and
    # reach nothing normal ones cannot (their street set is a subset). Aggressive is the last resort.
    reachable = jnp.any(mask, axis=0)
    safe = mask[1]
    best = jnp.where(safe, 1, 0)  # [B]
    # UGVs all go to a located victim; otherwise spread out over untaken suspects. UGVs put off
    # suspects reachable only through danger (an aggressive route may cross a bomb, which only
    # hurts UGVs) until the UAVs have located the victim.
    located = jnp.max(prob) > 0.999
    spread = jnp.where(taken & ~located, 0.1, 1.0)
    safety = jnp.where(located | safe | uav, 1.0, 0.05)
    score = prob * spread * safety - 0.05 * dist
    slot = jnp.argmax(jnp.where(reachable, score, -jnp.inf))
    return jnp.where(reachable[slot], best[slot] * n_b + slot, 0).astype(jnp.int32)
