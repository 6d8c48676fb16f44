"""Platoon motion, orders and the event-driven tick of the simulator.

Time advances in ticks that end at the next *event*: a moving platoon reaching a street node, a
search reaching a threshold (victim seen or reached, building done), a platoon running out of
range, a dynamic adversary reaching a patrol waypoint, or ``T_max``. Between events every rate is
constant, so positions, range and progress advance exactly; a tick also never exceeds
``EnvConfig.dt`` so that exposure to moving adversaries and smoke membership (evaluated once per
tick) stay accurate. See ``docs/simulator.md`` for the profile behind this choice.

Everything is vectorised over platoon slots (``P``), suspects (``B``) and adversaries (``A``);
nothing loops over entities in Python.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from swarmjax.env import adversaries, search
from swarmjax.env.config import EnvConfig
from swarmjax.env.types import DEAD, IDLE, MOVING, SEARCHING, TALENT_CRUISE, Platoons, State
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.types import Scenario


def is_uav(config: EnvConfig) -> jnp.ndarray:
    """``bool[P]``: UAV slots come first."""
    return jnp.arange(config.n_platoons) < config.n_uav


def platoon_xy(city: CityMap, platoons: Platoons) -> jnp.ndarray:
    """``f32[P, 2]`` positions: ``along`` metres down the street from ``node`` to ``nxt``."""
    a, b = city.node_xy[platoons.node], city.node_xy[platoons.nxt]
    length = city.edge_len[platoons.node, platoons.nxt]
    frac = jnp.where(platoons.node == platoons.nxt, 0.0, platoons.along / jnp.where(length > 0, length, 1.0))
    return a + jnp.clip(frac, 0.0, 1.0)[:, None] * (b - a)


def action_masks(config: EnvConfig, scenario: Scenario, platoons: Platoons, srch) -> jnp.ndarray:
    """``bool[P, 3, B]``: which (path class, suspect) orders each platoon could take now.

    An order is valid if the slot is active, still possibly holds the victim (belief > 0), has not
    been searched to the end by this platoon type, and its entrance is reachable on that path class
    within the platoon's remaining range. UAVs have nothing left to do once the victim is located.
    Only idle platoons are ever asked; the mask is computed for all so the caller can tell which
    idle platoon has something to do.
    """
    uav = is_uav(config)[:, None]
    dist = jnp.moveaxis(scenario.route_dist[:, platoons.node, :], 1, 0)  # [P, 3, B]
    reachable = jnp.isfinite(dist) & (dist <= platoons.range[:, None, None])
    open_out = (srch.outdoor < 1.0) & ~srch.detected
    open_in = srch.indoor < 1.0
    open_slot = scenario.bld_mask & (srch.belief > 0) & jnp.where(uav, open_out[None], open_in[None])  # [P, B]
    return reachable & open_slot[:, None, :]


def needs_order(platoons: Platoons, masks: jnp.ndarray) -> jnp.ndarray:
    """``bool[P]`` idle platoons with at least one valid order (those with none are parked)."""
    return (platoons.status == IDLE) & jnp.any(masks, axis=(1, 2))


def give_order(config: EnvConfig, scenario: Scenario, platoons: Platoons, who, action) -> Platoons:
    """Send platoon ``who`` to suspect ``action % B`` by path class ``action // B``."""
    cls, slot = action // config.n_bld, action % config.n_bld
    here = platoons.node[who]
    arrived = scenario.route_dist[cls, here, slot] == 0.0
    return platoons.replace(
        nxt=platoons.nxt.at[who].set(jnp.where(arrived, here, scenario.route_next[cls, here, slot])),
        along=platoons.along.at[who].set(0.0),
        status=platoons.status.at[who].set(jnp.where(arrived, SEARCHING, MOVING)),
        goal=platoons.goal.at[who].set(slot),
        path=platoons.path.at[who].set(cls),
    )


def tick(config: EnvConfig, city: CityMap, state: State, key: jax.Array) -> State:
    """Advance the simulation to the next event (or by at most ``config.dt`` seconds)."""
    scen, p, srch, adv = state.scenario, state.platoons, state.search, state.adversaries
    uav = is_uav(config)
    moving, searching = p.status == MOVING, p.status == SEARCHING
    functional = p.status != DEAD

    xy_start = platoon_xy(city, p)
    slowed = uav & adversaries.in_smoke(scen, adv, xy_start)
    cruise = state.talents[TALENT_CRUISE] * jnp.where(slowed, config.smoke_slowdown, 1.0)
    speed = jnp.where(uav, cruise, config.ugv_speed)
    t_node = jnp.where(moving, (city.edge_len[p.node, p.nxt] - p.along) / speed, jnp.inf)
    burn = jnp.where(moving, speed, jnp.where(searching & uav, config.hover_burn, 0.0))
    t_empty = jnp.where(functional & (burn > 0), p.range / jnp.where(burn > 0, burn, 1.0), jnp.inf)
    rates = search.search_rates(config, city, scen, state.talents, p, srch)
    t_waypoint = adversaries.time_to_waypoint(scen, adv)
    dt = jnp.minimum(
        jnp.minimum(jnp.minimum(config.dt, scen.t_max - state.time), jnp.min(t_node)),
        jnp.minimum(jnp.minimum(jnp.min(t_empty), search.time_to_event(rates, srch)), jnp.min(t_waypoint)),
    )
    dt = jnp.maximum(dt, 0.0)

    # Motion: a platoon whose node event is due arrives and takes the next hop (or starts searching).
    arrived = moving & (t_node <= dt)
    node = jnp.where(arrived, p.nxt, p.node)
    goal = jnp.maximum(p.goal, 0)
    hop = scen.route_next[p.path, node, goal]
    at_target = arrived & (hop == node)
    p = p.replace(
        node=node,
        nxt=jnp.where(arrived, hop, p.nxt),
        along=jnp.where(arrived | ~moving, 0.0, p.along + speed * dt),
        range=jnp.where(t_empty <= dt, 0.0, jnp.maximum(p.range - burn * dt, 0.0)),
        status=jnp.where(at_target, SEARCHING, p.status),
    )
    adv_end = adversaries.move(scen, adv, dt, t_waypoint)
    p, adv_end = adversaries.interact(
        key, config, scen, p, functional, xy_start, platoon_xy(city, p), adv, adv_end, dt
    )
    srch = search.advance(rates, scen, srch, dt)

    # A search ends when its building is done for this platoon type, or when it has become
    # pointless because the victim was located elsewhere (UGVs) or at all (UAVs).
    here_done = jnp.where(
        uav,
        (srch.outdoor[goal] >= 1.0) | srch.detected,
        (srch.indoor[goal] >= 1.0) | (srch.detected & (goal != scen.goal)),
    )
    status = jnp.where((p.status == SEARCHING) & here_done, IDLE, p.status)
    broken = (p.robots <= 0) | (p.range <= 0.0) | (p.health <= 0.0)
    status = jnp.where(broken, DEAD, status)
    still = status != MOVING
    p = p.replace(status=status, nxt=jnp.where(still, p.node, p.nxt), along=jnp.where(still, 0.0, p.along))
    return state.replace(platoons=p, search=srch, adversaries=adv_end, time=state.time + dt)


def mission_over(config: EnvConfig, state: State, masks: jnp.ndarray) -> jnp.ndarray:
    """``bool[]``: rescued, out of time, no functional UGV left, or nobody busy and nothing to order."""
    p = state.platoons
    ugv_left = jnp.any((p.status != DEAD) & ~is_uav(config))
    busy = jnp.any((p.status == MOVING) | (p.status == SEARCHING))
    stuck = ~busy & ~jnp.any(needs_order(p, masks))
    return state.search.rescued | (state.time >= state.scenario.t_max) | ~ugv_left | stuck


def run_until_decision(config: EnvConfig, city: CityMap, state: State) -> tuple[State, jnp.ndarray, jnp.ndarray]:
    """Tick until an idle platoon has something to do or the mission is over (bounded loop).

    Returns:
        The state (``acting`` and ``done`` set), the masks ``bool[P, 3, B]`` and the tick count.
    """

    def status(st):
        masks = action_masks(config, st.scenario, st.platoons, st.search)
        return masks, mission_over(config, st, masks), jnp.any(needs_order(st.platoons, masks))

    def cond(carry):
        _, _, done, ready, n = carry
        return ~done & ~ready & (n < config.max_ticks)

    def body(carry):
        st, _, _, _, n = carry
        key, sub = jax.random.split(st.key)
        st = tick(config, city, st.replace(key=key), sub)
        masks, done, ready = status(st)
        return st, masks, done, ready, n + 1

    masks, done, ready = status(state)
    done = done | state.done
    state, masks, done, _, n = jax.lax.while_loop(cond, body, (state, masks, done, ready, jnp.int32(0)))
    acting = jnp.argmax(needs_order(state.platoons, masks)).astype(jnp.int32)
    return state.replace(done=done, acting=acting), masks, n
