"""A Gymnasium adapter: one :class:`SwarmEnv` behind ``gymnasium.Env`` (for SB3 and friends).

Observations are a ``Dict`` of the :class:`~swarmjax.env.types.Observation` fields (float32
``Box`` es; masks as ``MultiBinary``); the action is ``Discrete(3 * B)``. ``action_masks()``
returns the valid actions (the sb3-contrib ``MaskablePPO`` convention); an invalid action is
replaced by the first valid one, as in :meth:`SwarmEnv.step`. Each call crosses from Python to
a jitted step and back, which makes this the sequential baseline of ``swarmjax bench env``.
"""

from __future__ import annotations

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from swarmjax.config import EnvConfig
from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import EnvParams
from swarmjax.maps.citymap import CityMap

#: Float features are normalised to about [-1, 1] (talents outside their bounds may exceed it).
_BOUND = 10.0


class SwarmGymEnv(gym.Env):
    """``gymnasium.Env`` over a :class:`SwarmEnv`.

    Args:
        city: the map; default the embedded one.
        config: simulator configuration.
        generator: scenario generator (see :class:`SwarmEnv`); default the training bank.
        params: fixed talents; default ``env.default_params()``.
    """

    metadata = {"render_modes": []}

    def __init__(self, city: CityMap | None = None, config: EnvConfig = EnvConfig(), generator=None, params=None):
        if city is None:
            from swarmjax.maps import default_map

            city, _ = default_map()
        if generator is None:
            from swarmjax.scenario.banks import scenario_bank

            generator = scenario_bank(city, config, "train").generator()
        self.env = SwarmEnv(city, config, generator)
        self.params: EnvParams = params if params is not None else self.env.default_params()
        self._reset, self._step = jax.jit(self.env.reset), jax.jit(self.env.step)
        self._key = jax.random.key(0)
        self._state = None
        self._mask = None
        spec = self.env.observation_spec()
        self.observation_space = spaces.Dict(
            {
                s.name: spaces.MultiBinary(s.shape)
                if np.dtype(s.dtype) == np.bool_
                else spaces.Box(-_BOUND, _BOUND, s.shape, np.float32)
                for s in jax.tree.leaves(spec, is_leaf=lambda x: hasattr(x, "name"))
            }
        )
        self.action_space = spaces.Discrete(self.env.num_actions)

    def _convert(self, ts) -> dict:
        obs = jax.device_get(ts.observation)
        self._mask = np.asarray(obs.action_mask)
        return {
            k: (np.asarray(v, np.int8) if v.dtype == np.bool_ else np.asarray(v, np.float32))
            for k, v in vars(obs).items()
        }

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.key(seed)
        self._key, sub = jax.random.split(self._key)
        self._state, ts = self._reset(sub, self.params)
        return self._convert(ts), {}

    def step(self, action):
        self._state, ts = self._step(self._state, np.int32(action))
        obs = self._convert(ts)
        terminated = bool(ts.last())
        info = {k: np.asarray(v).item() for k, v in jax.device_get(ts.extras).items()} if terminated else {}
        return obs, float(ts.reward), terminated, False, info

    def action_masks(self) -> np.ndarray:
        """``bool[3 * B]`` valid actions of the current decision."""
        return self._mask.astype(bool)
