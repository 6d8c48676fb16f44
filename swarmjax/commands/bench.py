"""``swarmjax bench env|train|nsga2|mdpso [--json]``: measured against a baseline in one process."""

from __future__ import annotations

import argparse
import importlib
import sys

from swarmjax.bench import BENCHMARKS
from swarmjax.io import dumps


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks against in-process baselines")
    bsub = p.add_subparsers(dest="bench", metavar="BENCH", parser_class=type(p))
    bsub.required = True
    for name in BENCHMARKS:
        mod = importlib.import_module(f"swarmjax.bench.{name}")
        bp = bsub.add_parser(name, help=mod.__doc__.splitlines()[0] if mod.__doc__ else name)
        bp.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
        mod.add_arguments(bp)
        bp.set_defaults(func=_runner(mod))


def _runner(mod):
    def handler(args: argparse.Namespace) -> int:
        result = mod.run(args)
        result["command"] = args.command_line
        if args.json:
            sys.stdout.write(dumps(result, indent=2) + "\n")
        return 0

    return handler
