"""The three adversary types: smoke, bombs and dynamic (patrolling, shooting) adversaries.

* smoke: UAVs inside its radius fly at ``smoke_slowdown`` times their speed and dynamic adversaries
  cannot see them;
* bomb: static and permanent; a UGV platoon whose path during a tick passes within its radius is
  destroyed (every robot);
* dynamic: walks its patrol there and back at its speed; each second a platoon it can see within
  its radius loses a robot with probability ``hit_prob``; UGV platoons in range engage it: it
  loses ``engage_rate`` health per UGV robot-second, they lose ``adversary_dps`` per second; at zero
  health it is neutralised.

Exposure over a tick of ``dt`` seconds is evaluated at the midpoint of the platoon's and the
adversary's motion during the tick (ticks end at every node and waypoint, and last at most
``EnvConfig.dt``), and the hit probability is integrated over it: ``1 - (1 - hit_prob) ** (dt * n)``
for ``n`` adversaries in sight.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from swarmjax import rng
from swarmjax.config import EnvConfig
from swarmjax.env.types import Adversaries, Platoons
from swarmjax.scenario.routes import segment_point_distance
from swarmjax.scenario.types import ADV_BOMB, ADV_DYNAMIC, ADV_NONE, ADV_SMOKE, Scenario


# Distances are written out per coordinate, as :func:`~swarmjax.scenario.routes.segment_point_distance`
# is: XLA's CPU backend turns a norm over a trailing axis of size 2 into a reduction kernel.


def distance(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """``|a - b|`` over the trailing coordinate axis of size 2 (``jnp.linalg.norm(a - b, axis=-1)``)."""
    dx, dy = a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]
    return jnp.sqrt(dx * dx + dy * dy)


def initial_adversaries(scenario: Scenario) -> Adversaries:
    active = scenario.adv_type != ADV_NONE
    return Adversaries(
        xy=scenario.adv_xy,
        leg=jnp.zeros(active.shape, jnp.int32),
        health=active.astype(jnp.float32),
        alive=active,
    )


def _waypoint(scenario: Scenario, leg: jnp.ndarray) -> jnp.ndarray:
    """``f32[A, 2]`` waypoint number ``leg`` of the there-and-back sequence ``0..K-1..1``."""
    k = scenario.patrol.shape[-2]
    period = max(2 * k - 2, 1)
    i = leg % period
    i = jnp.where(i < k, i, period - i)
    return jnp.take_along_axis(scenario.patrol, i[:, None, None], axis=1)[:, 0]


def time_to_waypoint(scenario: Scenario, adv: Adversaries) -> jnp.ndarray:
    """``f32[A]`` seconds until each moving adversary reaches its next waypoint (``inf`` if static)."""
    gap = distance(_waypoint(scenario, adv.leg + 1), adv.xy)
    moving = adv.alive & (scenario.adv_speed > 0)
    return jnp.where(moving, gap / jnp.where(moving, scenario.adv_speed, 1.0), jnp.inf)


def move(scenario: Scenario, adv: Adversaries, dt: jnp.ndarray, t_waypoint: jnp.ndarray) -> Adversaries:
    """Patrol motion for ``dt`` seconds; ``t_waypoint`` from :func:`time_to_waypoint` (``dt`` never exceeds it)."""
    target = _waypoint(scenario, adv.leg + 1)
    arrived = t_waypoint <= dt
    step = jnp.where(jnp.isfinite(t_waypoint), jnp.clip(dt / jnp.where(arrived, 1.0, t_waypoint), 0.0, 1.0), 0.0)
    xy = jnp.where(arrived[:, None], target, adv.xy + step[:, None] * (target - adv.xy))
    return adv.replace(xy=xy, leg=adv.leg + arrived.astype(jnp.int32))


def in_smoke(scenario: Scenario, adv: Adversaries, xy: jnp.ndarray) -> jnp.ndarray:
    """``bool[P]`` which of the points ``xy[P, 2]`` lie inside an active smoke cloud."""
    d = distance(xy[:, None, :], adv.xy[None, :, :])
    return jnp.any((d < scenario.adv_radius) & (scenario.adv_type == ADV_SMOKE) & adv.alive, axis=-1)


@struct.dataclass
class Exposure:
    """What the platoons ran into during a tick (see :func:`exposure`).

    Attributes:
        bombed: ``bool[P]`` UGV platoons whose motion passed within a bomb's radius.
        in_range: ``bool[P, A]`` functional platoons within range of a live dynamic adversary.
        seen_by: ``i32[P]`` dynamic adversaries in range that can see the platoon (UAVs in smoke are hidden).
    """

    bombed: jnp.ndarray
    in_range: jnp.ndarray
    seen_by: jnp.ndarray


def exposure(
    config: EnvConfig,
    scenario: Scenario,
    functional: jnp.ndarray,
    xy_start: jnp.ndarray,
    xy_end: jnp.ndarray,
    adv_start: Adversaries,
    adv_end: Adversaries,
) -> Exposure:
    """Bomb crossings and dynamic adversaries in range during a tick (arguments as in :func:`interact`)."""
    is_uav = jnp.arange(functional.shape[0]) < config.n_uav
    ugv = functional & ~is_uav
    bomb = (scenario.adv_type == ADV_BOMB) & adv_start.alive
    blast = segment_point_distance(xy_start[:, None], xy_end[:, None], adv_start.xy[None]) < scenario.adv_radius
    bombed = ugv & jnp.any(blast & bomb, axis=-1)

    mid = 0.5 * (xy_start + xy_end)
    adv_mid = 0.5 * (adv_start.xy + adv_end.xy)
    dynamic = (scenario.adv_type == ADV_DYNAMIC) & adv_start.alive
    near = distance(mid[:, None], adv_mid[None]) < scenario.adv_radius
    in_range = near & dynamic & functional[:, None]  # [P, A]
    concealed = is_uav & in_smoke(scenario, adv_start, mid)
    seen_by = jnp.sum(in_range & ~concealed[:, None], axis=-1)
    return Exposure(bombed=bombed, in_range=in_range, seen_by=seen_by)


def draw_hits(config: EnvConfig, key: jax.Array, seen_by: jnp.ndarray, dt: jnp.ndarray) -> jnp.ndarray:
    """``bool[P]`` which platoons lose a robot: ``P(hit) = 1 - (1 - hit_prob) ** (dt * seen_by)``.

    Where that probability is 0 (nobody in sight, or ``dt = 0``) the hit is false whatever the
    draw, so a caller may skip this draw for a batch in which ``any(seen_by > 0) & (dt > 0)`` is false.
    """
    p_hit = 1.0 - (1.0 - config.hit_prob) ** (dt * seen_by)
    return rng.uniform(key, p_hit.shape[0]) < p_hit


def may_hit(seen_by: jnp.ndarray, dt: jnp.ndarray) -> jnp.ndarray:
    """``bool[]`` whether :func:`draw_hits` can return a true for these arguments."""
    return jnp.any(seen_by > 0) & (dt > 0)


def apply_exposure(
    config: EnvConfig,
    scenario: Scenario,
    platoons: Platoons,
    functional: jnp.ndarray,
    exp: Exposure,
    hit: jnp.ndarray,
    adv_end: Adversaries,
    dt: jnp.ndarray,
) -> tuple[Platoons, Adversaries]:
    """Robots lost to bombs and hits, and the engagements' damage (the second half of :func:`interact`)."""
    is_uav = jnp.arange(functional.shape[0]) < config.n_uav
    ugv = functional & ~is_uav
    robots = jnp.where(exp.bombed, 0, platoons.robots - hit.astype(jnp.int32))
    engaged = exp.in_range & ugv[:, None]
    damage_dealt = jnp.sum(jnp.where(engaged, platoons.robots[:, None], 0), axis=0) * config.engage_rate * dt
    damage_taken = jnp.sum(engaged, axis=-1) * config.adversary_dps * dt
    health = jnp.where(ugv, jnp.maximum(platoons.health - damage_taken, 0.0), platoons.health)
    adv_health = jnp.maximum(adv_end.health - damage_dealt, 0.0)
    alive = adv_end.alive & ~((scenario.adv_type == ADV_DYNAMIC) & (adv_health <= 0.0))
    return (
        platoons.replace(robots=jnp.maximum(robots, 0), health=health),
        adv_end.replace(health=adv_health, alive=alive),
    )


def interact(
    key: jax.Array,
    config: EnvConfig,
    scenario: Scenario,
    platoons: Platoons,
    functional: jnp.ndarray,
    xy_start: jnp.ndarray,
    xy_end: jnp.ndarray,
    adv_start: Adversaries,
    adv_end: Adversaries,
    dt: jnp.ndarray,
) -> tuple[Platoons, Adversaries]:
    """Bombs, hits and engagements during a tick in which platoons moved ``xy_start -> xy_end``.

    Args:
        key: randomness of the hits.
        functional: ``bool[P]`` platoons that take part (dead ones are ignored).
        xy_start, xy_end: ``f32[P, 2]`` platoon positions at the start and end of the tick.
        adv_start, adv_end: adversaries at the start and end of the tick.
        dt: tick length in seconds.

    Returns:
        Platoons with robots and health updated (status is settled by the caller) and adversaries
        with health and ``alive`` updated.
    """
    exp = exposure(config, scenario, functional, xy_start, xy_end, adv_start, adv_end)
    hit = draw_hits(config, key, exp.seen_by, dt)
    return apply_exposure(config, scenario, platoons, functional, exp, hit, adv_end, dt)
