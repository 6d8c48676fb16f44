"""env benchmark (not built yet)."""

from swarmjax.errors import SwarmjaxError


def add_arguments(parser) -> None:
    pass


def run(args) -> dict:
    raise SwarmjaxError("`swarmjax bench env` is not built yet")
