"""Types shared by the simulator and the policy: parameters, observation and time step.

This module is the contract between :mod:`swarmjax.env` and :mod:`swarmjax.policy`: the field
names and shapes below are what the GCAPCN encoders read. Shapes are per environment; batched
environments prepend batch axes.

Slot counts (``U`` UAV platoons, ``G`` UGV platoons, ``B`` suspect-building slots, ``A`` adversary
slots) come from :class:`swarmjax.config.EnvConfig`; the action space is ``3 * B``: index
``c * B + b`` sends the acting platoon to suspect slot ``b`` by path class ``c`` (0 aggressive,
1 normal, 2 cautious).
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from swarmjax.scenario.types import Scenario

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
        bomb_route: ``f32[B]`` 1 where the aggressive route from the acting platoon to a suspect
            passes within a bomb's radius, which destroys a UGV platoon (0 elsewhere and in
            padded slots; a row of ``Scenario.route_bomb``). Not in the paper's Table I: the mask
            says which suspects only the aggressive route reaches, not whether the hazard on it is
            a bomb or a patrol.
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
    bomb_route: jnp.ndarray


@struct.dataclass
class TimeStep:
    """One transition's outcome, as in Jumanji: ``step_type`` is FIRST, MID or LAST.

    Attributes:
        step_type: ``i32[]``.
        reward: ``f32[]`` paper Eq. 12 (nonzero only at the last step).
        discount: ``f32[]`` 0 at termination, 1 otherwise (time-outs are terminal: the mission failed).
        observation: :class:`Observation`.
        extras: ``dict[str, Array]`` episode facts for metrics (``success``, ``survival``,
            ``time_s`` ..., and the critical path: ``split_s`` ``f32[5]`` in the order of
            :data:`SPLIT_NAMES`, ``failure_cause`` one of :data:`FAILURE_CAUSES`; see
            :func:`swarmjax.env.timeline.episode_facts`).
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


#: Platoon status (``Platoons.status``).
IDLE, MOVING, SEARCHING, DEAD = 0, 1, 2, 3


@struct.dataclass
class Platoons:
    """Every platoon slot, UAVs first (``P = U + G``); a point formation on the street graph.

    A platoon is at ``node`` when ``status`` is IDLE or SEARCHING; while MOVING it is ``along``
    metres down the street from ``node`` to ``nxt``. DEAD (no robots, no range or no health) is
    final. Unused slots start DEAD with zero robots.

    Attributes:
        node: ``i32[P]`` last street node reached.
        nxt: ``i32[P]`` next node on the route (``node`` when not moving).
        along: ``f32[P]`` metres travelled from ``node`` towards ``nxt``.
        status: ``i32[P]`` IDLE, MOVING, SEARCHING or DEAD.
        goal: ``i32[P]`` suspect slot ordered (``-1`` before the first order).
        path: ``i32[P]`` path class of the order (0 aggressive, 1 normal, 2 cautious).
        robots: ``i32[P]`` robots alive.
        range: ``f32[P]`` metres of range left.
        health: ``f32[P]`` health in [0, 1] (UGVs lose it fighting; UAVs keep 1).
    """

    node: jnp.ndarray
    nxt: jnp.ndarray
    along: jnp.ndarray
    status: jnp.ndarray
    goal: jnp.ndarray
    path: jnp.ndarray
    robots: jnp.ndarray
    range: jnp.ndarray
    health: jnp.ndarray


@struct.dataclass
class Search:
    """Search progress over the suspect slots, the hidden victim and the belief.

    Attributes:
        outdoor: ``f32[B]`` outdoor (UAV) progress in [0, 1].
        indoor: ``f32[B]`` indoor (UGV) progress in [0, 1].
        approach: ``f32[]`` progress in [0, 1] of the UGVs' approach once the victim is located.
        u_out: ``f32[]`` outdoor progress at which the victim is seen (hidden, ~U(0, 1)).
        u_in: ``f32[]`` indoor progress at which the victim is reached (hidden, ~U(0, 1)).
        belief: ``f32[B]`` exact posterior that the victim is in each slot (sums to 1 over active).
        detected: ``bool[]`` the victim's building is known.
        rescued: ``bool[]`` a UGV platoon reached the victim.
    """

    outdoor: jnp.ndarray
    indoor: jnp.ndarray
    approach: jnp.ndarray
    u_out: jnp.ndarray
    u_in: jnp.ndarray
    belief: jnp.ndarray
    detected: jnp.ndarray
    rescued: jnp.ndarray


@struct.dataclass
class Adversaries:
    """Moving parts of the adversaries (their type, radius and patrol are in the scenario).

    Attributes:
        xy: ``f32[A, 2]`` current position.
        leg: ``i32[A]`` index into the there-and-back patrol sequence of the waypoint last passed.
        health: ``f32[A]`` in [0, 1]; a dynamic adversary at 0 is neutralised.
        alive: ``bool[A]`` active and not neutralised.
    """

    xy: jnp.ndarray
    leg: jnp.ndarray
    health: jnp.ndarray
    alive: jnp.ndarray


#: Why a platoon was lost (``Timeline.lost_to``): still functional (or never used), a bomb, a
#: dynamic adversary's hits or fire (a patrol), or its range ran out.
NOT_LOST, LOST_TO_BOMB, LOST_TO_PATROL, LOST_TO_RANGE = 0, 1, 2, 3
LOSS_NAMES = ("not_lost", "bomb", "patrol", "range")

#: Why an episode failed (``TimeStep.extras["failure_cause"]``): rescued (no failure); the last
#: functional UGV platoon was lost (to a bomb, a patrol or its range: the ``LOST_TO_*`` of that
#: platoon); ``T_max`` was reached; or nobody was busy and no idle platoon could reach an open suspect.
NO_FAILURE, TIME_LIMIT, STUCK = 0, 4, 5
UGVS_LOST_BOMB, UGVS_LOST_PATROL, UGVS_LOST_RANGE = LOST_TO_BOMB, LOST_TO_PATROL, LOST_TO_RANGE
FAILURE_CAUSES = ("none", "ugvs_lost_bomb", "ugvs_lost_patrol", "ugvs_lost_range", "time_limit", "stuck")

#: The critical-path split of the mission time (``TimeStep.extras["split_s"]``), in this order.
SPLIT_NAMES = ("uav_flight", "uav_sweep", "ugv_drive", "ugv_search", "waiting")


@struct.dataclass
class Timeline:
    """What each platoon did and when: the record behind the critical path (``docs/simulator.md``).

    A tick's seconds count in the status each platoon had at the tick's start (a status holds
    for the whole tick) and in the phase of the mission at its start.

    Attributes:
        busy_s: ``f32[P, 2, 2]`` seconds each platoon slot spent busy, indexed ``[slot, phase,
            activity]``: phase 0 before the victim's building is known, 1 after; activity 0 MOVING
            (UAV flight, UGV drive), 1 SEARCHING (UAV facade sweep, UGV indoor search or approach).
        detection_s: ``f32[]`` mission time at which the victim's building became known (-1 before).
        located_by: ``bool[P]`` the platoons whose search located it: UAVs sweeping the goal's facade
            when they saw the victim, or UGVs searching the goal when they reached it.
        reached_by: ``bool[P]`` the UGV platoons searching the goal when the victim was reached.
        lost_to: ``i32[P]`` why each platoon was lost (``NOT_LOST``, ``LOST_TO_BOMB`` ...).
        lost_s: ``f32[P]`` mission time at which each platoon was lost (-1 for one not lost).

    The tick records who and when without reductions over the slots (they cost a kernel each on
    the CPU); :func:`swarmjax.env.timeline.episode_facts` picks the slots once, at the end.
    """

    busy_s: jnp.ndarray
    detection_s: jnp.ndarray
    located_by: jnp.ndarray
    reached_by: jnp.ndarray
    lost_to: jnp.ndarray
    lost_s: jnp.ndarray


@struct.dataclass
class State:
    """The whole simulator state of one episode (a pytree; batch with ``vmap``).

    Attributes:
        scenario: the mission (:class:`swarmjax.scenario.types.Scenario`), routes included.
        talents: ``f32[3]`` UAV talents of this episode (search, cruise m/s, range m).
        platoons: :class:`Platoons`.
        search: :class:`Search`.
        adversaries: :class:`Adversaries`.
        timeline: :class:`Timeline`.
        robots_start: ``i32[]`` robots at the start of the mission.
        range_start: ``f32[P]`` range at the start (for normalising the observation).
        time: ``f32[]`` mission time in seconds.
        acting: ``i32[]`` platoon slot that receives the next order.
        done: ``bool[]`` the episode has ended.
        steps: ``i32[]`` decisions taken so far.
        key: PRNG key for the episode's randomness (adversary hits, the auto-reset).
    """

    scenario: Scenario
    talents: jnp.ndarray
    platoons: Platoons
    search: Search
    adversaries: Adversaries
    timeline: Timeline
    robots_start: jnp.ndarray
    range_start: jnp.ndarray
    time: jnp.ndarray
    acting: jnp.ndarray
    done: jnp.ndarray
    steps: jnp.ndarray
    key: jnp.ndarray


@struct.dataclass
class ArraySpec:
    """Shape and dtype of one array, with optional bounds (a Jumanji-like spec)."""

    shape: tuple = struct.field(pytree_node=False)
    dtype: object = struct.field(pytree_node=False)
    name: str = struct.field(pytree_node=False, default="")
    minimum: float | None = struct.field(pytree_node=False, default=None)
    maximum: float | None = struct.field(pytree_node=False, default=None)

    def generate_value(self) -> jnp.ndarray:
        """A zero array of this spec (useful to initialise networks)."""
        return jnp.zeros(self.shape, self.dtype)


@struct.dataclass
class DiscreteSpec:
    """A scalar integer in ``[0, num_values)``."""

    num_values: int = struct.field(pytree_node=False)
    name: str = struct.field(pytree_node=False, default="action")
    shape: tuple = struct.field(pytree_node=False, default=())
    dtype: object = struct.field(pytree_node=False, default=jnp.int32)

    def generate_value(self) -> jnp.ndarray:
        return jnp.zeros((), jnp.int32)
