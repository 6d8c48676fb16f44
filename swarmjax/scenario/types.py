"""The mission a simulator episode plays out: a :class:`Scenario` pytree of fixed-shape arrays.

All entities are padded to the slot counts of :class:`~swarmjax.config.EnvConfig` (``B`` suspect
slots, ``A`` adversary slots with ``K`` patrol waypoints, ``P = U + G`` platoon slots, UAVs first),
with masks or zero counts marking the unused slots. A stacked scenario (leading axis ``S``) is a
bank; indexing it gives one scenario without retracing anything.

A scenario also carries its routes restricted to the suspect entrances (``route_dist``,
``route_next``): platoons only ever drive from wherever they are to a suspect building, so the
``[3, N, B]`` columns of the all-pairs tables are all the simulator needs (a ``B / N`` fraction of
the memory of the full ``[3, N, N]`` tables).
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

#: Adversary types (``Scenario.adv_type``); 0 marks an empty slot.
ADV_NONE, ADV_SMOKE, ADV_BOMB, ADV_DYNAMIC = 0, 1, 2, 3
ADV_NAMES = ("none", "smoke", "bomb", "dynamic")


@struct.dataclass
class Scenario:
    """One mission on a map.

    Attributes:
        depot: ``i32[]`` street node where every platoon starts.
        bld: ``i32[B]`` map building index of each suspect slot (0 in unused slots).
        bld_mask: ``bool[B]`` active suspect slots (a prefix: the first ``n`` slots).
        goal: ``i32[]`` suspect slot holding the victim (an active slot).
        adv_type: ``i32[A]`` one of ``ADV_NONE``, ``ADV_SMOKE``, ``ADV_BOMB``, ``ADV_DYNAMIC``.
        adv_radius: ``f32[A]`` danger radius in metres (smoke cover, bomb blast, weapon range).
        patrol: ``f32[A, K, 2]`` waypoints in metres. A dynamic adversary walks
            ``0, 1, .., K-1, K-2, .., 1, 0, ..`` (there and back along streets); a static one sits
            at ``patrol[:, 0]`` and its other waypoints repeat it.
        adv_speed: ``f32[A]`` patrol speed in m/s (0 for static adversaries).
        robots: ``i32[P]`` robots per platoon slot, UAV slots first; 0 marks an unused slot.
        t_max: ``f32[]`` mission time limit in seconds.
        route_dist: ``f32[3, N, B]`` street distance from each node to each suspect entrance per
            path class (``inf`` if unreachable on that class).
        route_next: ``i32[3, N, B]`` next node on that route (``-1`` if unreachable).
        route_bomb: ``bool[N, B]`` whether the aggressive route from each node to each suspect
            passes within a bomb's blast (what the observation's ``bomb_route`` reads).
    """

    depot: jnp.ndarray
    bld: jnp.ndarray
    bld_mask: jnp.ndarray
    goal: jnp.ndarray
    adv_type: jnp.ndarray
    adv_radius: jnp.ndarray
    patrol: jnp.ndarray
    adv_speed: jnp.ndarray
    robots: jnp.ndarray
    t_max: jnp.ndarray
    route_dist: jnp.ndarray
    route_next: jnp.ndarray
    route_bomb: jnp.ndarray

    @property
    def adv_xy(self) -> jnp.ndarray:
        """``f32[A, 2]`` where each adversary starts (its first waypoint)."""
        return self.patrol[..., 0, :]


#: The fields a scenario file stores; the routes are recomputed from the map when it is loaded.
SPEC_FIELDS = ("depot", "bld", "bld_mask", "goal", "adv_type", "adv_radius", "patrol", "adv_speed", "robots", "t_max")
