"""Gymnasium adapters: one :class:`SwarmEnv` behind ``gymnasium.Env``, and a batch of them behind
``gymnasium.vector.VectorEnv`` backed by the ``vmap``-ped simulator (for SB3 and friends).

``import swarmjax`` registers them as ``swarmjax/SwarmCAE-v0``::

    import gymnasium as gym, swarmjax
    env = gym.make("swarmjax/SwarmCAE-v0")                         # the default map, training bank
    envs = gym.make_vec("swarmjax/SwarmCAE-v0", num_envs=64, vectorization_mode="vector_entry_point")

Observations are a ``Dict`` of the :class:`~swarmjax.env.types.Observation` fields (float32
``Box`` es; masks as ``MultiBinary``); the action is ``Discrete(3 * B)``. ``action_masks()``
returns the valid actions (the sb3-contrib ``MaskablePPO`` convention); an invalid action is
replaced by the first valid one, as in :meth:`SwarmEnv.step`. Each call of the single env crosses
from Python to a jitted step and back, which makes it the sequential baseline of
``swarmjax bench env``; the vector env crosses once per batch. Stable-Baselines3 takes the single
env as it is and the vector env through :class:`swarmjax.env.sb3.SwarmSB3VecEnv`.

Seeding follows Gymnasium: ``reset(seed=s)`` makes the episodes reproducible, ``seed=None`` on
the first reset draws fresh entropy, and sub-environment ``i`` of a vector env reset with seed
``s`` plays what a single env reset with seed ``s + i`` plays.
"""

from __future__ import annotations

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from swarmjax.config import EnvConfig
from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import EnvParams
from swarmjax.maps.citymap import CityMap

#: Float features are normalised to about [-1, 1] (talents outside their bounds may exceed it).
_BOUND = 10.0


def _simulator(city, config: EnvConfig, generator, params) -> tuple[SwarmEnv, EnvParams]:
    """The simulator behind an adapter: ``city`` (a map, its name or path, ``None`` for the default)
    with ``generator``, by default the map's training bank."""
    if generator is None:
        from swarmjax.env.make import make

        env, default = make(city, "train", config=config)
    else:
        if not isinstance(city, CityMap):
            from swarmjax.maps import open_map

            city = open_map(city)[0]
        env = SwarmEnv(city, config, generator)
        default = env.default_params()
    return env, default if params is None else params


def _observation_space(env: SwarmEnv) -> spaces.Dict:
    spec = env.observation_spec()
    return spaces.Dict(
        {
            s.name: spaces.MultiBinary(s.shape)
            if np.dtype(s.dtype) == np.bool_
            else spaces.Box(-_BOUND, _BOUND, s.shape, np.float32)
            for s in jax.tree.leaves(spec, is_leaf=lambda x: hasattr(x, "name"))
        }
    )


def _convert(obs) -> dict:
    """An :class:`Observation` (any batch axes) as the ``Dict`` space's numpy arrays."""
    obs = jax.device_get(obs)
    return {
        k: (np.asarray(v, np.int8) if v.dtype == np.bool_ else np.asarray(v, np.float32)) for k, v in vars(obs).items()
    }


def _key(rng: np.random.Generator) -> jax.Array:
    """A JAX key drawn from a Gymnasium-seeded generator."""
    return jax.random.key(int(rng.integers(2**63)))


class SwarmGymEnv(gym.Env):
    """``gymnasium.Env`` over a :class:`SwarmEnv`.

    Args:
        city: the map, its name or path; default the default map.
        config: simulator configuration.
        generator: scenario generator (see :class:`SwarmEnv`); default the map's training bank.
        params: fixed talents; default ``env.default_params()``.
    """

    metadata = {"render_modes": []}

    def __init__(self, city: CityMap | str | None = None, config: EnvConfig = EnvConfig(), generator=None, params=None):
        self.env, self.params = _simulator(city, config, generator, params)
        self._reset, self._step = jax.jit(self.env.reset), jax.jit(self.env.step)
        self._key: jax.Array | None = None
        self._state = None
        self._mask = None
        self.observation_space = _observation_space(self.env)
        self.action_space = spaces.Discrete(self.env.num_actions)

    def _observe(self, ts) -> dict:
        obs = _convert(ts.observation)
        self._mask = obs["action_mask"]
        return obs

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        if seed is not None or self._key is None:
            self._key = _key(self.np_random)
        self._key, sub = jax.random.split(self._key)
        self._state, ts = self._reset(sub, self.params)
        return self._observe(ts), {}

    def step(self, action):
        self._state, ts = self._step(self._state, np.int32(action))
        obs = self._observe(ts)
        terminated = bool(ts.last())
        extras = jax.device_get(ts.extras) if terminated else {}
        info = {k: np.asarray(v).item() if np.ndim(v) == 0 else np.asarray(v) for k, v in extras.items()}
        return obs, float(ts.reward), terminated, False, info

    def action_masks(self) -> np.ndarray:
        """``bool[3 * B]`` valid actions of the current decision."""
        return self._mask.astype(bool)


class SwarmVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` environments stepped as one ``vmap``-ped, jitted batch.

    Sub-environments reset themselves when their episode ends, in one of Gymnasium's two autoreset
    modes. ``NEXT_STEP`` (the default): on the step after; that step ignores its action and
    returns the new episode's first observation, reward 0, not terminated, and a finished
    episode's ``success``, ``survival``, ``time_s`` and ``return`` are in ``infos`` with
    Gymnasium's ``_name`` masks. ``SAME_STEP`` (what Stable-Baselines3 expects, see
    :mod:`swarmjax.env.sb3`): on the step that ends the episode, which returns the new episode's
    first observation, and puts the last one in ``infos["final_obs"]`` and the outcome in
    ``infos["final_info"]``, as Gymnasium's ``SyncVectorEnv`` does.

    Args:
        num_envs: environments in the batch.
        city, config, generator, params: as :class:`SwarmGymEnv`.
        autoreset_mode: ``NEXT_STEP`` or ``SAME_STEP`` (a ``gymnasium.vector.AutoresetMode`` or
            its value).
    """

    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        city: CityMap | str | None = None,
        config: EnvConfig = EnvConfig(),
        generator=None,
        params=None,
        autoreset_mode: gym.vector.AutoresetMode | str = gym.vector.AutoresetMode.NEXT_STEP,
    ):
        from swarmjax.errors import SwarmjaxError

        if num_envs < 1:
            raise SwarmjaxError(f"a vector env needs at least one environment, got {num_envs}")
        modes = (gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP)
        if autoreset_mode not in (*modes, *(m.value for m in modes)):
            raise SwarmjaxError(f"autoreset_mode must be NextStep or SameStep, got {autoreset_mode!r}")
        self.autoreset_mode = gym.vector.AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        same_step = self.autoreset_mode is gym.vector.AutoresetMode.SAME_STEP
        self.env, self.params = _simulator(city, config, generator, params)
        self.num_envs = num_envs
        self.single_observation_space = _observation_space(self.env)
        self.single_action_space = spaces.Discrete(self.env.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        env, split = self.env, jax.vmap(jax.random.split)

        def reset(keys, params):
            keys, sub = jnp.moveaxis(split(keys), 1, 0)
            return keys, *jax.vmap(env.reset, in_axes=(0, None))(sub, params)

        def pick(where, a, b):
            """Per environment: ``a`` where ``where``, else ``b``."""
            return jax.tree.map(lambda x, y: jnp.where(where.reshape(-1, *[1] * (x.ndim - 1)), x, y), a, b)

        def step(keys, state, actions, autoreset, params):
            """The keys, states, time steps and observations after one step; an environment in
            ``autoreset`` (``NEXT_STEP``) or one whose episode this step ends (``SAME_STEP``)
            starts its next episode instead."""
            stepped, ts = jax.vmap(env.step)(state, actions)
            new_keys, fresh, fresh_ts = reset(keys, params)
            if same_step:  # the time step tells how the episode ended, the observation starts the next one
                ended = ts.last()
                first = pick(ended, fresh_ts.observation, ts.observation)
                return pick(ended, new_keys, keys), pick(ended, fresh, stepped), ts, first
            ts = pick(autoreset, fresh_ts, ts)
            return pick(autoreset, new_keys, keys), pick(autoreset, fresh, stepped), ts, ts.observation

        self._reset_all, self._step_all = jax.jit(reset), jax.jit(step)
        self._keys = None
        self._state = None
        self._mask = None
        self._autoreset = np.zeros(num_envs, bool)

    def reset(self, *, seed: int | list[int | None] | None = None, options=None):
        seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
        if seeds is None:
            seeds = [None] * self.num_envs
        if len(seeds) != self.num_envs:
            from swarmjax.errors import SwarmjaxError

            raise SwarmjaxError(f"reset got {len(seeds)} seeds for {self.num_envs} environments")
        if seed is not None or self._keys is None:
            self._keys = jnp.stack([_key(seeding.np_random(s)[0]) for s in seeds])
        self._keys, self._state, ts = self._reset_all(self._keys, self.params)
        self._autoreset[:] = False
        obs = _convert(ts.observation)
        self._mask = obs["action_mask"]
        return obs, {}

    def step(self, actions):
        autoreset = self._autoreset.copy()
        self._keys, self._state, ts, observation = self._step_all(
            self._keys, self._state, jnp.asarray(actions, jnp.int32), jnp.asarray(autoreset), self.params
        )
        obs = _convert(observation)
        self._mask = obs["action_mask"]
        terminated = np.asarray(ts.last()) & ~autoreset
        rewards = np.where(autoreset, 0.0, np.asarray(ts.reward, np.float64))
        infos = {}
        if terminated.any():
            extras = jax.device_get(ts.extras)
            outcome = {}
            for name in ("success", "survival", "time_s", "return"):
                outcome[name] = np.where(terminated, np.asarray(extras[name]), 0)
                outcome[f"_{name}"] = terminated
            if self.autoreset_mode is gym.vector.AutoresetMode.SAME_STEP:
                last = _convert(ts.observation)
                infos["final_obs"] = np.full(self.num_envs, None, object)
                for i in np.flatnonzero(terminated):
                    infos["final_obs"][i] = {k: v[i] for k, v in last.items()}
                infos.update(_final_obs=terminated, final_info=outcome, _final_info=terminated)
            else:
                infos = outcome
        if self.autoreset_mode is gym.vector.AutoresetMode.NEXT_STEP:
            self._autoreset = terminated
        return obs, rewards, terminated, np.zeros(self.num_envs, bool), infos

    def action_masks(self) -> np.ndarray:
        """``bool[num_envs, 3 * B]`` valid actions of each environment's current decision."""
        return self._mask.astype(bool)
