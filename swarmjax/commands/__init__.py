"""One module per ``swarmjax`` subcommand; each exposes ``register(subparsers)``.

Handlers import the heavy library modules lazily so that ``swarmjax --help`` stays instant.
"""


def add_mission_argument(parser) -> None:
    """``--mission NAME``: a named mission of :mod:`swarmjax.scenario.missions` (checked when used,
    so that ``--help`` imports nothing heavy)."""
    parser.add_argument(
        "--mission",
        metavar="NAME",
        help="a named mission: rebuilt (default), sourced, or a member of the map of missions (swarmjax missions)",
    )
