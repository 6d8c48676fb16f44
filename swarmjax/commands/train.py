"""`swarmjax train`: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("train", help="(not built yet)")
    p.set_defaults(func=not_built("train", "see the open issues"))
