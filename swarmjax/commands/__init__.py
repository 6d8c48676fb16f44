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


def add_preset_and_map_arguments(parser, preset_help: str = "training preset (default quick)") -> None:
    """``--preset quick|paper`` and ``--map MAP`` (into ``map_path``), as every study command takes them."""
    parser.add_argument("--preset", choices=("quick", "paper"), default="quick", help=preset_help)
    parser.add_argument(
        "--map", dest="map_path", help="compiled MAP.npz or an embedded map: buffalo (default), helsinki, kotka"
    )
