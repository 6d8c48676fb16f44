"""`swarmjax nested`: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("nested", help="(not built yet)")
    p.set_defaults(func=not_built("nested", "see the open issues"))
