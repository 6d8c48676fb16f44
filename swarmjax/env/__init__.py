"""The SWARM-CAE mission simulator: pure-JAX search and rescue by UAV and UGV platoons.

See :class:`SwarmEnv` for the API and ``docs/simulator.md`` for the model.
"""

from swarmjax.env.baselines import greedy_policy, random_policy
from swarmjax.config import EnvConfig
from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import (
    FIRST,
    LAST,
    MID,
    TALENT_NAMES,
    EnvParams,
    Observation,
    State,
    TimeStep,
)
from swarmjax.env.wrappers import AutoResetWrapper, EpisodeStatsWrapper

__all__ = [
    "FIRST",
    "LAST",
    "MID",
    "TALENT_NAMES",
    "AutoResetWrapper",
    "EnvConfig",
    "EnvParams",
    "EpisodeStatsWrapper",
    "Observation",
    "State",
    "SwarmEnv",
    "TimeStep",
    "greedy_policy",
    "random_policy",
]
