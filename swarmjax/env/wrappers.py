"""Wrappers for training loops: auto-reset (Jumanji semantics) and running episode statistics.

A plain ``vmap`` of a conditional reset runs the reset for every environment at every step (a
select keeps it where the episode ended). Under ``vmap`` of :data:`COMPACT_RESET_MIN_BATCH` or
more environments the auto-reset instead resets only the environments whose episode ended,
gathered a few at a time into a narrower batch and scattered back (a ``custom_vmap`` rule,
:func:`_reset_ended`), so a step in which no episode ends resets nothing; each environment gets
exactly the reset it gets alone. A reset is still a scenario draw:
cheap with a :class:`~swarmjax.scenario.generator.BankGenerator` (a gather), a Floyd-Warshall with
a :class:`~swarmjax.scenario.generator.ScenarioSampler`; for training on fresh scenarios, draw a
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
        state, observation = _reset_ended(self.env, ts.last(), sub, params, state.replace(key=key), ts.observation)
        return state, ts.replace(observation=observation)


#: Batches smaller than this reset every environment and select (the plain ``vmap``): the compact
#: reset's gathers, scatters and loop made the training chunk's program compile about a third
#: slower, while its saving was measured only on the larger batches of ``swarmjax bench env``.
COMPACT_RESET_MIN_BATCH = 256


def reset_width(batch: int) -> int:
    """Environments reset together by the batched auto-reset (:func:`_reset_ended`): episodes end
    in about one decision in twenty, so a sixteenth of the batch is most steps' endings at once."""
    return max(8, batch // 16)


def _reset_ended(env: SwarmEnv, ended, key, params: EnvParams, state: State, observation):
    """``(state, observation)``, replaced by ``env.reset(key, params)``'s where ``ended``."""

    def reset_and_select(ended, key, params, state, observation):
        fresh, fresh_ts = env.reset(key, params)
        return _select(ended, fresh, state), _select(ended, fresh_ts.observation, observation)

    reset_where = jax.custom_batching.custom_vmap(reset_and_select)

    @reset_where.def_vmap
    def reset_batch(batch, in_batched, ended, key, params, state, observation):
        args = jax.tree.map(
            lambda x, b: x if b else jnp.broadcast_to(x, (batch, *jnp.shape(x))),
            (ended, key, params, state, observation), tuple(in_batched),
        )
        ended, key, params, state, observation = args
        if batch < COMPACT_RESET_MIN_BATCH:
            out = jax.vmap(reset_and_select)(*args)
            return out, jax.tree.map(lambda _: True, out)
        width = min(batch, reset_width(batch))

        def body(carry):
            state, observation, todo = carry
            # The next `width` environments still to reset; slots past the last one point at
            # index `batch`, whose writes are dropped (their reset is computed on a real lane).
            idx = jnp.nonzero(todo, size=width, fill_value=batch)[0]
            lane = jnp.minimum(idx, batch - 1)
            fresh, fresh_ts = jax.vmap(env.reset)(key[lane], jax.tree.map(lambda x: x[lane], params))
            put = lambda old, new: old.at[idx].set(new, mode="drop")  # noqa: E731
            return (
                jax.tree.map(put, state, fresh),
                jax.tree.map(put, observation, fresh_ts.observation),
                todo.at[idx].set(False, mode="drop"),
            )

        state, observation, _ = jax.lax.while_loop(lambda c: jnp.any(c[2]), body, (state, observation, ended))
        out = (state, observation)
        return out, jax.tree.map(lambda _: True, out)

    return reset_where(ended, key, params, state, observation)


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
