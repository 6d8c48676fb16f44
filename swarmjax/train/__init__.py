"""Talent-infused PPO (paper Algorithm 1): configuration, the jitted trainer, checkpoints, runs.

* :mod:`swarmjax.train.config` - :class:`TrainConfig` and the ``quick`` / ``paper`` presets;
* :mod:`swarmjax.train.ppo` - ``make_train(config, env, ...) -> train(key)`` and the chunked
  :class:`Trainer` (``init`` / ``update`` / ``update_chunk``);
* :mod:`swarmjax.train.checkpoint` - orbax checkpoints of the whole training state;
* :mod:`swarmjax.train.progress` - progress bar and metric files; :mod:`swarmjax.train.curves` -
  the Fig. 5 training curves;
* :mod:`swarmjax.train.run` - a run directory: ``train_run`` (what ``swarmjax train`` does) and
  ``load_policy`` (the deterministic policy and talents of a finished run).
"""

from swarmjax.train.config import PAPER, PRESETS, QUICK, TrainConfig, preset
from swarmjax.train.ppo import Trainer, TrainState, gae, make_network, make_train, make_trainer

__all__ = [
    "PAPER",
    "PRESETS",
    "QUICK",
    "TrainConfig",
    "preset",
    "Trainer",
    "TrainState",
    "gae",
    "make_network",
    "make_train",
    "make_trainer",
]
