"""`swarmjax finalize`: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("finalize", help="(not built yet)")
    p.set_defaults(func=not_built("finalize", "see the open issues"))
