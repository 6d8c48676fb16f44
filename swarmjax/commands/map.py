"""``swarmjax map import|show``: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("map", help="(not built yet)")
    p.set_defaults(func=not_built("map", "issue 2"))
