"""Stable-Baselines3's ``VecEnv`` over :class:`~swarmjax.env.gym.SwarmVectorEnv`, the ``vmap``-ped batch.

SB3's algorithms take a single ``gymnasium.Env`` (:class:`~swarmjax.env.gym.SwarmGymEnv` works as
it is) or one of SB3's own ``VecEnv`` s, not a ``gymnasium.vector.VectorEnv``. This adapter steps
the whole batch in one jitted call and follows SB3's conventions: an environment whose episode
ends resets in the same step, which returns the new episode's first observation and puts the last
one in its info's ``terminal_observation`` (as SB3's ``DummyVecEnv`` does), next to the episode's
``success``, ``survival``, ``time_s`` and ``return``::

    from stable_baselines3 import PPO
    from swarmjax.env.sb3 import SwarmSB3VecEnv

    model = PPO("MultiInputPolicy", SwarmSB3VecEnv(16), n_steps=64).learn(100_000)

Needs the ``sb3`` extra (``pip install 'swarmjax[sb3]'``); nothing else in swarmjax imports this
module, so the base install never imports stable-baselines3 or torch.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from swarmjax.config import EnvConfig
from swarmjax.env.gym import SwarmVectorEnv
from swarmjax.maps.citymap import CityMap


class SwarmSB3VecEnv(VecEnv):
    """``num_envs`` environments as one SB3 ``VecEnv``, backed by a ``SAME_STEP`` :class:`SwarmVectorEnv`.

    Seeding is SB3's: ``seed(s)`` (what an algorithm's ``seed=s`` calls) makes the next
    ``reset()`` start environment ``i`` as a :class:`~swarmjax.env.gym.SwarmGymEnv` reset with
    seed ``s + i`` starts, so this batch plays what SB3's ``DummyVecEnv`` of single envs plays.
    The environments share one simulator: attributes read, set and methods called through
    ``get_attr``, ``set_attr`` and ``env_method`` are the vector env's (``env_method("action_masks")``
    gives each environment's mask, what sb3-contrib's ``MaskablePPO`` asks for).

    Args:
        num_envs: environments in the batch.
        city, config, generator, params: as :class:`~swarmjax.env.gym.SwarmGymEnv`.
    """

    def __init__(
        self,
        num_envs: int,
        city: CityMap | str | None = None,
        config: EnvConfig = EnvConfig(),
        generator=None,
        params=None,
    ):
        self.venv = SwarmVectorEnv(
            num_envs, city, config, generator, params, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
        )
        self._actions: np.ndarray | None = None
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)

    def reset(self) -> dict[str, np.ndarray]:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return _writable(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        # SB3 bootstraps the value of an episode cut short by a time limit (none is: the mission ends each one).
        cut_short = truncated & ~terminated
        per_env: list[dict[str, Any]] = [{"TimeLimit.truncated": bool(cut)} for cut in cut_short]
        for i in np.flatnonzero(dones):
            outcome = infos["final_info"]
            per_env[i].update({k: v[i].item() for k, v in outcome.items() if not k.startswith("_")})
            per_env[i]["terminal_observation"] = infos["final_obs"][i]
        return _writable(obs), rewards.astype(np.float32), dones, per_env

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices: int | Iterable[int] | None = None) -> list[Any]:
        """The vector env's attribute, once per environment asked for."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: int | Iterable[int] | None = None) -> None:
        """Sets the vector env's attribute: for all environments, whichever ``indices`` name."""
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """The rows, one per environment asked for, of a vector env method that returns one per environment."""
        rows = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [rows[i] for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def action_masks(self) -> np.ndarray:
        """``bool[num_envs, 3 * B]`` valid actions of each environment's current decision."""
        return self.venv.action_masks()


def _writable(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The observation with arrays of its own: those read from the device are read-only views,
    and torch, which SB3 hands them to, warns about (and does not protect) those."""
    return {k: v if v.flags.writeable else v.copy() for k, v in obs.items()}
