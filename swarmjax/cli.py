"""The ``swarmjax`` command line (also ``python -m swarmjax``).

Each subcommand lives in :mod:`swarmjax.commands` as a module with ``register(subparsers)``; this file
only wires them together. Bad input (:class:`SwarmjaxError`) is one ``error: ...`` line and exit code
2; anything else is a bug in swarmjax: its traceback, a line asking for a report, exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import sys
import traceback
from typing import Sequence

from swarmjax.errors import SwarmjaxError

COMMANDS = (
    "map", "pareto", "sensitivity", "missions", "train", "evaluate", "finalize", "codesign", "nested", "landscape",
    "bench",
)  # fmt: skip


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one ``error:`` line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse hook
        sys.stderr.write(f"error: {message} (see `{self.prog} --help`)\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmjax", description="Co-design of quadcopter bodies and swarm tactics in pure JAX.")
    parser.add_argument("--version", action="version", version=f"swarmjax {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"swarmjax.commands.{name}").register(sub)
    return parser


def _version() -> str:
    from swarmjax import __version__

    return __version__


def enable_compilation_cache() -> None:
    """Keep XLA's compiled programs on disk, so a second ``swarmjax`` run skips most compilation.

    ``SWARMJAX_CACHE_DIR`` picks the folder (default ``~/.cache/swarmjax/jax``); ``off`` disables it.
    Benchmarks never use it: they report compilation time honestly.
    """
    path = os.environ.get("SWARMJAX_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "swarmjax", "jax"))
    if path.strip().lower() in ("", "0", "off", "none"):
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def progress_line(line: str) -> None:
    """A study's progress with ``--json``: on stderr, so stdout holds only the JSON document."""
    print(line, file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.command_line = shlex.join(["swarmjax", *argv])  # what a result records as the command that made it
    if args.command != "bench":
        enable_compilation_cache()
    try:
        return int(args.func(args) or 0)
    except SwarmjaxError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130
    except Exception:  # noqa: BLE001 - not the user's input: show where it broke
        traceback.print_exc()
        sys.stderr.write(
            f"swarmjax {_version()} hit an internal error, a bug: please report it with the command and the traceback\n"
        )
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
