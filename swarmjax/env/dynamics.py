"""Platoon motion, orders and the event-driven tick of the simulator.

Time advances in ticks that end at the next *event*: a moving platoon reaching a street node, a
search reaching a threshold (victim seen or reached, building done), a platoon running out of
range, a dynamic adversary reaching a patrol waypoint, or ``T_max``. Between events every rate is
constant, so positions, range and progress advance exactly; a tick also never exceeds
``EnvConfig.dt`` so that exposure to moving adversaries and smoke membership (evaluated once per
tick) stay accurate. See ``docs/simulator.md`` for the profile behind this choice.

Everything is vectorised over platoon slots (``P``), suspects (``B``) and adversaries (``A``);
nothing loops over entities in Python. Under ``vmap``, :func:`run_until_decision` batches its tick
loop by hand (a ``custom_vmap`` rule): the environments that still need ticks are packed into a
narrower batch, so a batch does not run as many ticks as its slowest environment needs, and each
environment gets exactly the ticks, keys and floats it would get alone (``docs/simulator.md``).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from flax import struct

from swarmjax import rng
from swarmjax.env import adversaries, search, timeline
from swarmjax.config import EnvConfig
from swarmjax.env.types import DEAD, IDLE, MOVING, SEARCHING, TALENT_CRUISE, Adversaries, Platoons, State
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
    return _masks(config, scenario, platoons, srch, _own_routes(scenario))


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


@struct.dataclass
class _Pending:
    """A tick half done: motion and adversary moves applied, hits not yet drawn (see :func:`tick`)."""

    platoons: Platoons
    adversaries: Adversaries
    functional: jnp.ndarray
    exposure: adversaries.Exposure
    rates: search.SearchRates
    goal: jnp.ndarray
    dt: jnp.ndarray


def _hop(routes, cls, node, goal) -> jnp.ndarray:
    """``route_next[cls, node, goal]`` of one environment; ``routes = (route_dist, route_next, lane)``
    holds that environment's ``[3, N, B]`` tables (``lane`` None) or a whole batch's (``lane`` its row)."""
    _, table, lane = routes
    return table[cls, node, goal] if lane is None else table[lane, cls, node, goal]


def _route_rows(routes, node) -> jnp.ndarray:
    """``f32[P, 3, B]`` route distances from each platoon's ``node`` (``routes`` as in :func:`_hop`)."""
    table, _, lane = routes
    return jnp.moveaxis(table[:, node, :], 1, 0) if lane is None else table[lane, :, node, :]


def _own_routes(scenario: Scenario):
    return scenario.route_dist, scenario.route_next, None


def _masks(config: EnvConfig, scenario: Scenario, platoons: Platoons, srch, routes) -> jnp.ndarray:
    """:func:`action_masks` with the route tables given separately (``routes`` as in :func:`_hop`)."""
    uav = is_uav(config)[:, None]
    dist = _route_rows(routes, platoons.node)  # [P, 3, B]
    reachable = jnp.isfinite(dist) & (dist <= platoons.range[:, None, None])
    open_out = (srch.outdoor < 1.0) & ~srch.detected
    open_in = srch.indoor < 1.0
    open_slot = scenario.bld_mask & (srch.belief > 0) & jnp.where(uav, open_out[None], open_in[None])  # [P, B]
    return reachable & open_slot[:, None, :]


def _advance(config: EnvConfig, city: CityMap, state: State, routes) -> _Pending:
    """The first half of a tick: its length, the motion, the adversaries' moves and the exposure."""
    scen, p, srch, adv = state.scenario, state.platoons, state.search, state.adversaries
    uav = is_uav(config)
    moving, searching = p.status == MOVING, p.status == SEARCHING
    functional = p.status != DEAD

    xy_start = platoon_xy(city, p)
    slowed = uav & adversaries.in_smoke(scen, adv, xy_start)
    cruise = state.talents[TALENT_CRUISE] * jnp.where(slowed, config.smoke_slowdown, 1.0)
    speed = jnp.where(uav, cruise, config.ugv_speed)
    t_node = jnp.where(moving, (city.edge_len[p.node, p.nxt] - p.along) / speed, jnp.inf)
    burn = jnp.where(moving, speed, jnp.where(searching & uav, search.sweep_burn(config, state.talents), 0.0))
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
    hop = _hop(routes, p.path, node, goal)
    at_target = arrived & (hop == node)
    p = p.replace(
        node=node,
        nxt=jnp.where(arrived, hop, p.nxt),
        along=jnp.where(arrived | ~moving, 0.0, p.along + speed * dt),
        range=jnp.where(t_empty <= dt, 0.0, jnp.maximum(p.range - burn * dt, 0.0)),
        status=jnp.where(at_target, SEARCHING, p.status),
    )
    adv_end = adversaries.move(scen, adv, dt, t_waypoint)
    exp = adversaries.exposure(config, scen, functional, xy_start, platoon_xy(city, p), adv, adv_end)
    return _Pending(platoons=p, adversaries=adv_end, functional=functional, exposure=exp, rates=rates, goal=goal, dt=dt)


def _settle(config: EnvConfig, state: State, pend: _Pending, hit: jnp.ndarray) -> State:
    """The second half of a tick: hits, engagements, search progress, the platoons' new status and
    the timeline's record of the tick."""
    scen, dt, goal = state.scenario, pend.dt, pend.goal
    uav = is_uav(config)
    p, adv_end = adversaries.apply_exposure(
        config, scen, pend.platoons, pend.functional, pend.exposure, hit, pend.adversaries, dt
    )
    srch = search.advance(pend.rates, scen, state.search, dt)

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
    time = state.time + dt
    record = timeline.record(
        config, scen, state.timeline, state.platoons, p, state.search, srch, pend.exposure.bombed, time, dt
    )
    return state.replace(platoons=p, search=srch, adversaries=adv_end, timeline=record, time=time)


def tick(config: EnvConfig, city: CityMap, state: State, key: jax.Array) -> State:
    """Advance the simulation to the next event (or by at most ``config.dt`` seconds)."""
    return _tick(config, city, state, key, _own_routes(state.scenario))


def _tick(config: EnvConfig, city: CityMap, state: State, key: jax.Array, routes) -> State:
    pend = _advance(config, city, state, routes)
    seen_by, dt = pend.exposure.seen_by, pend.dt
    # Hits are only drawn when one is possible (they are all false otherwise, whatever the draw).
    # (Results built from the operands, not constants, keep ``cond`` happy inside ``shard_map``.)
    hit = jax.lax.cond(
        adversaries.may_hit(seen_by, dt),
        lambda: adversaries.draw_hits(config, key, seen_by, dt),
        lambda: jnp.zeros_like(seen_by, dtype=bool),
    )
    return _settle(config, state, pend, hit)


def mission_over(config: EnvConfig, state: State, masks: jnp.ndarray) -> jnp.ndarray:
    """``bool[]``: rescued, out of time, no functional UGV left, or nobody busy and nothing to order."""
    return _over(config, state, jnp.any(needs_order(state.platoons, masks)))


def _over(config: EnvConfig, state: State, ready: jnp.ndarray) -> jnp.ndarray:
    """:func:`mission_over` given ``ready``, whether some idle platoon has a valid order."""
    p = state.platoons
    ugv_left = jnp.any((p.status != DEAD) & ~is_uav(config))
    busy = jnp.any((p.status == MOVING) | (p.status == SEARCHING))
    stuck = ~busy & ~ready
    return state.search.rescued | (state.time >= state.scenario.t_max) | ~ugv_left | stuck


def _status(config: EnvConfig, state: State, routes) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(mission over, some idle platoon has an order)`` as :func:`mission_over` and :func:`needs_order` give them."""
    masks = _masks(config, state.scenario, state.platoons, state.search, routes)
    ready = jnp.any(needs_order(state.platoons, masks))
    return _over(config, state, ready), ready


def _finish(config: EnvConfig, state: State, done, n, masks=None) -> tuple[State, jnp.ndarray, jnp.ndarray]:
    if masks is None:
        masks = action_masks(config, state.scenario, state.platoons, state.search)
    acting = jnp.argmax(needs_order(state.platoons, masks)).astype(jnp.int32)
    return state.replace(done=done, acting=acting), masks, n


def _run_single(config: EnvConfig, city: CityMap, state: State) -> tuple[State, jnp.ndarray, jnp.ndarray]:
    """:func:`run_until_decision` for one environment."""
    routes = _own_routes(state.scenario)

    def cond(carry):
        _, done, ready, n = carry
        return ~done & ~ready & (n < config.max_ticks)

    def body(carry):
        st, _, _, n = carry
        key, sub = rng.split_key(st.key)
        st = _tick(config, city, st.replace(key=key), sub, routes)
        done, ready = _status(config, st, routes)
        return st, done, ready, n + 1

    done, ready = _status(config, state, routes)
    state, done, _, n = jax.lax.while_loop(cond, body, (state, done | state.done, ready, jnp.int32(0)))
    return _finish(config, state, done, n)


def loop_width(batch: int) -> int:
    """Environments ticked together by the batched loop of :func:`run_until_decision` (see there)."""
    return max(16, batch // 32)


def _pack(tree):
    """The leaves of a batched pytree as one ``[batch, columns]`` array per dtype (bit for bit)."""
    leaves, treedef = jax.tree.flatten(tree)
    groups, layout = {}, []
    for x in leaves:
        impl = jax.random.key_impl(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else None
        data = jax.random.key_data(x) if impl is not None else x
        cols = data.reshape(data.shape[0], -1)
        group = groups.setdefault(str(data.dtype), [])
        layout.append((str(data.dtype), sum(c.shape[1] for c in group), cols.shape[1], data.shape[1:], impl))
        group.append(cols)
    return {k: jnp.concatenate(g, axis=1) for k, g in groups.items()}, (treedef, tuple(layout))


def _unpack(packed, spec):
    treedef, layout = spec
    leaves = []
    for dtype, start, width, shape, impl in layout:
        x = packed[dtype][:, start : start + width].reshape(-1, *shape)
        leaves.append(x if impl is None else jax.random.wrap_key_data(x, impl=impl))
    return jax.tree.unflatten(treedef, leaves)


_DYNAMIC = ("platoons", "search", "adversaries", "timeline", "time", "key")


@struct.dataclass
class _Reach:
    """Per environment of a batched loop: where each platoon can next be idle, and what it reaches from there.

    Attributes:
        target: ``i32[P]`` the node of a platoon that is not moving (its node now), else the entrance
            of the suspect it is driving to (where it will search, then be idle).
        dist: ``f32[P, B]`` route distance from ``target`` to each suspect, the minimum over path classes.
    """

    target: jnp.ndarray
    dist: jnp.ndarray


def _reach(config: EnvConfig, city: CityMap, state: State, routes) -> _Reach:
    p = state.platoons
    entrance = city.bld_entrance[state.scenario.bld[jnp.maximum(p.goal, 0)]]
    target = jnp.where(p.status == MOVING, entrance, p.node)
    return _Reach(target=target, dist=jnp.min(_route_rows(routes, target), axis=1))


def _quick_status(config: EnvConfig, state: State, reach: _Reach) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """``(mission over, ready, exact)`` as :func:`_status` gives them, without gathering route rows.

    Only idle platoons count for ``ready``, and while an environment waits for its decision an
    idle platoon stands where it stood at the start (idle or searching there) or at the entrance
    it was driving to: its rows are in ``reach``. ``any_c (isfinite(d_c) & d_c <= r)`` is
    ``isfinite(min_c d_c) & min_c d_c <= r``. ``exact`` is false if an idle platoon stands
    anywhere else (route tables in which a route ends elsewhere), and the caller then uses :func:`_status`.
    """
    p, srch, scen = state.platoons, state.search, state.scenario
    uav = is_uav(config)[:, None]
    open_out = (srch.outdoor < 1.0) & ~srch.detected
    open_in = srch.indoor < 1.0
    open_slot = scen.bld_mask & (srch.belief > 0) & jnp.where(uav, open_out[None], open_in[None])  # [P, B]
    reachable = jnp.isfinite(reach.dist) & (reach.dist <= p.range[:, None])
    idle = p.status == IDLE
    ready = jnp.any(idle & jnp.any(reachable & open_slot, axis=-1))
    exact = ~jnp.any(idle & (p.node != reach.target))
    return _over(config, state, ready), ready, exact


def _run_batched(config: EnvConfig, city: CityMap, state: State, batch: int):
    """:func:`run_until_decision` for a batch ``state`` (every leaf with a leading axis ``batch``).

    Each iteration ticks the first ``loop_width(batch)`` environments that still need ticks, picked
    by index and gathered into a narrower batch, and scatters them back; an environment that
    reached its decision drops out and the next waiting one takes its place. Every environment
    thus sees exactly the ticks it would see alone (same order, same keys), but the loop does not
    ticks the whole batch for as long as its slowest environment needs. The route tables stay in
    place (indexed by lane) and the rest is gathered and scattered as one array per dtype, since
    on the CPU each gather or scatter costs about as much as the small tick work it moves.
    """
    width = loop_width(batch)
    scen = state.scenario
    tables = (scen.route_dist, scen.route_next)
    # What a tick reads and writes, without the route tables (they stay in place, indexed by lane).
    light = state.replace(scenario=scen.replace(route_dist=None, route_next=None, route_bomb=None))
    lanes = jnp.arange(batch, dtype=jnp.int32)
    status = jax.vmap(lambda st, lane: _status(config, st, (*tables, lane)))
    masks = jax.vmap(action_masks, in_axes=(None, 0, 0, 0))(config, scen, state.platoons, state.search)
    ready = jax.vmap(lambda p, m: jnp.any(needs_order(p, m)))(state.platoons, masks)
    done = jax.vmap(lambda st, r: _over(config, st, r))(light, ready) | state.done
    n0 = jnp.zeros_like(done, dtype=jnp.int32)

    def waiting(done, ready, n):
        return ~done & ~ready & (n < config.max_ticks)

    def tick_lanes(st, reach, lane, live):
        key, sub = jax.vmap(rng.split_key)(st.key)
        st = st.replace(key=key)
        pend = jax.vmap(lambda s, lane_table: _advance(config, city, s, (*tables, lane_table)))(st, lane)
        seen_by, dt = pend.exposure.seen_by, pend.dt
        possible = jnp.any(jax.vmap(adversaries.may_hit)(seen_by, dt) & live)
        hit = jax.lax.cond(
            possible,
            lambda: jax.vmap(lambda k, sb, d: adversaries.draw_hits(config, k, sb, d))(sub, seen_by, dt),
            lambda: jnp.zeros_like(seen_by, dtype=bool),
        )
        st = jax.vmap(lambda s, p, h: _settle(config, s, p, h))(st, pend, hit)
        d, r, exact = jax.vmap(lambda s, rc: _quick_status(config, s, rc))(st, reach)
        d, r = jax.lax.cond(jnp.all(exact | ~live), lambda: (d, r), lambda: status(st, lane))
        return st, d, r

    def loop(light, done, ready):
        reach = jax.vmap(lambda st, lane: _reach(config, city, st, (*tables, lane)))(light, lanes)
        if width >= batch:  # the whole batch every iteration, finished environments left as they are

            def body(carry):
                st, done, ready, n = carry
                active = waiting(done, ready, n)
                new, d, r = tick_lanes(st, reach, lanes, active)
                keep = lambda a, b: jnp.where(active.reshape(active.shape + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
                return jax.tree.map(keep, new, st), jnp.where(active, d, done), jnp.where(active, r, ready), n + active

            cond = lambda carry: jnp.any(waiting(*carry[1:]))  # noqa: E731
            light, done, _, n = jax.lax.while_loop(cond, body, (light, done, ready, n0))
            return light, done, n

        dyn = {k: getattr(light, k) for k in _DYNAMIC} | {"done": done, "ready": ready, "n": n0}
        const, const_spec = _pack((light.replace(**{k: None for k in _DYNAMIC}), reach))
        packed, spec = _pack(dyn)

        def flags(packed):
            d = _unpack(packed, spec)
            return waiting(d["done"], d["ready"], d["n"])

        def body(packed):
            idx = jnp.nonzero(flags(packed), size=width, fill_value=batch)[0]
            lane = jnp.minimum(idx, batch - 1)
            d = _unpack({k: v[lane] for k, v in packed.items()}, spec)
            rest, reach_lane = _unpack({k: v[lane] for k, v in const.items()}, const_spec)
            st = rest.replace(**{k: d[k] for k in _DYNAMIC})
            st, dn, rd = tick_lanes(st, reach_lane, lane, idx < batch)
            new, _ = _pack({k: getattr(st, k) for k in _DYNAMIC} | {"done": dn, "ready": rd, "n": d["n"] + 1})
            return {k: v.at[idx].set(new[k], mode="drop") for k, v in packed.items()}

        d = _unpack(jax.lax.while_loop(lambda packed: jnp.any(flags(packed)), body, packed), spec)
        return light.replace(**{k: d[k] for k in _DYNAMIC}), d["done"], d["n"]

    def ticked(light, done, ready):
        light, done, n = loop(light, done, ready)
        p, srch = light.platoons, light.search
        return light, done, n, jax.vmap(action_masks, in_axes=(None, 0, 0, 0))(config, scen, p, srch)

    # Most decisions need no tick at all; then the loop, its set-up and the final
    # masks (those of the unchanged state) are skipped.
    skip = lambda light, done, ready: (light, done, n0, masks)  # noqa: E731
    light, done, n, masks = jax.lax.cond(jnp.any(waiting(done, ready, n0)), ticked, skip, light, done, ready)
    state = light.replace(scenario=scen)
    return jax.vmap(lambda st, d, k, m: _finish(config, st, d, k, m))(state, done, n, masks)


@functools.lru_cache(maxsize=None)
def _runner(config: EnvConfig):
    @jax.custom_batching.custom_vmap
    def run(city, state):
        return _run_single(config, city, state)

    @run.def_vmap
    def run_batch(batch, in_batched, city, state):
        city_batched, state_batched = in_batched
        if any(jax.tree.leaves(city_batched)):
            raise ValueError("run_until_decision batches the environments of one city: vmap it with the city unbatched")
        state = jax.tree.map(lambda x, b: x if b else jnp.broadcast_to(x, (batch, *x.shape)), state, state_batched)
        out = _run_batched(config, city, state, batch)
        return out, jax.tree.map(lambda _: True, out)

    return run


def first_decision(config: EnvConfig, state: State) -> tuple[State, jnp.ndarray, jnp.ndarray]:
    """:func:`run_until_decision` for an episode's first state, which it would leave without a tick.

    Every platoon starts idle or dead, so nobody is busy, and a mission in which nobody is busy
    and no idle platoon has an order is over (``stuck`` in :func:`_over`): the loop's condition
    is false before its first tick. Without the loop a reset compiles to a fraction of the code.
    """
    masks = action_masks(config, state.scenario, state.platoons, state.search)
    ready = jnp.any(needs_order(state.platoons, masks))
    return _finish(config, state, _over(config, state, ready) | state.done, jnp.int32(0), masks)


def run_until_decision(config: EnvConfig, city: CityMap, state: State) -> tuple[State, jnp.ndarray, jnp.ndarray]:
    """Tick until an idle platoon has something to do or the mission is over (bounded loop).

    Under ``vmap`` the loop is batched by hand (:func:`_run_batched`): environments that still
    need ticks are packed into a narrower batch, so a batch does not tick every environment
    for as long as its slowest one needs. Each environment's result is the same as alone.

    Returns:
        The state (``acting`` and ``done`` set), the masks ``bool[P, 3, B]`` and the tick count.
    """
    return _runner(config)(city, state)
