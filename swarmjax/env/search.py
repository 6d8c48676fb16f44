"""Search progress at the suspect buildings and the exact Bayesian belief over where the victim is.

Outdoor (UAV) progress grows at ``sum_platoons n_robots * V_psi / (floors * perimeter)`` per second
(``V_psi``: :func:`sweep_rate`),
indoor (UGV) progress at ``sum n_robots * v_in / (floors * area)``. The victim, in slot ``goal``,
is seen from outside when the goal's outdoor progress reaches ``u_out`` and reached from inside
when its indoor progress reaches ``u_in`` (``u_out, u_in ~ U(0, 1)``, drawn at reset). Once seen,
the indoor sweep of the goal stops and the UGVs there approach the victim directly, which takes
``approach_effort`` robot-seconds; rescue is the end of either.

Because the thresholds are uniform, ``P(not yet found | victim in i) = (1 - out_i)(1 - in_i)``, so the
posterior keeps that weight per active slot and is renormalised (exact Bayes); detection makes it
one-hot on the goal.
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from swarmjax.config import EnvConfig
from swarmjax.env.types import SEARCHING, TALENT_CRUISE, TALENT_RANGE, TALENT_SEARCH, Platoons, Search
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.types import Scenario


def belief(scenario: Scenario, outdoor: jnp.ndarray, indoor: jnp.ndarray, detected: jnp.ndarray) -> jnp.ndarray:
    """``f32[B]`` posterior over suspect slots given the progress so far (see the module doc)."""
    weight = jnp.where(scenario.bld_mask, (1.0 - outdoor) * (1.0 - indoor), 0.0)
    total = jnp.sum(weight)
    # The goal keeps a positive weight until it is detected, so ``total > 0`` whenever it matters;
    # the guard only keeps the division finite.
    posterior = weight / jnp.where(total > 0, total, 1.0)
    onehot = (jnp.arange(weight.shape[0]) == scenario.goal).astype(weight.dtype)
    return jnp.where(detected, onehot, posterior)


def initial_search(scenario: Scenario, u_out: jnp.ndarray, u_in: jnp.ndarray) -> Search:
    """Nothing searched yet: uniform belief ``1 / N_l`` over the active suspects."""
    zeros = jnp.zeros(scenario.bld_mask.shape, jnp.float32)
    detected = jnp.array(False)
    return Search(
        outdoor=zeros,
        indoor=zeros,
        approach=jnp.array(0.0, jnp.float32),
        u_out=u_out,
        u_in=u_in,
        belief=belief(scenario, zeros, zeros, detected),
        detected=detected,
        rescued=jnp.array(False),
    )


def _time_to(threshold, progress, rate):
    """Seconds until ``progress`` growing at ``rate`` reaches ``threshold`` (``inf`` if it never does)."""
    return jnp.where((rate > 0) & (progress < threshold), (threshold - progress) / jnp.maximum(rate, 1e-30), jnp.inf)


@struct.dataclass
class SearchRates:
    """Progress rates (per second) and the thresholds that end the current search phase.

    Attributes:
        outdoor, indoor: ``f32[B]`` rates.
        approach: ``f32[]`` rate of the victim approach.
        out_target, in_target: ``f32[B]`` the next outdoor/indoor threshold (``u`` at an
            undetected goal, else 1).
    """

    outdoor: jnp.ndarray
    indoor: jnp.ndarray
    approach: jnp.ndarray
    out_target: jnp.ndarray
    in_target: jnp.ndarray


def sweep_rate(config: EnvConfig, talents: jnp.ndarray, floors: jnp.ndarray) -> jnp.ndarray:
    """Floor-metres of facade one UAV sweeps per second: it flies the perimeter at
    ``config.sweep_speed``, one band of floors per pass, and the band's height grows linearly with
    the search-speed talent (the sensor payload, paper 5.A); a band taller than the building covers
    it in one pass."""
    low, high = config.sweep_band
    band_floors = (low + talents[TALENT_SEARCH] * (high - low)) / config.floor_height
    return config.sweep_speed * jnp.minimum(band_floors, floors)


def sweep_burn(config: EnvConfig, talents: jnp.ndarray) -> jnp.ndarray:
    """Range (metres of cruise flight) a sweeping UAV spends per second: the cruise speed times the
    sweep power over the cruise power (``config.sweep_power_coef``, fitted on f_M's Pareto designs)."""
    c0, c_search, c_cruise, c_range = config.sweep_power_coef
    ratio = (
        c0
        + c_search * talents[TALENT_SEARCH]
        + c_cruise * talents[TALENT_CRUISE]
        + c_range * talents[TALENT_RANGE] / 1000.0
    )
    return talents[TALENT_CRUISE] * jnp.maximum(ratio, 0.0)


def search_rates(
    config: EnvConfig, city: CityMap, scenario: Scenario, talents: jnp.ndarray, platoons: Platoons, search: Search
) -> SearchRates:
    """The rates given which platoons are searching where (every robot of a platoon sweeps)."""
    n_b = scenario.bld.shape[0]
    is_uav = jnp.arange(platoons.status.shape[0]) < config.n_uav
    at = (platoons.status == SEARCHING)[:, None] & (platoons.goal[:, None] == jnp.arange(n_b))  # [P, B]
    robots = jnp.where(at, platoons.robots[:, None], 0).astype(jnp.float32)
    uav_robots = jnp.sum(jnp.where(is_uav[:, None], robots, 0.0), axis=0)
    ugv_robots = jnp.sum(jnp.where(is_uav[:, None], 0.0, robots), axis=0)
    floors = city.bld_floors[scenario.bld]
    is_goal = jnp.arange(n_b) == scenario.goal
    hidden = is_goal & ~search.detected
    return SearchRates(
        outdoor=uav_robots * sweep_rate(config, talents, floors) / (floors * city.bld_perimeter[scenario.bld]),
        indoor=jnp.where(
            is_goal & search.detected, 0.0, ugv_robots * config.v_in / (floors * city.bld_area[scenario.bld])
        ),
        approach=jnp.where(search.detected, ugv_robots[scenario.goal] / config.approach_effort, 0.0),
        out_target=jnp.where(hidden, search.u_out, 1.0),
        in_target=jnp.where(hidden, search.u_in, 1.0),
    )


def time_to_event(rates: SearchRates, search: Search) -> jnp.ndarray:
    """``f32[]`` seconds until some search threshold is reached (``inf`` if nothing is being searched)."""
    t_out = _time_to(rates.out_target, search.outdoor, rates.outdoor)
    t_in = _time_to(rates.in_target, search.indoor, rates.indoor)
    t_app = _time_to(1.0, search.approach, rates.approach)
    return jnp.minimum(jnp.minimum(jnp.min(t_out), jnp.min(t_in)), t_app)


def advance(rates: SearchRates, scenario: Scenario, search: Search, dt: jnp.ndarray) -> Search:
    """Progress after ``dt`` seconds, then detection, rescue and the belief update.

    ``dt`` never exceeds the time to the next threshold, so a threshold due within ``dt`` is due
    exactly now: it is set exactly rather than by ``progress + rate * dt``, so float rounding
    can never make an event miss its threshold.
    """

    def grow(progress, rate, target):
        due = _time_to(target, progress, rate) <= dt
        return jnp.where(due, target, jnp.minimum(progress + rate * dt, target))

    outdoor = grow(search.outdoor, rates.outdoor, rates.out_target)
    indoor = grow(search.indoor, rates.indoor, rates.in_target)
    approach = grow(search.approach, rates.approach, 1.0)
    seen = search.detected | (outdoor[scenario.goal] >= search.u_out)
    reached = (indoor[scenario.goal] >= search.u_in) | (approach >= 1.0)
    detected = seen | reached
    return search.replace(
        outdoor=outdoor,
        indoor=indoor,
        approach=approach,
        detected=detected,
        rescued=search.rescued | reached,
        belief=belief(scenario, outdoor, indoor, detected),
    )
