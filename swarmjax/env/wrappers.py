"""Wrappers for training loops: auto-reset (Jumanji semantics) and running episode statistics.

Under ``vmap`` both branches of a reset run for every environment at every step, so the auto-reset
costs one ``reset`` per step: cheap with a :class:`~swarmjax.scenario.generator.BankGenerator`
(a gather), but a Floyd-Warshall per step with a
:class:`~swarmjax.scenario.generator.ScenarioSampler`. For training on fresh scenarios, draw a
large bank once (:func:`swarmjax.scenario.banks.sample_bank`) and wrap it in a ``BankGenerator``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import EnvParams, State, TimeStep


def _select(pred, on_true, on_false):
    return jax.tree.map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


class AutoResetWrapper:
    """Reset automatically when an episode ends, Jumanji style.

    On a LAST step the returned state is the first state of a new episode (a key split from the
    old state's, and ``reset_params`` or the finished episode's talents) and the time step carries
    the new episode's observation with the LAST step's ``step_type``, ``reward``, ``discount`` and
    ``extras`` (so episode metrics and bootstrapping stay correct).
    """

    def __init__(self, env: SwarmEnv):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key: jax.Array, params: EnvParams) -> tuple[State, TimeStep]:
        return self.env.reset(key, params)

    def step(self, state: State, action, reset_params: EnvParams | None = None) -> tuple[State, TimeStep]:
        state, ts = self.env.step(state, action)
        key, sub = jax.random.split(state.key)
        params = reset_params if reset_params is not None else EnvParams(talents=state.talents)
        fresh, fresh_ts = self.env.reset(sub, params)
        state = _select(ts.last(), fresh, state.replace(key=key))
        return state, ts.replace(observation=_select(ts.last(), fresh_ts.observation, ts.observation))


@struct.dataclass
class StatsState:
    """An env state plus running episode statistics (gymnax ``LogWrapper`` style).

    Attributes:
        env_state: the wrapped environment's state.
        episode_return, episode_length: ``f32[]``, ``i32[]`` of the running episode.
        returned_return, returned_length: the same for the last finished episode.
    """

    env_state: State
    episode_return: jnp.ndarray
    episode_length: jnp.ndarray
    returned_return: jnp.ndarray
    returned_length: jnp.ndarray


class EpisodeStatsWrapper:
    """Track returns and lengths; put the last finished episode's into ``extras``.

    Wrap an :class:`AutoResetWrapper` (``EpisodeStatsWrapper(AutoResetWrapper(env))``) so that
    finished episodes are replaced and counted.
    """

    def __init__(self, env):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key: jax.Array, params: EnvParams) -> tuple[StatsState, TimeStep]:
        state, ts = self.env.reset(key, params)
        zero_f, zero_i = jnp.array(0.0, jnp.float32), jnp.array(0, jnp.int32)
        return StatsState(state, zero_f, zero_i, zero_f, zero_i), self._extras(ts, zero_f, zero_i)

    def step(self, state: StatsState, action, *args, **kwargs) -> tuple[StatsState, TimeStep]:
        env_state, ts = self.env.step(state.env_state, action, *args, **kwargs)
        ret = state.episode_return + ts.reward
        length = state.episode_length + 1
        last = ts.last()
        new = StatsState(
            env_state=env_state,
            episode_return=jnp.where(last, 0.0, ret),
            episode_length=jnp.where(last, 0, length),
            returned_return=jnp.where(last, ret, state.returned_return),
            returned_length=jnp.where(last, length, state.returned_length),
        )
        return new, self._extras(ts, new.returned_return, new.returned_length)

    @staticmethod
    def _extras(ts: TimeStep, ret, length) -> TimeStep:
        return ts.replace(extras={**ts.extras, "returned_episode_return": ret, "returned_episode_length": length})
