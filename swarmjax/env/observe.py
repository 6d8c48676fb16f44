"""The observation of paper Table I (field layout in :class:`swarmjax.env.types.Observation`).

Coordinates are divided by the map extent, ranges by each platoon's starting range, the remaining
time by ``T_max``; goals are suspect slots divided by ``B - 1`` (``-1`` before the first order).
Every entity graph gets the weighted adjacency ``w_ij = 1 / (1 + d_ij)`` of the normalised
Euclidean distances, with a zero diagonal and zeros wherever a slot is masked out.
"""

from __future__ import annotations

import jax.numpy as jnp

from swarmjax.config import EnvConfig
from swarmjax.env.dynamics import is_uav, platoon_xy
from swarmjax.env.types import DEAD, Observation, State
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.types import ADV_NONE


def adjacency(xy: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """``f32[n, n]`` weights ``1 / (1 + |xy_i - xy_j|)`` between masked-in slots, zero diagonal."""
    d = jnp.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    keep = mask[:, None] & mask[None, :] & ~jnp.eye(xy.shape[0], dtype=bool)
    return jnp.where(keep, 1.0 / (1.0 + d), 0.0)


def platoons_heading_to(goal: jnp.ndarray, alive: jnp.ndarray, n_bld: int) -> jnp.ndarray:
    """``f32[..., B]``: how many live platoons have each suspect slot as their goal.

    Reads the observation's goal column back (``goal`` as encoded here: slot / (B - 1), -1 for none);
    ``alive`` is the platoon mask of the same graph.
    """
    slot = jnp.round(goal * max(n_bld - 1, 1)).astype(jnp.int32)
    hit = (slot[..., :, None] == jnp.arange(n_bld)) & (goal >= 0)[..., :, None] & alive[..., :, None]
    return hit.sum(-2).astype(jnp.float32)


def normalised_talents(config: EnvConfig, talents: jnp.ndarray) -> jnp.ndarray:
    """``f32[3]`` talents mapped from ``[talent_low, talent_high]`` to ``[0, 1]``."""
    lo, hi = jnp.asarray(config.talent_low), jnp.asarray(config.talent_high)
    return (talents - lo) / (hi - lo)


def observe(config: EnvConfig, city: CityMap, state: State, masks: jnp.ndarray) -> Observation:
    """Build the :class:`Observation` of ``state``; ``masks`` is ``bool[P, 3, B]`` from :func:`action_masks`."""
    scen, p, srch, adv = state.scenario, state.platoons, state.search, state.adversaries
    u, b = config.n_uav, config.n_bld
    extent = city.extent
    alive = p.status != DEAD
    xy = jnp.where(alive[:, None], platoon_xy(city, p) / extent, 0.0)
    rng = jnp.where(alive, p.range / jnp.maximum(state.range_start, 1.0), 0.0)
    goal = jnp.where(p.goal >= 0, p.goal / max(b - 1, 1), -1.0)
    uav_type = is_uav(config).astype(jnp.float32)
    started = scen.robots > 0

    uav_feat = jnp.stack([xy[:u, 0], xy[:u, 1], rng[:u], uav_type[:u], goal[:u]], axis=-1)
    ugv_feat = jnp.stack(
        [xy[u:, 0], xy[u:, 1], rng[u:], jnp.where(alive[u:], p.health[u:], 0.0), uav_type[u:], goal[u:]], axis=-1
    )
    bld_xy = city.bld_xy[scen.bld] / extent
    bld_feat = jnp.where(
        scen.bld_mask[:, None],
        jnp.concatenate([bld_xy, srch.belief[:, None], srch.indoor[:, None], srch.outdoor[:, None]], axis=-1),
        0.0,
    )
    adv_xy = adv.xy / extent
    adv_feat = jnp.where(
        adv.alive[:, None], jnp.concatenate([adv_xy, (scen.adv_type / 3.0)[:, None]], axis=-1), 0.0
    )
    me = state.acting
    acting = jnp.stack([xy[me, 0], xy[me, 1], uav_type[me], rng[me]])
    remaining_time = jnp.maximum(scen.t_max - state.time, 0.0) / scen.t_max
    frac = lambda sl: jnp.sum(alive[sl]) / jnp.maximum(jnp.sum(started[sl]), 1)  # noqa: E731
    return Observation(
        mission=jnp.stack([remaining_time, frac(slice(0, u)), frac(slice(u, None))]).astype(jnp.float32),
        uav=uav_feat,
        uav_adj=adjacency(xy[:u], alive[:u]),
        uav_mask=alive[:u],
        ugv=ugv_feat,
        ugv_adj=adjacency(xy[u:], alive[u:]),
        ugv_mask=alive[u:],
        buildings=bld_feat,
        bld_adj=adjacency(bld_xy, scen.bld_mask),
        bld_mask=scen.bld_mask,
        adversaries=adv_feat,
        adv_adj=adjacency(adv_xy, adv.alive & (scen.adv_type != ADV_NONE)),
        adv_mask=adv.alive,
        acting=acting,
        talents=normalised_talents(config, state.talents),
        action_mask=(masks[me] & ~state.done).reshape(-1),
        bomb_route=(scen.bld_mask & scen.route_bomb[p.node[me]]).astype(jnp.float32),
    )
