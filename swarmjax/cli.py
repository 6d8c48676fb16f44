"""The ``swarmjax`` command line.

Each subcommand lives in :mod:`swarmjax.commands` as a module with ``register(subparsers)``; this file
only wires them together and turns user errors into one ``error: ...`` line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from swarmjax.errors import SwarmjaxError

COMMANDS = ("map", "pareto", "train", "evaluate", "finalize", "codesign", "nested", "bench")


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


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SwarmjaxError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
