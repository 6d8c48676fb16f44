"""The SWARM-CAE search-and-rescue mission as a pure-JAX semi-MDP (Jumanji / gymnax style).

>>> env = SwarmEnv(city)                       # a ScenarioSampler by default
>>> state, ts = jax.jit(env.reset)(key, env.default_params())
>>> state, ts = jax.jit(env.step)(state, action)   # action = c * B + b

A decision gives the *acting platoon* (an idle functional platoon with something to do) a
destination suspect and a path class, then simulates event to event until some platoon needs an
order or the mission is over. Everything is a pure function of its inputs, so ``reset`` and
``step`` are ``jit``-able and ``vmap``-able over keys, parameters and states. The talents enter only
through ``EnvParams`` at reset and stay in the state for the episode.

Reward (paper Eq. 12) comes at the last step: ``tau + Lambda`` on success (``tau = 1 - t / T_max``,
``Lambda`` = robots alive / robots at start), ``-1`` on failure (time out, no functional UGV left,
or nobody busy with nothing left to order). ``TimeStep.extras`` always holds ``success``,
``survival``, ``time_s``, ``return``, ``ticks`` (simulation ticks this step) and the critical path
(:func:`swarmjax.env.timeline.episode_facts`: ``split_s``, ``detection_s``, ``detector``,
``finisher``, ``critical_platoon``, ``failure_cause``, ``lost_to``); they describe the finished
episode at the LAST step.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.env import adversaries, dynamics, search, timeline
from swarmjax.config import EnvConfig
from swarmjax.env.observe import observe
from swarmjax.env.types import (
    DEAD,
    FIRST,
    IDLE,
    LAST,
    MID,
    TALENT_NAMES,
    TALENT_RANGE,
    ArraySpec,
    DiscreteSpec,
    EnvParams,
    Observation,
    Platoons,
    State,
    TimeStep,
)
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.generator import ScenarioSampler
from swarmjax.scenario.types import Scenario


class SwarmEnv:
    """The mission simulator on one map.

    Args:
        city: the street map (:class:`~swarmjax.maps.citymap.CityMap`).
        config: static slot counts and physics (:class:`~swarmjax.config.EnvConfig`).
        generator: ``generator(key) -> Scenario`` (routes attached), e.g. a
            :class:`~swarmjax.scenario.generator.BankGenerator` or the default
            :class:`~swarmjax.scenario.generator.ScenarioSampler`.
    """

    def __init__(
        self, city: CityMap, config: EnvConfig = EnvConfig(), generator: Callable[[jax.Array], Scenario] | None = None
    ):
        if city.n_buildings < 1:
            raise SwarmjaxError("the map has no buildings, so no suspects can be placed")
        self.city, self.config = city, config
        self.generator = generator if generator is not None else ScenarioSampler(city, config)

    @property
    def num_actions(self) -> int:
        """``3 * B``: index ``c * B + b`` sends the acting platoon to suspect ``b`` by path class ``c``."""
        return self.config.num_actions

    def default_params(self) -> EnvParams:
        """Mid-range talents (the middle of ``config.talent_low .. talent_high``)."""
        lo, hi = jnp.asarray(self.config.talent_low), jnp.asarray(self.config.talent_high)
        return EnvParams(talents=((lo + hi) / 2).astype(jnp.float32))

    def make_params(self, talents) -> EnvParams:
        """``EnvParams`` from host talents ``[search, cruise m/s, range m]``, checked.

        Raises:
            SwarmjaxError: for non-finite talents, a search speed outside [0, 1], or a
                non-positive cruise speed or range.
        """
        t = np.asarray(talents, np.float64)
        if t.shape != (3,) or not np.isfinite(t).all():
            raise SwarmjaxError(f"talents must be 3 finite numbers ({', '.join(TALENT_NAMES)}), got {talents!r}")
        if not (0.0 <= t[0] <= 1.0) or t[1] <= 0 or t[2] <= 0:
            raise SwarmjaxError(f"talents {t.tolist()}: search speed must lie in [0, 1], cruise speed and range be > 0")
        return EnvParams(talents=jnp.asarray(t, jnp.float32))

    # ------------------------------------------------------------------ reset and step

    def reset(self, key: jax.Array, params: EnvParams) -> tuple[State, TimeStep]:
        """Start an episode with a scenario from the generator; returns the FIRST time step."""
        k_scenario, k_episode = jax.random.split(key)
        return self.reset_to(k_episode, params, self.generator(k_scenario))

    def reset_to(self, key: jax.Array, params: EnvParams, scenario: Scenario) -> tuple[State, TimeStep]:
        """Start an episode of a given ``scenario`` (routes attached); the victim's thresholds come from ``key``."""
        cfg = self.config
        k_victim, k_state = jax.random.split(key)
        u_out, u_in = jax.random.uniform(k_victim, (2,), minval=1e-3, maxval=1.0)
        talents = jnp.asarray(params.talents, jnp.float32)
        uav = dynamics.is_uav(cfg)
        range_start = jnp.where(uav, talents[TALENT_RANGE], cfg.ugv_range).astype(jnp.float32)
        depot = jnp.full((cfg.n_platoons,), scenario.depot, jnp.int32)
        platoons = Platoons(
            node=depot,
            nxt=depot,
            along=jnp.zeros(cfg.n_platoons, jnp.float32),
            status=jnp.where(scenario.robots > 0, IDLE, DEAD).astype(jnp.int32),
            goal=jnp.full((cfg.n_platoons,), -1, jnp.int32),
            path=jnp.zeros(cfg.n_platoons, jnp.int32),
            robots=scenario.robots.astype(jnp.int32),
            range=range_start,
            health=jnp.ones(cfg.n_platoons, jnp.float32),
        )
        state = State(
            scenario=scenario,
            talents=talents,
            platoons=platoons,
            search=search.initial_search(scenario, u_out, u_in),
            adversaries=adversaries.initial_adversaries(scenario),
            timeline=timeline.initial_timeline(cfg),
            robots_start=jnp.sum(scenario.robots).astype(jnp.int32),
            range_start=range_start,
            time=jnp.array(0.0, jnp.float32),
            acting=jnp.array(0, jnp.int32),
            done=jnp.array(False),
            steps=jnp.array(0, jnp.int32),
            key=k_state,
        )
        state, masks, ticks = dynamics.first_decision(cfg, state)
        return state, self._timestep(state, masks, ticks, FIRST, jnp.array(0.0, jnp.float32))

    def step(self, state: State, action: jnp.ndarray) -> tuple[State, TimeStep]:
        """Order the acting platoon, then simulate until the next decision; a finished state stays put.

        An action outside the mask is replaced by the first valid one, so the simulator never
        executes an impossible order (policies should sample from the mask anyway).
        """
        cfg = self.config
        masks = dynamics.action_masks(cfg, state.scenario, state.platoons, state.search)
        valid = masks[state.acting].reshape(-1)
        action = jnp.asarray(action, jnp.int32)
        action = jnp.where(valid[jnp.clip(action, 0, cfg.num_actions - 1)], action, jnp.argmax(valid))
        ordered = dynamics.give_order(cfg, state.scenario, state.platoons, state.acting, action)
        can_order = ~state.done & jnp.any(valid)
        platoons = jax.tree.map(lambda new, old: jnp.where(can_order, new, old), ordered, state.platoons)
        was_done = state.done
        state = state.replace(platoons=platoons, steps=state.steps + (~was_done).astype(jnp.int32))
        state, masks, ticks = dynamics.run_until_decision(cfg, self.city, state)
        reward = jnp.where(state.done & ~was_done, self.final_reward(state), 0.0)
        return state, self._timestep(state, masks, ticks, jnp.where(state.done, LAST, MID), reward)

    # ------------------------------------------------------------------ outcomes

    @staticmethod
    def survival(state: State) -> jnp.ndarray:
        """``f32[]`` robots alive / robots at the start (``Lambda`` of Eq. 12)."""
        return jnp.sum(state.platoons.robots) / jnp.maximum(state.robots_start, 1)

    def final_reward(self, state: State) -> jnp.ndarray:
        """``f32[]`` paper Eq. 12 for a finished episode: ``tau + Lambda`` if rescued, else ``-1``."""
        tau = 1.0 - state.time / state.scenario.t_max
        return jnp.where(state.search.rescued, tau + self.survival(state), -1.0).astype(jnp.float32)

    def _timestep(self, state: State, masks, ticks, step_type, reward) -> TimeStep:
        extras = {
            "success": state.search.rescued & state.done,
            "survival": self.survival(state).astype(jnp.float32),
            "time_s": state.time,
            "return": jnp.where(state.done, self.final_reward(state), 0.0),
            "ticks": ticks,
            **timeline.episode_facts(self.config, state),
        }
        return TimeStep(
            step_type=jnp.asarray(step_type, jnp.int32),
            reward=reward.astype(jnp.float32),
            discount=jnp.where(state.done, 0.0, 1.0).astype(jnp.float32),
            observation=observe(self.config, self.city, state, masks),
            extras=extras,
        )

    # ------------------------------------------------------------------ specs

    def observation_spec(self) -> Observation:
        """An :class:`Observation` of :class:`ArraySpec` (shapes and dtypes per environment)."""
        u, g, b, a = self.config.n_uav, self.config.n_ugv, self.config.n_bld, self.config.n_adv
        f, m = jnp.float32, jnp.bool_
        spec = lambda name, shape, dtype=f: ArraySpec(shape=shape, dtype=dtype, name=name)  # noqa: E731
        return Observation(
            mission=spec("mission", (3,)),
            uav=spec("uav", (u, 5)),
            uav_adj=spec("uav_adj", (u, u)),
            uav_mask=spec("uav_mask", (u,), m),
            ugv=spec("ugv", (g, 6)),
            ugv_adj=spec("ugv_adj", (g, g)),
            ugv_mask=spec("ugv_mask", (g,), m),
            buildings=spec("buildings", (b, 5)),
            bld_adj=spec("bld_adj", (b, b)),
            bld_mask=spec("bld_mask", (b,), m),
            adversaries=spec("adversaries", (a, 3)),
            adv_adj=spec("adv_adj", (a, a)),
            adv_mask=spec("adv_mask", (a,), m),
            acting=spec("acting", (4,)),
            talents=spec("talents", (3,)),
            action_mask=spec("action_mask", (3 * b,), m),
            bomb_route=spec("bomb_route", (b,)),
        )

    def action_spec(self) -> DiscreteSpec:
        return DiscreteSpec(num_values=self.num_actions)
