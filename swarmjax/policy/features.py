"""Per-building features the policy derives from the observation before encoding it.

The paper's building node features (position, victim probability, indoor and outdoor progress) say
nothing about the platoon being ordered or about the rest of the team, so an order such as "the
nearest likely suspect that no other UAV is heading for" would have to be learned from the platoon
goals, which the observation gives as suspect slot numbers scaled to [0, 1]: a pointer a network
can only decode by learning an equality test on a real number. Deriving the facts here, from the
observation alone, keeps the environment's observation the paper's Table I while giving the
decoders inputs they can use at once. (The one fact that cannot be derived, whether a route passes
a bomb, is the observation's one field beyond Table I.) Measured effect: ``docs/training.md``.

The suspect's absolute map position is left out, and only its offset from the acting platoon
kept: the training bank has 30 scenarios with one depot, and absolute positions let a policy
learn where those 30 victims sit instead of how to find one. (Training also draws each episode's
victim afresh, :class:`~swarmjax.scenario.generator.BankGenerator`, which removes the rest of
that shortcut: offsets from the depot identify a scenario just as well.)

Per building slot (all computed from :class:`~swarmjax.env.types.Observation` fields), after the
paper's victim probability, indoor and outdoor progress:

* ``dx, dy, distance``: the suspect's position relative to the acting platoon (map-normalised);
* ``same, other``: how many live platoons of the acting platoon's type, and of the other type,
  are currently heading for this suspect;
* ``open_0, open_1, open_2``: whether the acting platoon may go there by each path class (the
  action mask, so the encoder knows which suspects are safely reachable);
* with ``bomb_routes``, ``bomb``: the observation's
  :attr:`~swarmjax.env.types.Observation.bomb_route`, whether the aggressive route there passes a
  bomb. Where the mask leaves only the aggressive route, the hazard on it may be a patrol, which
  may miss, or a bomb, which destroys a UGV platoon, and which one depends on where the platoon
  starts.
"""

from __future__ import annotations

import jax.numpy as jnp

from swarmjax.env.observe import platoons_heading_to
from swarmjax.env.types import Observation

#: The paper's building features :func:`building_features` keeps: probability, indoor, outdoor.
KEPT = slice(2, 5)

#: Features per building node that :func:`building_features` returns (one more with ``bomb_routes``).
NUM_FEATURES = 3 + 8


def building_features(obs: Observation, *, bomb_routes: bool) -> jnp.ndarray:
    """``f32[..., B, NUM_FEATURES (+ 1)]``: the paper's position-free building features, then the
    derived ones.

    Padded slots stay all-zero, as the encoders expect.
    """
    n_bld = obs.buildings.shape[-2]
    rel = obs.buildings[..., :2] - obs.acting[..., None, :2]
    distance = jnp.linalg.norm(rel, axis=-1, keepdims=True)
    uav_bound = platoons_heading_to(obs.uav[..., 4], obs.uav_mask, n_bld)
    ugv_bound = platoons_heading_to(obs.ugv[..., 5], obs.ugv_mask, n_bld)
    acting_uav = (obs.acting[..., 2] > 0.5)[..., None]
    same = jnp.where(acting_uav, uav_bound, ugv_bound)
    other = jnp.where(acting_uav, ugv_bound, uav_bound)
    open_by_class = jnp.swapaxes(obs.action_mask.reshape(*obs.action_mask.shape[:-1], 3, n_bld), -1, -2)
    features = [
        obs.buildings[..., KEPT], rel, distance, same[..., None], other[..., None], open_by_class.astype(jnp.float32)
    ]
    if bomb_routes:
        features.append(obs.bomb_route[..., None])
    return jnp.where(obs.bld_mask[..., None], jnp.concatenate(features, -1), 0.0)
