"""`swarmjax evaluate`: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="(not built yet)")
    p.set_defaults(func=not_built("evaluate", "see the open issues"))
