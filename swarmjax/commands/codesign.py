"""`swarmjax codesign`: not built yet."""

from swarmjax.commands import not_built


def register(sub) -> None:
    p = sub.add_parser("codesign", help="(not built yet)")
    p.set_defaults(func=not_built("codesign", "see the open issues"))
