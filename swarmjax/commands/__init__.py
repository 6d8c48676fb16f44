"""One module per ``swarmjax`` subcommand; each exposes ``register(subparsers)``.

Handlers import the heavy library modules lazily so that ``swarmjax --help`` stays instant.
"""

from __future__ import annotations

import argparse

from swarmjax.errors import SwarmjaxError


def not_built(name: str, issue: str):
    """A handler for a subcommand whose implementation has not landed yet."""

    def handler(args: argparse.Namespace) -> int:
        raise SwarmjaxError(f"`swarmjax {name}` is not built yet ({issue})")

    return handler
