"""Orbax checkpoints of a training run.

A checkpoint is the whole :class:`~swarmjax.train.ppo.TrainState` (parameters, optimiser, the
running environments, the PRNG key, the update count), so a resumed run continues bit for bit.
Orbax writes each checkpoint into a temporary directory and renames it into place when it is
complete, so a kill at any moment leaves the previous checkpoint intact: at most the work since
it is lost. The two newest checkpoints are kept.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from swarmjax.errors import SwarmjaxError


class CheckpointStore:
    """The ``checkpoints/`` directory of a run; steps are update counts.

    Args:
        directory: where the checkpoints live (created if missing).
        max_to_keep: how many of the newest checkpoints to keep.
    """

    def __init__(self, directory: str | os.PathLike, max_to_keep: int = 2):
        self.directory = Path(directory).absolute()
        options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True, enable_async_checkpointing=False)
        self._manager = ocp.CheckpointManager(
            self.directory, options=options, item_handlers=ocp.StandardCheckpointHandler()
        )

    def latest_step(self) -> int | None:
        """The newest complete checkpoint's update count, or ``None``."""
        return self._manager.latest_step()

    def save(self, step: int, state: Any) -> None:
        """Write ``state`` as checkpoint ``step`` (returns once it is on disk)."""
        self._manager.save(step, args=ocp.args.StandardSave(state), force=True)
        self._manager.wait_until_finished()

    def restore(self, like: Any, step: int | None = None) -> Any:
        """Checkpoint ``step`` (default: the newest) as a pytree shaped like ``like``.

        Args:
            like: a pytree of arrays or ``jax.ShapeDtypeStruct`` (e.g. from ``jax.eval_shape``);
                in a run of several processes, with the shardings to restore to.
        """
        step = self.latest_step() if step is None else step
        if step is None:
            raise SwarmjaxError(f"no checkpoint in {self.directory}; start the run without --resume")
        if jax.process_count() > 1:
            # The state spans the processes: each reads its own shards back, laid out as ``like``
            # (the abstract state of the program that continues the run) says.
            return self._manager.restore(step, args=ocp.args.StandardRestore(like))
        return self._restore_here(step, like)

    def restore_params(self, step: int | None = None) -> Any:
        """Only the network parameters of checkpoint ``step``, without knowing the rest's shapes."""
        step = self.latest_step() if step is None else step
        if step is None:
            raise SwarmjaxError(f"no checkpoint in {self.directory}; train first")
        return self._restore_here(step, self._manager.item_metadata(step).tree)["params"]

    def _restore_here(self, step: int, like: Any) -> Any:
        # Orbax would put every array back on the devices it was saved from, and refuses when this
        # process has others: a run trained on two host devices must still load in a one-device
        # `swarmjax evaluate`. The state is replicated, so one device of this process holds it all.
        here = jax.sharding.SingleDeviceSharding(jax.devices()[0])
        abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=here), like)
        restored = self._manager.restore(step, args=ocp.args.StandardRestore(abstract))
        # Orbax hands back arrays committed to a device; a fresh state's arrays are uncommitted, and
        # jit compiles separately for each, so a resumed run would compile its programs twice.
        return jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), restored)

    def close(self) -> None:
        self._manager.close()
