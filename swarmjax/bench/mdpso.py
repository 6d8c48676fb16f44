"""mdpso benchmark (not built yet)."""

from swarmjax.errors import SwarmjaxError


def add_arguments(parser) -> None:
    pass


def run(args) -> dict:
    raise SwarmjaxError("`swarmjax bench mdpso` is not built yet")
