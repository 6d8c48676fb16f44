"""One writer per output folder: an exclusive advisory lock that a second writer is refused by.

A run or a study folder is written by one process at a time. The writer holds an ``fcntl.flock``
on ``FOLDER/.swarmjax.lock``, a file holding its process id; a second writer finds the lock taken
and gets ``FOLDER is in use by process N``. The kernel drops the lock when its holder exits, even
by ``SIGKILL``, so a lock left by a killed process is never stale: the next writer simply takes it.
The holder deletes the file when it is done, and the folder too if it made it and it stayed
empty (a command refused under the lock leaves no trace).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
from typing import Iterator

from swarmjax.errors import SwarmjaxError
from swarmjax.io import make_dir

LOCK_NAME = ".swarmjax.lock"


@contextlib.contextmanager
def locked(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold ``folder``'s writer lock for the block (creating the folder).

    Raises:
        SwarmjaxError: another process (or another writer in this one) holds it, or the folder
            cannot be created.
    """
    made = not Path(folder).exists()
    root = make_dir(folder)
    path = root / LOCK_NAME
    fd = _acquire(root, path)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield root
    finally:
        # Deleted while still locked: a writer that opened the file just before is told by the
        # inode check in _acquire that it locked a deleted file, and tries again.
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        os.close(fd)
        if made:
            with contextlib.suppress(OSError):
                root.rmdir()  # only if empty


def _acquire(root: Path, path: Path) -> int:
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise SwarmjaxError(f"cannot write into {str(root)!r}: {err.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "that has just started"
            os.close(fd)
            raise SwarmjaxError(
                f"{str(root)!r} is in use by process {holder}; wait for it to finish or choose another --out"
            ) from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the previous holder deleted the file between our open and our lock
