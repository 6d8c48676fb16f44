"""nsga2 benchmark (not built yet)."""

from swarmjax.errors import SwarmjaxError


def add_arguments(parser) -> None:
    pass


def run(args) -> dict:
    raise SwarmjaxError("`swarmjax bench nsga2` is not built yet")
