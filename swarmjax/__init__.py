"""swarmjax: talent-based co-design of quadcopter bodies and swarm tactics, in pure JAX.

>>> env, params = swarmjax.make(scenarios="test")
>>> metrics = swarmjax.rollout(env, swarmjax.env.greedy_policy, jax.random.key(0), 4096, params=params)

The top level holds what a user reaches for first (imported on first use, so ``import swarmjax``
starts no JAX): :func:`make`, :func:`rollout` and :func:`load_policy` (:mod:`swarmjax.api`), and the
design layer's entry points: :func:`default_pareto` (the shipped talent Pareto model),
:func:`fit_pareto`, :func:`decode` (a point of the unit square to talents on the front) and
:func:`finalize` (MDPSO: a morphology that delivers given talents).

The pipeline (paper Fig. 2) flows one way through the subpackages:

* :mod:`swarmjax.maps` - real OpenStreetMap cities compiled to padded graph tensors;
* :mod:`swarmjax.scenario` - missions on a map and the three path classes (Floyd-Warshall in ``jit``);
* :mod:`swarmjax.env` - the SWARM-CAE mission simulator (Jumanji/gymnax-style API);
* :mod:`swarmjax.design` - quadcopter talent model, NSGA-II, Pareto model and decoder, MDPSO;
* :mod:`swarmjax.policy` and :mod:`swarmjax.train` - the talent-infused GCAPCN policy and PPO;
* :mod:`swarmjax.study` - the co-design study, its baseline, evaluation and report.
"""

import importlib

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
