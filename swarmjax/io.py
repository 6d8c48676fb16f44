"""File output: atomic writes (a reader never sees a half-written file, and a failure leaves the old
one), output paths checked before anything is written, and I/O errors as one-line user errors."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

from swarmjax.errors import SwarmjaxError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds.

    The temporary file keeps ``path``'s suffix (or ``suffix``) because some writers, such as
    ``numpy.savez`` and matplotlib, pick the format from it.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix or target.suffix)
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp creates 0600 files; give the result the permissions a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(dumps(obj, indent=2) + "\n")


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` with NaN and infinities written as ``null``: they are not JSON, and some
    records hold them by design (an MDPSO history is ``inf`` until a design is feasible)."""
    return json.dumps(_finite(obj), allow_nan=False, **kwargs)


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def _nearest_existing(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _check_parent(path: Path, what: str) -> None:
    """The nearest existing folder above ``path`` is a folder this process may write into."""
    above = _nearest_existing(path.absolute().parent)
    if not above.is_dir():
        raise SwarmjaxError(f"cannot write {what} {str(path)!r}: {str(above)!r} is a file, not a folder")
    if not os.access(above, os.W_OK | os.X_OK):
        raise SwarmjaxError(f"cannot write {what} {str(path)!r}: no permission to write into {str(above)!r}")


def check_output_dir(path: str | os.PathLike, files: tuple[str, ...] = (), dirs: tuple[str, ...] = ()) -> Path:
    """Refuse an output folder that could not be written, before anything is written into it.

    Args:
        path: the folder (it may not exist yet).
        files: names inside it that will be written as files (none may be a folder).
        dirs: names inside it that will be folders (none may be a file).

    Raises:
        SwarmjaxError: the folder is a file, cannot be created or written into, or holds a folder
            where a file goes (or the reverse); the message names the path and the reason.
    """
    root = Path(path)
    if root.exists() and not root.is_dir():
        raise SwarmjaxError(f"--out {str(root)!r} is a file, not a folder")
    if root.is_dir():
        if not os.access(root, os.W_OK | os.X_OK):
            raise SwarmjaxError(f"cannot write into {str(root)!r}: permission denied")
    else:
        _check_parent(root, "the folder")
    for name in files:
        if (root / name).is_dir():
            raise SwarmjaxError(f"{str(root / name)!r} is a folder where swarmjax writes a file; move it away")
    for name in dirs:
        if (root / name).exists() and not (root / name).is_dir():
            raise SwarmjaxError(f"{str(root / name)!r} is a file where swarmjax keeps a folder; move it away")
    return root


def check_output_file(path: str | os.PathLike) -> Path:
    """Refuse an output file path that could not be written (a folder, or under a file or a
    folder this process may not write into), before the work that produces it."""
    target = Path(path)
    if target.is_dir():
        raise SwarmjaxError(f"cannot write {str(target)!r}: it is a folder")
    _check_parent(target, "the file")
    return target


def make_dir(path: str | os.PathLike) -> Path:
    """``mkdir -p``, with a failure as a :class:`SwarmjaxError` that names the path and the reason."""
    root = Path(path)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SwarmjaxError(f"cannot create the folder {str(root)!r}: {err.strerror or err}") from None
    return root


@contextlib.contextmanager
def io_errors() -> Iterator[None]:
    """Turn an ``OSError`` of the block (a full disk, a permission, a path that is a folder) into
    a :class:`SwarmjaxError` naming the path and the reason: bad luck with the file system is not a bug."""
    try:
        yield
    except OSError as err:
        where = err.filename if err.filename is not None else "a file"
        raise SwarmjaxError(f"cannot use {str(where)!r}: {err.strerror or err}") from None
