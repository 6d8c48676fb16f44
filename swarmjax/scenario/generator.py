"""Scenario generators, injected into :class:`~swarmjax.env.env.SwarmEnv` (Jumanji style).

A generator is a callable ``generator(key) -> Scenario`` that is pure and jittable:

* :class:`ScenarioSampler` draws a fresh mission inside ``jit`` (suspects, adversaries with patrols,
  platoons) from the ranges of a :class:`ScenarioRanges` and computes its routes by Floyd-Warshall
  on the spot, so training can see a new mission every episode;
* :class:`BankGenerator` picks one mission of a stacked bank (train or test, see
  :mod:`swarmjax.scenario.banks`) whose routes were computed once when the bank was loaded.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from swarmjax.config import EnvConfig
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.routes import compute_routes, floyd_warshall, segment_point_distance
from swarmjax.scenario.types import ADV_BOMB, ADV_DYNAMIC, ADV_NONE, ADV_SMOKE, Scenario


@dataclasses.dataclass(frozen=True)
class ScenarioRanges:
    """Inclusive ranges the sampler draws from (static: part of the compiled sampler).

    Counts are inclusive ``(low, high)``; radii in metres, speeds in m/s, times in seconds;
    ``guard_distance`` is how far from a suspect's entrance adversaries are placed and
    ``depot_clearance`` how far from the depot they must stay (so the streets out of the depot
    stay open and each hazard blocks the approaches to a few suspects, not the whole network). The defaults
    are a gentle distribution (fewer adversaries, more time: a random policy rescues the victim in
    about 9 of 10 missions); :data:`HARD`, the paper's mission, is what both scenario banks are drawn from.
    """

    suspects: tuple[int, int] = (5, 10)
    uav_platoons: tuple[int, int] = (2, 4)
    ugv_platoons: tuple[int, int] = (2, 4)
    robots: tuple[int, int] = (3, 6)
    smoke: tuple[int, int] = (0, 2)
    bombs: tuple[int, int] = (0, 2)
    dynamic: tuple[int, int] = (0, 2)
    smoke_radius: tuple[float, float] = (40.0, 70.0)
    bomb_radius: tuple[float, float] = (25.0, 40.0)
    dynamic_radius: tuple[float, float] = (35.0, 55.0)
    dynamic_speed: tuple[float, float] = (1.0, 3.0)
    guard_distance: float = 150.0
    depot_clearance: float = 200.0
    t_max: tuple[float, float] = (700.0, 1000.0)

    def validate(self, config: EnvConfig, city: CityMap) -> None:
        """Raise :class:`SwarmjaxError` if these ranges cannot be drawn on ``city`` with ``config``."""
        for name in ("suspects", "uav_platoons", "ugv_platoons", "robots", "smoke", "bombs", "dynamic"):
            lo, hi = getattr(self, name)
            if lo > hi or lo < 0:
                raise SwarmjaxError(f"ScenarioRanges.{name} = {(lo, hi)} is not a range of non-negative counts")
        if self.suspects[0] < 1 or self.suspects[1] > config.n_bld:
            raise SwarmjaxError(f"ScenarioRanges.suspects = {self.suspects} must lie in [1, n_bld={config.n_bld}]")
        if self.suspects[1] > city.n_buildings:
            raise SwarmjaxError(
                f"scenarios need up to {self.suspects[1]} suspect buildings but the map has only "
                f"{city.n_buildings}; use a larger map or fewer suspects"
            )
        if self.uav_platoons[1] > config.n_uav or self.ugv_platoons[1] > config.n_ugv:
            raise SwarmjaxError("ScenarioRanges asks for more platoons than EnvConfig has slots")
        if self.ugv_platoons[0] < 1:
            raise SwarmjaxError("every scenario needs at least one UGV platoon: only UGVs can rescue")
        if self.robots[0] < 1 or self.robots[1] > config.robots_max:
            raise SwarmjaxError(f"ScenarioRanges.robots = {self.robots} must lie in [1, {config.robots_max}]")
        if self.smoke[1] + self.bombs[1] + self.dynamic[1] > config.n_adv:
            raise SwarmjaxError(f"ScenarioRanges allows more adversaries than n_adv={config.n_adv} slots")
        if not (0 < self.t_max[0] <= self.t_max[1]):
            raise SwarmjaxError(f"ScenarioRanges.t_max = {self.t_max} must be positive seconds, low <= high")


#: The paper's mission (section 5.B), the distribution of the training and test banks (the test
#: scenarios are then edited into hard themes): every slot filled, 4 UAV and 4 UGV platoons, 10
#: suspects and 6 adversaries (two of each kind), with 2-6 robots per platoon (SPEC section 3) and a
#: 20-minute mission (about one battery of a small quadcopter: the sweep endurance of the front's
#: 5 km designs is 1,000-1,500 s; the paper does not state its limit). Sources: ``docs/simulator.md``.
HARD = ScenarioRanges(
    suspects=(10, 10),
    uav_platoons=(4, 4),
    ugv_platoons=(4, 4),
    robots=(2, 6),
    smoke=(2, 2),
    bombs=(2, 2),
    dynamic=(2, 2),
    dynamic_radius=(45.0, 65.0),
    t_max=(1200.0, 1200.0),
)


def attach_routes(city: CityMap, scenario: Scenario) -> Scenario:
    """Fill ``scenario.route_dist`` / ``route_next`` / ``route_bomb`` from the map and the scenario's hazards.

    Hazards are every waypoint of every active adversary (a static one repeats its position),
    with its radius; smoke is avoided by the cautious class only, bombs and patrols by normal and
    cautious. Jittable and ``vmap``-able over scenarios.
    """
    a, k = scenario.patrol.shape[-3:-1]
    level = jnp.select(
        [scenario.adv_type == ADV_SMOKE, scenario.adv_type == ADV_NONE], [1, 0], default=2
    ).astype(jnp.int32)
    routes = compute_routes(
        city.edge_len,
        city.node_xy,
        scenario.patrol.reshape(a * k, 2),
        jnp.repeat(scenario.adv_radius, k),
        jnp.repeat(level, k),
    )
    entrance = city.bld_entrance[scenario.bld]
    routed = scenario.replace(route_dist=routes.dist[:, :, entrance], route_next=routes.next_hop[:, :, entrance])
    return routed.replace(route_bomb=aggressive_routes_through_bombs(city, routed))


def aggressive_routes_through_bombs(city: CityMap, scenario: Scenario) -> jnp.ndarray:
    """``bool[N, B]``: whether the aggressive route from each node to each suspect passes a bomb's blast.

    A street segment counts as it does for a moving UGV platoon (its distance to the bomb under the
    blast radius). Bombs never move or die, so the table is fixed per scenario; it is built by
    pointer doubling along ``route_next`` (after ``r`` rounds each entry covers the first ``2**r``
    hops), ``ceil(log2 N)`` gathers of ``[N, B]`` instead of a walk per start node.
    """
    dist, nxt = scenario.route_dist[0], scenario.route_next[0]
    nodes = jnp.arange(dist.shape[0])[:, None]
    walking = jnp.isfinite(dist) & (dist > 0)
    jump = jnp.where(walking, nxt, nodes)
    seg = segment_point_distance(
        city.node_xy[nodes][:, :, None, :], city.node_xy[jump][:, :, None, :], scenario.patrol[None, None, :, 0, :]
    )
    crossed = walking & jnp.any((seg < scenario.adv_radius) & (scenario.adv_type == ADV_BOMB), axis=-1)
    for _ in range(max((dist.shape[0] - 1).bit_length(), 1)):
        crossed = crossed | jnp.take_along_axis(crossed, jump, axis=0)
        jump = jnp.take_along_axis(jump, jump, axis=0)
    return crossed


def _uniform_int(key, lo_hi: tuple[int, int]) -> jnp.ndarray:
    return jax.random.randint(key, (), lo_hi[0], lo_hi[1] + 1)


def _uniform(key, lo_hi: tuple[float, float], shape=()) -> jnp.ndarray:
    return jax.random.uniform(key, shape, minval=lo_hi[0], maxval=lo_hi[1])


def _active_counts(key, counts: jnp.ndarray, lo_hi: tuple[int, int], slots: int) -> jnp.ndarray:
    """``i32[slots]`` robots per slot: ``counts`` robots in the first ``n ~ U(lo_hi)`` slots, 0 after."""
    n = _uniform_int(key, lo_hi)
    return jnp.where(jnp.arange(slots) < n, counts, 0)


@jax.jit
def shortest_next_hops(city: CityMap) -> jnp.ndarray:
    """``i32[N, N]`` next hops of the fastest routes on the whole street graph (hazard-free)."""
    return floyd_warshall(city.edge_len)[1]


def sample_scenario(
    key: jax.Array, city: CityMap, config: EnvConfig, ranges: ScenarioRanges, shortest_next: jnp.ndarray
) -> Scenario:
    """Draw one scenario (without routes) on ``city``; pure and jittable.

    ``shortest_next`` is :func:`shortest_next_hops` of the map (computed once per map, it places
    adversaries on the fastest routes).

    Suspects are distinct real buildings. Each adversary starts on a street node of the fastest
    route from the depot to a random suspect (or within ``ranges.guard_distance`` of its
    entrance), farther from the depot than ``ranges.depot_clearance`` and its
    radius (bombs also keep every entrance outside their blast); a dynamic adversary's patrol is a
    random walk of ``K - 1`` street hops from its start node.
    """
    b, a, k_wp, u, g = config.n_bld, config.n_adv, config.patrol_len, config.n_uav, config.n_ugv
    keys = iter(jax.random.split(key, 24))

    n_sus = _uniform_int(next(keys), ranges.suspects)
    # Gumbel top-k over the real buildings: B distinct suspects, the first n_sus are active.
    gumbel = jax.random.gumbel(next(keys), city.bld_mask.shape)
    bld = jax.lax.top_k(jnp.where(city.bld_mask, gumbel, -jnp.inf), b)[1].astype(jnp.int32)
    bld_mask = jnp.arange(b) < n_sus
    bld = jnp.where(bld_mask, bld, 0)
    goal = jax.random.randint(next(keys), (), 0, n_sus)

    # Adversary slots are filled smoke first, then bombs, then dynamic ones.
    n_smoke, n_bomb, n_dyn = (_uniform_int(next(keys), r) for r in (ranges.smoke, ranges.bombs, ranges.dynamic))
    slot = jnp.arange(a)
    adv_type = jnp.select(
        [slot < n_smoke, slot < n_smoke + n_bomb, slot < n_smoke + n_bomb + n_dyn],
        [ADV_SMOKE, ADV_BOMB, ADV_DYNAMIC],
        default=ADV_NONE,
    ).astype(jnp.int32)
    radius = jnp.select(
        [adv_type == ADV_SMOKE, adv_type == ADV_BOMB, adv_type == ADV_DYNAMIC],
        [_uniform(next(keys), r, (a,)) for r in (ranges.smoke_radius, ranges.bomb_radius, ranges.dynamic_radius)],
        default=0.0,
    )
    # Adversaries guard the suspects: each starts on the fastest route from the depot to a random
    # suspect (else near its entrance), so aggressive orders run into them. The depot stays outside
    # every danger zone, and a bomb never covers an entrance (that building could then only be
    # reached through the blast).
    entrance_xy = city.node_xy[city.bld_entrance[bld]]  # [B, 2]
    to_entrance = jnp.linalg.norm(city.node_xy[None, :, :] - entrance_xy[:, None, :], axis=-1)  # [B, N]
    guarded = jax.random.randint(next(keys), (a,), 0, n_sus)
    from_depot = jnp.linalg.norm(city.node_xy - city.node_xy[city.depot], axis=-1)
    clearance = jnp.maximum(radius + 30.0, ranges.depot_clearance)
    allowed = city.node_mask[None, :] & (from_depot[None, :] > clearance[:, None])  # [A, N]
    clear = jnp.all(~bld_mask[:, None, None] | (to_entrance[:, None, :] > radius[None, :, None] + 10.0), axis=0)
    allowed = allowed & jnp.where((adv_type == ADV_BOMB)[:, None], clear, True)
    target = city.bld_entrance[bld][guarded]

    def hop(node, _):
        node = shortest_next[node, target]
        return node, node

    _, route = jax.lax.scan(hop, jnp.full((a,), city.depot), None, length=min(city.n_max, 64))  # [L, A]
    on_route = jnp.any(route.T[:, :, None] == jnp.arange(city.n_max), axis=1)  # [A, N]
    near = to_entrance[guarded] < ranges.guard_distance
    logits = jnp.select(
        [allowed & on_route, allowed & near, allowed, city.node_mask], [0.0, -4.0, -8.0, -30.0], default=-jnp.inf
    )
    start = jax.random.categorical(next(keys), logits)  # [A]

    def walk(node, key):
        nbr = jnp.isfinite(city.edge_len[node]) & (jnp.arange(city.n_max) != node)
        nxt = jax.random.categorical(key, jnp.where(nbr, 0.0, -jnp.inf))
        return nxt, nxt

    walk_keys = jax.random.split(next(keys), (a, k_wp - 1))
    _, rest = jax.vmap(lambda s, ks: jax.lax.scan(walk, s, ks))(start, walk_keys)  # [A, K-1]
    dynamic = adv_type == ADV_DYNAMIC
    nodes = jnp.concatenate([start[:, None], jnp.where(dynamic[:, None], rest, start[:, None])], axis=1)
    patrol = jnp.where((adv_type != ADV_NONE)[:, None, None], city.node_xy[nodes], 0.0)
    speed = jnp.where(dynamic, _uniform(next(keys), ranges.dynamic_speed, (a,)), 0.0)

    robots = jax.random.randint(next(keys), (u + g,), ranges.robots[0], ranges.robots[1] + 1)
    robots = jnp.concatenate(
        [
            _active_counts(next(keys), robots[:u], ranges.uav_platoons, u),
            _active_counts(next(keys), robots[u:], ranges.ugv_platoons, g),
        ]
    ).astype(jnp.int32)

    n = city.n_max
    return Scenario(
        depot=city.depot.astype(jnp.int32),
        bld=bld,
        bld_mask=bld_mask,
        goal=goal.astype(jnp.int32),
        adv_type=adv_type,
        adv_radius=radius.astype(jnp.float32),
        patrol=patrol.astype(jnp.float32),
        adv_speed=speed.astype(jnp.float32),
        robots=robots,
        t_max=_uniform(next(keys), ranges.t_max).astype(jnp.float32),
        route_dist=jnp.zeros((3, n, b), jnp.float32),
        route_next=jnp.zeros((3, n, b), jnp.int32),
        route_bomb=jnp.zeros((n, b), bool),
    )


class ScenarioSampler:
    """Fresh scenarios drawn inside ``jit``, routes included (one Floyd-Warshall per draw).

    Args:
        city: the map.
        config: slot counts.
        ranges: the distribution (default: the gentle defaults of :class:`ScenarioRanges`).
    """

    def __init__(self, city: CityMap, config: EnvConfig, ranges: ScenarioRanges = ScenarioRanges()):
        ranges.validate(config, city)
        self.city, self.config, self.ranges = city, config, ranges
        self.shortest_next = shortest_next_hops(city)

    def __call__(self, key: jax.Array) -> Scenario:
        spec = sample_scenario(key, self.city, self.config, self.ranges, self.shortest_next)
        return attach_routes(self.city, spec)


@struct.dataclass
class BankGenerator:
    """Scenarios of a stacked bank: ``generator(key)`` picks one uniformly, ``generator.get(i)`` one by index.

    Attributes:
        bank: a :class:`Scenario` whose arrays have a leading axis ``S`` (routes attached).
        shuffle_goals: ``generator(key)`` also draws the victim's building afresh, uniformly among
            the scenario's suspects (``get`` never does). The observation's prior is uniform over
            the suspects (paper §3); with the victim fixed per scenario, a policy trained on a small
            bank learns where each scenario's victim sits instead of how to search
            (``docs/training.md``, "Victims drawn afresh").
    """

    bank: Scenario
    shuffle_goals: bool = struct.field(pytree_node=False, default=False)

    @property
    def num_scenarios(self) -> int:
        return int(self.bank.goal.shape[0])

    def get(self, index) -> Scenario:
        """Scenario ``index`` (an ``int`` or traced ``i32[]``), as stored."""
        return jax.tree.map(lambda x: x[index], self.bank)

    def __call__(self, key: jax.Array) -> Scenario:
        if not self.shuffle_goals:
            # The whole key picks the scenario, so a plain bank's draws do not depend on whether
            # the goal-shuffling split of the key exists.
            return self.get(jax.random.randint(key, (), 0, self.num_scenarios))
        k_pick, k_goal = jax.random.split(key)
        scenario = self.get(jax.random.randint(k_pick, (), 0, self.num_scenarios))
        goal = jax.random.randint(k_goal, (), 0, jnp.sum(scenario.bld_mask))
        return scenario.replace(goal=goal.astype(jnp.int32))
