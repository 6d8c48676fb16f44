"""Types shared by the simulator and the policy: parameters, observation and time step.

This module is the contract between :mod:`swarmjax.env` and :mod:`swarmjax.policy`: the field
names and shapes below are what the GCAPCN encoders read. Shapes are per environment; batched
environments prepend batch axes.

Slot counts (``U`` UAV platoons, ``G`` UGV platoons, ``B`` suspect-building slots, ``A`` adversary
slots) come from :class:`swarmjax.env.config.EnvConfig`; the action space is ``3 * B``: index
``c * B + b`` sends the acting platoon to suspect slot ``b`` by path class ``c`` (0 aggressive,
1 normal, 2 cautious).
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

#: Talent vector layout: ``talents[TALENT_SEARCH]`` etc.
TALENT_SEARCH, TALENT_CRUISE, TALENT_RANGE = 0, 1, 2
TALENT_NAMES = ("search_speed", "cruise_speed_mps", "range_m")

#: Step types, as in dm_env / Jumanji.
FIRST, MID, LAST = 0, 1, 2


@struct.dataclass
class EnvParams:
    """Per-episode parameters passed to ``reset`` (gymnax style), so designs batch with ``vmap``.

    Attributes:
        talents: ``f32[3]`` UAV talents (search speed in [0, 1], cruise speed m/s, flight range m),
            in the order of :data:`TALENT_NAMES`.
    """

    talents: jnp.ndarray


@struct.dataclass
class Observation:
    """What a platoon commander sees at a decision (paper Table I).

    Coordinates are divided by the map extent; ranges by the initial range; times by ``T_max``.
    Each graph comes with a weighted adjacency ``w_ij = 1 / (1 + d_ij)`` on normalised distances
    (zero diagonal, zero for padded slots) and a mask of real slots.

    Attributes:
        mission: ``f32[3]`` remaining time, remaining functional UAV platoons, remaining functional
            UGV platoons (fractions).
        uav: ``f32[U, 5]`` x, y, range, type (1 = UAV), goal (normalised goal slot or -1 when none).
        uav_adj: ``f32[U, U]``.
        uav_mask: ``bool[U]`` functional UAV platoons.
        ugv: ``f32[G, 6]`` x, y, range, health, type (0 = UGV), goal.
        ugv_adj: ``f32[G, G]``.
        ugv_mask: ``bool[G]`` functional UGV platoons.
        buildings: ``f32[B, 5]`` x, y, probability, indoor progress, outdoor progress.
        bld_adj: ``f32[B, B]``.
        bld_mask: ``bool[B]`` active suspect slots.
        adversaries: ``f32[A, 3]`` x, y, type (one of 1/3, 2/3, 1 for smoke, bomb, dynamic).
        adv_adj: ``f32[A, A]``.
        adv_mask: ``bool[A]`` active adversaries.
        acting: ``f32[4]`` acting platoon x, y, type (1 UAV, 0 UGV), range.
        talents: ``f32[3]`` UAV talents scaled to about [0, 1] by the env's talent bounds.
        action_mask: ``bool[3 * B]`` valid actions for the acting platoon.
    """

    mission: jnp.ndarray
    uav: jnp.ndarray
    uav_adj: jnp.ndarray
    uav_mask: jnp.ndarray
    ugv: jnp.ndarray
    ugv_adj: jnp.ndarray
    ugv_mask: jnp.ndarray
    buildings: jnp.ndarray
    bld_adj: jnp.ndarray
    bld_mask: jnp.ndarray
    adversaries: jnp.ndarray
    adv_adj: jnp.ndarray
    adv_mask: jnp.ndarray
    acting: jnp.ndarray
    talents: jnp.ndarray
    action_mask: jnp.ndarray


@struct.dataclass
class TimeStep:
    """One transition's outcome, as in Jumanji: ``step_type`` is FIRST, MID or LAST.

    Attributes:
        step_type: ``i32[]``.
        reward: ``f32[]`` paper Eq. 12 (nonzero only at the last step).
        discount: ``f32[]`` 0 at termination, 1 otherwise (time-outs are terminal: the mission failed).
        observation: :class:`Observation`.
        extras: ``dict[str, Array]`` episode facts for metrics (``success``, ``survival``,
            ``time_s`` ...).
    """

    step_type: jnp.ndarray
    reward: jnp.ndarray
    discount: jnp.ndarray
    observation: Observation
    extras: dict

    def first(self) -> jnp.ndarray:
        return self.step_type == FIRST

    def mid(self) -> jnp.ndarray:
        return self.step_type == MID

    def last(self) -> jnp.ndarray:
        return self.step_type == LAST
