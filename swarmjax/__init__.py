"""swarmjax: talent-based co-design of quadcopter bodies and swarm tactics, in pure JAX.

>>> env, params = swarmjax.make(scenarios="test")
>>> metrics = swarmjax.rollout(env, swarmjax.env.greedy_policy, jax.random.key(0), 4096, params=params)

The top level holds what a user reaches for first (imported on first use, so ``import swarmjax``
starts no JAX): :func:`make`, :func:`rollout` and :func:`load_policy` (:mod:`swarmjax.api`), and the
design layer's entry points: :func:`default_pareto` (the shipped talent Pareto model),
:func:`fit_pareto`, :func:`decode` (a point of the unit square to talents on the front) and
:func:`finalize` (MDPSO: a morphology that delivers given talents). ``import swarmjax`` also
registers the Gymnasium environment ``swarmjax/SwarmCAE-v0`` (:mod:`swarmjax.env.gym`), so
``import gymnasium as gym, swarmjax`` is all that ``gym.make("swarmjax/SwarmCAE-v0")`` needs.

The pipeline (paper Fig. 2) flows one way through the subpackages:

* :mod:`swarmjax.maps` - real OpenStreetMap cities compiled to padded graph tensors;
* :mod:`swarmjax.scenario` - missions on a map and the three path classes (Floyd-Warshall in ``jit``);
* :mod:`swarmjax.env` - the SWARM-CAE mission simulator (Jumanji/gymnax-style API);
* :mod:`swarmjax.design` - quadcopter talent model, NSGA-II, Pareto model and decoder, MDPSO;
* :mod:`swarmjax.policy` and :mod:`swarmjax.train` - the talent-infused GCAPCN policy and PPO;
* :mod:`swarmjax.study` - the co-design study, its baseline, evaluation and report.
"""

import importlib
import sys

__version__ = "0.1.0"

#: Top-level name -> the module that defines it.
_EXPORTS = {
    "make": "swarmjax.env.make",
    "rollout": "swarmjax.api",
    "load_policy": "swarmjax.api",
    "default_pareto": "swarmjax.design.pareto",
    "fit_pareto": "swarmjax.design.pareto",
    "decode": "swarmjax.design.pareto",
    "finalize": "swarmjax.design.mdpso",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'swarmjax' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


# Gymnasium's registry lives in the gymnasium package, whose import (numpy, its spaces and vector
# modules) costs far more than ``import swarmjax``. So the environment is registered at once when
# gymnasium is loaded, and otherwise by a finder on ``sys.meta_path`` right after the gymnasium
# package has run. The entry points are strings: the adapters (and JAX) load only when ``gym.make``
# builds an environment. The code lives here, not in a submodule, as a second module file costs
# more to import than this code.

_GYM_ENV_ID = "swarmjax/SwarmCAE-v0"


def _register_gym_env() -> None:
    """Adds ``swarmjax/SwarmCAE-v0`` to Gymnasium's registry unless it is there (no override warning)."""
    from gymnasium.envs.registration import register, registry

    if _GYM_ENV_ID not in registry:
        register(_GYM_ENV_ID, "swarmjax.env.gym:SwarmGymEnv", vector_entry_point="swarmjax.env.gym:SwarmVectorEnv")


class _RegisterOnGymnasiumImport:
    """The ``sys.meta_path`` finder, then the loader, of ``gymnasium`` (duck-typed: importing ``importlib.abc``
    costs more than swarmjax): finds it as the other finders do, runs it with its own loader, then registers."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "gymnasium":
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            self.loader, spec.loader = spec.loader, self
        return spec

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module) -> None:
        module.__loader__ = module.__spec__.loader = self.loader  # the module keeps gymnasium's own loader
        self.loader.exec_module(module)
        _register_gym_env()


if "gymnasium" in sys.modules:
    _register_gym_env()
else:
    sys.meta_path.insert(0, _RegisterOnGymnasiumImport())
