"""`swarmjax pareto`: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("pareto", help="(not built yet)")
    p.set_defaults(func=not_built("pareto", "see the open issues"))
