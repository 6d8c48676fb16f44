"""Hand-built situations: rescue, detection, time-out, and each adversary type, with the critical
path and the failure cause each one is known to have."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.env import EnvConfig, SwarmEnv
from swarmjax.env import dynamics
from swarmjax.env.types import (
    DEAD,
    IDLE,
    LOST_TO_BOMB,
    LOST_TO_PATROL,
    NO_FAILURE,
    SEARCHING,
    SPLIT_NAMES,
    TIME_LIMIT,
    UGVS_LOST_BOMB,
    UGVS_LOST_PATROL,
)
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import make_scenario
from swarmjax.scenario.routes import AGGRESSIVE, CAUTIOUS, floyd_warshall, path_nodes

CONFIG = EnvConfig()
U, B = CONFIG.n_uav, CONFIG.n_bld


@pytest.fixture(scope="module")
def world():
    city, _ = procedural_city(4)
    env = SwarmEnv(city, CONFIG)
    xy, ent = np.asarray(city.node_xy), np.asarray(city.bld_entrance)
    real = np.flatnonzero(np.asarray(city.bld_mask))
    depot = int(city.depot)
    far = real[np.argsort(-np.linalg.norm(xy[ent[real]] - xy[depot], axis=-1))]
    effort = np.asarray(city.bld_floors) * np.asarray(city.bld_area)
    return {
        "city": city,
        "env": env,
        "reset": jax.jit(env.reset_to),
        "step": jax.jit(env.step),
        "far": far,  # buildings, farthest from the depot first
        "big": real[np.argsort(-effort[real])],  # largest indoor effort first
        "xy": xy,
        "ent": ent,
        "depot": depot,
    }


def _run(world, scenario, actions=(), key=0, max_steps=100):
    """Reset, play ``actions`` (ints, or None for the first valid action), then first-valid to the end."""
    state, ts = world["reset"](jax.random.key(key), world["env"].default_params(), scenario)
    history = [state]
    for i in range(max_steps):
        if bool(ts.last()):
            break
        a = actions[i] if i < len(actions) and actions[i] is not None else int(jnp.argmax(ts.observation.action_mask))
        state, ts = world["step"](state, jnp.int32(a))
        history.append(state)
    return state, ts, history


def _critical_path(ts):
    """The last step's critical path as host values, checked: a split of the mission time into
    non-negative parts, and a failure cause exactly when the mission failed."""
    facts = {name: np.asarray(ts.extras[name]) for name in ts.extras}
    split = dict(zip(SPLIT_NAMES, facts["split_s"].tolist()))
    assert min(split.values()) >= 0.0
    np.testing.assert_allclose(sum(split.values()), float(ts.extras["time_s"]), rtol=1e-5, atol=1e-4)
    assert (int(facts["failure_cause"]) == NO_FAILURE) == bool(ts.extras["success"])
    return facts, split


def test_rescue_by_indoor_search_gives_eq12_reward(world):
    scen = make_scenario(world["city"], CONFIG, suspects=[int(world["far"][3])], goal=0, uav_robots=(), ugv_robots=(4,))
    state, ts, _ = _run(world, scen, [CAUTIOUS * B + 0])
    assert bool(ts.last()) and bool(ts.extras["success"])
    expected = 1.0 - float(state.time) / float(scen.t_max) + 1.0
    np.testing.assert_allclose(float(ts.reward), expected, rtol=1e-5)
    assert float(state.search.indoor[0]) == pytest.approx(float(state.search.u_in))
    # The UGV platoon found the victim by its own search: the whole path is its drive and search.
    facts, split = _critical_path(ts)
    assert int(facts["detector"]) == int(facts["finisher"]) == int(facts["critical_platoon"]) == U
    assert float(facts["detection_s"]) == pytest.approx(float(state.time))
    assert split["uav_flight"] == split["uav_sweep"] == 0.0 and split["waiting"] < 1e-3
    route_m = float(scen.route_dist[CAUTIOUS, int(scen.depot), 0])
    np.testing.assert_allclose(split["ugv_drive"], route_m / CONFIG.ugv_speed, rtol=1e-4)


def test_uav_detection_makes_belief_one_hot_and_ugvs_converge(world):
    far = world["far"]
    scen = make_scenario(
        world["city"], CONFIG, suspects=[int(n) for n in far[:3]], goal=1, uav_robots=(6,), ugv_robots=(3,)
    )
    # UAV to the goal, the UGV to another suspect; then first-valid orders.
    state, ts, history = _run(world, scen, [AGGRESSIVE * B + 1, AGGRESSIVE * B + 2])
    first = next(s for s in history if bool(s.search.detected))
    np.testing.assert_array_equal(np.asarray(first.search.belief), [0, 1, 0, *[0] * (B - 3)])
    assert float(first.search.outdoor[1]) >= float(first.search.u_out) - 1e-6
    # Once located, no UAV order is valid and a UGV can only go to the goal.
    masks = dynamics.action_masks(CONFIG, first.scenario, first.platoons, first.search)
    assert not bool(jnp.any(masks[:U]))
    assert not bool(jnp.any(masks[U:, :, jnp.arange(B) != 1]))
    assert bool(ts.extras["success"])
    # The UAV platoon's flight and sweep up to the detection, then the UGV platoon's drive and approach.
    facts, split = _critical_path(ts)
    assert int(facts["detector"]) == 0 and int(facts["finisher"]) == U
    # (Located during the step that ends once the UGV platoon, still driving to suspect 2, stands idle.)
    detection_s = float(facts["detection_s"])
    assert 0.0 < detection_s <= float(first.time)
    np.testing.assert_allclose(split["uav_flight"] + split["uav_sweep"], detection_s, rtol=1e-5)
    assert split["uav_flight"] > 0 and split["uav_sweep"] > 0 and split["ugv_search"] > 0


def test_time_out_fails_at_t_max(world):
    scen = make_scenario(world["city"], CONFIG, suspects=[int(world["far"][0])], goal=0, t_max=20.0)
    state, ts, _ = _run(world, scen)
    assert bool(ts.last()) and not bool(ts.extras["success"]) and float(ts.reward) == -1.0
    assert float(state.time) == pytest.approx(20.0)
    facts, _ = _critical_path(ts)
    assert int(facts["failure_cause"]) == TIME_LIMIT and int(facts["detector"]) == -1


def _route_through_bomb(world):
    """A suspect whose aggressive route from the depot has an interior node away from both ends."""
    next_hop = np.asarray(jax.jit(floyd_warshall)(world["city"].edge_len)[1])
    xy, depot = world["xy"], world["depot"]
    for b in world["far"]:
        route = path_nodes(next_hop, depot, int(world["ent"][b]))
        for n in route[2:-2]:
            ends = np.linalg.norm(xy[[depot, route[-1]]] - xy[n], axis=-1)
            if (ends > 60).all():
                return int(b), n
    raise AssertionError("no suitable route on this map")


def test_bomb_destroys_ugvs_on_the_aggressive_route(world):
    bld, node = _route_through_bomb(world)
    scen = make_scenario(
        world["city"], CONFIG, suspects=[bld], goal=0, uav_robots=(), ugv_robots=(5,),
        adversaries=[("bomb", [node], 30.0, 0.0)],
    )
    state, ts, _ = _run(world, scen, [AGGRESSIVE * B + 0])
    assert int(state.platoons.robots[U]) == 0 and int(state.platoons.status[U]) == DEAD
    assert bool(ts.last()) and float(ts.reward) == -1.0 and float(ts.extras["survival"]) == 0.0
    facts, split = _critical_path(ts)
    assert int(facts["failure_cause"]) == UGVS_LOST_BOMB and int(facts["lost_to"][U]) == LOST_TO_BOMB
    assert int(facts["finisher"]) == U and split["ugv_drive"] > 0 and split["ugv_search"] == 0.0
    # The normal and cautious classes route around it (or cannot reach the building at all).
    _, ts0 = world["reset"](jax.random.key(0), world["env"].default_params(), scen)
    normal_ok = bool(ts0.observation.action_mask[B])
    if normal_ok:
        state, ts, _ = _run(world, scen, [B + 0])
        assert bool(ts.extras["success"]) and int(state.platoons.robots[U]) == 5


def test_the_observation_flags_an_aggressive_route_that_passes_a_bomb(world):
    bld, node = _route_through_bomb(world)

    def flag(kind):
        scen = make_scenario(
            world["city"], CONFIG, suspects=[bld], goal=0, uav_robots=(), ugv_robots=(5,),
            adversaries=[(kind, [node], 30.0, 0.0)],
        )
        _, ts = world["reset"](jax.random.key(0), world["env"].default_params(), scen)
        return np.asarray(ts.observation.bomb_route)

    # The route the previous test's UGV platoon dies on is flagged; a smoke cloud there is not a bomb.
    np.testing.assert_array_equal(flag("bomb"), [1.0] + [0.0] * (B - 1))
    np.testing.assert_array_equal(flag("smoke"), np.zeros(B))


def test_dynamic_adversary_is_engaged_and_neutralised_by_ugvs(world):
    big = int(world["big"][0])
    other = int(next(b for b in world["far"] if b != big))
    entrance = int(world["ent"][big])
    scen = make_scenario(
        world["city"], CONFIG, suspects=[big, other], goal=1, uav_robots=(), ugv_robots=(6,),
        adversaries=[("dynamic", [entrance], 60.0, 0.0)],
    )
    state, ts, history = _run(world, scen, [AGGRESSIVE * B + 0])
    gone = next((s for s in history if not bool(s.adversaries.alive[0])), None)
    assert gone is not None, "the adversary was never neutralised"
    assert float(gone.adversaries.health[0]) == 0.0
    assert float(gone.platoons.health[U]) < 1.0  # both sides lose health


def test_a_ugv_platoon_shot_at_its_goal_fails_the_mission_to_a_patrol(world):
    """One UGV robot searching a large building among three patrols: their fire (or a hit) destroys it
    long before three adversaries could be worn down by one robot."""
    big = int(world["big"][0])
    entrance = int(world["ent"][big])
    gunners = [("dynamic", [entrance], 60.0, 0.0)] * 3
    scen = make_scenario(world["city"], CONFIG, suspects=[big], goal=0, uav_robots=(), ugv_robots=(1,),
                         adversaries=gunners)
    state, ts, _ = _run(world, scen, [AGGRESSIVE * B + 0])
    assert bool(ts.last()) and int(state.platoons.status[U]) == DEAD
    facts, split = _critical_path(ts)
    assert int(facts["failure_cause"]) == UGVS_LOST_PATROL and int(facts["lost_to"][U]) == LOST_TO_PATROL
    assert split["ugv_search"] > 0


def test_smoke_slows_uavs_and_hides_them_from_dynamic_adversaries(world):
    city, depot = world["city"], world["depot"]
    hot = dataclasses.replace(CONFIG, hit_prob=0.5)
    tick = jax.jit(functools.partial(dynamics.tick, hot, city))
    target = int(world["far"][0])

    def ticks(adversaries, n):
        scen = make_scenario(
            city, hot, suspects=[target], goal=0, uav_robots=(4, 4), ugv_robots=(4,), adversaries=adversaries
        )
        state, _ = world["reset"](jax.random.key(0), world["env"].default_params(), scen)
        # Platoon 0 flies off; platoon 1 hovers at the depot (ordered to search the depot's building).
        state = state.replace(platoons=dynamics.give_order(hot, scen, state.platoons, 0, AGGRESSIVE * B))
        first = tick(state, jax.random.key(1))
        for i in range(n):
            state = tick(state, jax.random.key(i))
        return first, state

    smoke = ("smoke", [depot], 80.0, 0.0)
    gunner = ("dynamic", [depot], 400.0, 0.0)
    clear, _ = ticks([], 0)
    slowed, _ = ticks([smoke], 0)
    cruise = float(world["env"].default_params().talents[1])
    edge = np.asarray(city.edge_len)
    for state, factor in ((clear, 1.0), (slowed, CONFIG.smoke_slowdown)):
        node = int(state.platoons.node[0])
        moved = float(state.platoons.along[0]) + (0.0 if node == depot else float(edge[depot, node]))
        np.testing.assert_allclose(moved / float(state.time), cruise * factor, rtol=1e-4)
    # Idle UAV platoon 1 sits in the smoke at the depot for a minute under fire: never hit,
    # while without smoke it is.
    _, hidden = ticks([smoke, gunner], 30)
    _, exposed = ticks([gunner], 30)
    assert int(hidden.platoons.robots[1]) == 4
    assert int(exposed.platoons.robots[1]) < 4
    assert int(exposed.platoons.status[1]) in (IDLE, SEARCHING, DEAD)


def test_a_facade_sweep_spends_range_at_the_sweep_power_of_the_quadcopter_model(world):
    """A UAV platoon sweeps a non-goal suspect to the end: its range falls by the route flown plus
    ``cruise * P(v_sweep) / P(cruise) * t_sweep``, the sweep taking ``floors * perimeter`` floor-metres
    at ``robots * sweep_speed * min(band / floor_height, floors)`` per second, all by hand."""
    city, far = world["city"], world["far"]
    target = int(far[0])
    scen = make_scenario(city, CONFIG, suspects=[target, int(far[1])], goal=1, uav_robots=(3,), ugv_robots=(2,))
    search, cruise, flight_range = 0.3, 20.0, 9_000.0
    params = world["env"].make_params([search, cruise, flight_range])
    state, ts = world["reset"](jax.random.key(0), params, scen)
    state, ts = world["step"](state, jnp.int32(AGGRESSIVE * B + 0))  # the UAV platoon to suspect 0
    for _ in range(20):  # UGV orders until the UAV platoon has swept suspect 0 and stands idle
        if bool(ts.last()) or (int(state.platoons.status[0]) == IDLE and float(state.search.outdoor[0]) == 1.0):
            break
        state, ts = world["step"](state, jnp.int32(int(jnp.argmax(ts.observation.action_mask))))
    assert float(state.search.outdoor[0]) == 1.0 and int(state.platoons.status[0]) == IDLE

    floors, perimeter = float(city.bld_floors[target]), float(city.bld_perimeter[target])
    low, high = CONFIG.sweep_band
    per_uav = CONFIG.sweep_speed * min((low + search * (high - low)) / CONFIG.floor_height, floors)
    sweep_s = floors * perimeter / (3 * per_uav)
    c0, c_s, c_v, c_r = CONFIG.sweep_power_coef
    burn = cruise * (c0 + c_s * search + c_v * cruise + c_r * flight_range / 1000.0)
    flown = float(scen.route_dist[AGGRESSIVE, int(scen.depot), 0])
    expected = flight_range - flown - burn * sweep_s
    assert 0.0 < burn * sweep_s < flight_range / 2  # the sweep's spend is a real share of the range
    np.testing.assert_allclose(float(state.platoons.range[0]), expected, rtol=1e-4)
