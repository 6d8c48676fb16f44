"""Orbax checkpoints of a training run.

A checkpoint is the whole :class:`~swarmjax.train.ppo.TrainState` (parameters, optimiser, the
running environments, the PRNG key, the update count), so a resumed run continues bit for bit.
Orbax writes each checkpoint into a temporary directory and renames it into place when it is
complete, so a kill at any moment leaves the previous checkpoint intact: at most the work since
it is lost. The two newest checkpoints are kept.

A writer deletes the temporary directories that a killed save left behind. After each save, the
SHA-256 of every file of the checkpoint goes into ``checkpoints/sha256.json``; restoring checks
it, as orbax does not notice a changed byte of array data. A checkpoint that fails the check or
does not restore is reported and passed over for the next older one, and a writer renames it to
``N.damaged`` so that the run can save step ``N`` again.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
from pathlib import Path
from typing import Any, Callable

import jax
import orbax.checkpoint as ocp

from swarmjax._compile import device_array
from swarmjax.errors import SwarmjaxError
from swarmjax.io import write_json

DIGESTS = "sha256.json"
#: What orbax appends to the name of a checkpoint directory while it is being written.
TMP_SUFFIX = ".orbax-checkpoint-tmp"


class CheckpointStore:
    """The ``checkpoints/`` directory of a run; steps are update counts.

    Args:
        directory: where the checkpoints live.
        max_to_keep: how many of the newest checkpoints to keep.
        writable: open it to save (it is created, and what killed saves left is deleted);
            otherwise it is only read, and a missing directory has no checkpoints.
    """

    def __init__(self, directory: str | os.PathLike, max_to_keep: int = 2, *, writable: bool = True):
        self.directory = Path(directory).absolute()
        self.writable = writable
        if writable:
            self.directory.mkdir(parents=True, exist_ok=True)
            for leftover in self.directory.glob(f"*{TMP_SUFFIX}*"):
                shutil.rmtree(leftover)
        # A reader asks for what orbax gives a read-only manager (no saves, no pruning, no
        # directory), so orbax has nothing to override and warn about.
        options = ocp.CheckpointManagerOptions(
            max_to_keep=max_to_keep if writable else None,
            save_interval_steps=1 if writable else 0,
            create=writable,
            read_only=not writable,
            enable_async_checkpointing=False,
        )
        self._manager = None
        if writable or self.directory.is_dir():
            with _without_read_only_notice():
                self._manager = ocp.CheckpointManager(
                    self.directory, options=options, item_handlers=ocp.StandardCheckpointHandler()
                )

    def steps(self) -> list[int]:
        """The complete checkpoints' update counts, oldest first (a killed save's leftovers are not among them)."""
        return [] if self._manager is None else sorted(self._manager.all_steps())

    def latest_step(self) -> int | None:
        """The newest complete checkpoint's update count, or ``None``."""
        steps = self.steps()
        return steps[-1] if steps else None

    def save(self, step: int, state: Any) -> None:
        """Write ``state`` as checkpoint ``step`` (returns once it is on disk)."""
        if jax.process_count() == 1:
            # Orbax cuts an array laid over several host devices into its shards, compiling a slice
            # for every shape; a host copy of the whole state has nothing to cut.
            state = jax.device_get(state)
        self._manager.save(step, args=ocp.args.StandardSave(state), force=True)
        self._manager.wait_until_finished()
        if jax.process_index() == 0:  # the directory is shared by the processes of a run
            digests = self._digests()
            digests[str(step)] = self._digest(step)
            write_json(self.directory / DIGESTS, {k: v for k, v in digests.items() if int(k) in self.steps()})

    def _digests(self) -> dict[str, str]:
        path = self.directory / DIGESTS
        try:
            return json.loads(path.read_text()) if path.is_file() else {}
        except json.JSONDecodeError:
            return {}  # a damaged record: each checkpoint is then as good as orbax finds it

    def _digest(self, step: int) -> str:
        folder = self.directory / str(step)
        h = hashlib.sha256()
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            h.update(str(path.relative_to(folder)).encode() + b"\0")
            h.update(path.read_bytes())
        return h.hexdigest()

    def _check(self, step: int) -> None:
        """Raise ``ValueError`` if checkpoint ``step``'s files differ from what was saved.

        A checkpoint without a recorded digest (saved by an older swarmjax, or killed between
        the save and the record) is left to orbax's own checks.
        """
        expected = self._digests().get(str(step))
        if expected is not None and self._digest(step) != expected:
            raise ValueError("its files differ from what was saved (SHA-256)")

    def restore_newest(self, read: Callable[[int], Any]) -> tuple[Any, int | None, list[str]]:
        """``read(step)`` of the newest checkpoint that verifies and restores.

        Returns:
            ``(restored, step, skipped)``: ``step`` is ``None`` (and ``restored`` too) when no
            checkpoint is left; ``skipped`` says which newer ones were passed over and why. A
            writer renames those to ``N.damaged``.
        """
        skipped = []
        for step in reversed(self.steps()):
            try:
                self._check(step)
                restored = read(step)
            except Exception as err:  # noqa: BLE001 - orbax and TensorStore raise many kinds
                skipped.append(f"checkpoint {step} ({_reason(err)})")
                if self.writable and jax.process_index() == 0:
                    damaged = self.directory / f"{step}.damaged"
                    shutil.rmtree(damaged, ignore_errors=True)
                    os.replace(self.directory / str(step), damaged)
                    self._manager.reload()
                continue
            return restored, step, skipped
        return None, None, skipped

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
        try:
            self._check(step)
            return self._restore_here(step, self._manager.item_metadata(step).tree)["params"]
        except Exception as err:  # noqa: BLE001 - orbax and TensorStore raise many kinds
            raise SwarmjaxError(
                f"checkpoint {step} in {self.directory} is damaged ({_reason(err)}); run the same "
                "`swarmjax train` again with --resume, which rebuilds it from an older checkpoint"
            ) from None

    def _restore_here(self, step: int, like: Any) -> Any:
        # Orbax would put every array back on the devices it was saved from, and refuses when this
        # process has others: a run trained on two host devices must still load in a one-device
        # `swarmjax evaluate`. The state is replicated, so one device of this process holds it all.
        here = jax.sharding.SingleDeviceSharding(jax.devices()[0])
        abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=here), like)
        restored = self._manager.restore(step, args=ocp.args.StandardRestore(abstract))
        # Orbax hands back arrays committed to a device; a fresh state's arrays are uncommitted, and
        # jit compiles separately for each, so a resumed run would compile its programs twice.
        return jax.tree.map(device_array, restored)

    def close(self) -> None:
        if self._manager is not None:
            self._manager.close()


class _ReadOnlyNotice(logging.Filter):
    """Drops the warning with which orbax's read-only ``CheckpointManager`` says it is read-only:
    a reader opens it so on purpose. Every other record passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.msg != "Given directory is read only=%s"


@contextlib.contextmanager
def _without_read_only_notice():
    """Applies :class:`_ReadOnlyNotice` to the ``absl`` logger (orbax's) for the ``with`` body."""
    notice, absl_logger = _ReadOnlyNotice(), logging.getLogger("absl")
    absl_logger.addFilter(notice)
    try:
        yield
    finally:
        absl_logger.removeFilter(notice)


def _reason(err: Exception) -> str:
    """The first line of an error (TensorStore's run to pages), for a one-line message."""
    return (str(err).strip().splitlines() or [type(err).__name__])[0][:200]
