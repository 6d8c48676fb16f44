"""``swarmjax map import|show``: compile a city from OpenStreetMap, or describe and draw a compiled one."""

from __future__ import annotations

import argparse
import sys
import time

from swarmjax.commands import add_mission_argument
from swarmjax.errors import SwarmjaxError


def register(sub) -> None:
    p = sub.add_parser("map", help="import a city from OpenStreetMap, or draw a compiled map")
    msub = p.add_subparsers(dest="map_command", metavar="ACTION", parser_class=type(p))
    msub.required = True

    imp = msub.add_parser("import", help="compile a city to a padded tensor bundle (.npz)")
    src = imp.add_mutually_exclusive_group(required=True)
    src.add_argument("--place", help="a place name to geocode and download (needs internet)")
    src.add_argument("--bbox", help="NORTH,SOUTH,EAST,WEST in degrees to download (needs internet)")
    src.add_argument("--osm", metavar="FILE", help="a local .osm or .osm.pbf file (offline)")
    imp.add_argument("--crop", metavar="N,S,E,W", help="crop a local file to this bounding box")
    imp.add_argument("--consolidate", type=float, default=12.0, metavar="M",
                     help="merge intersections closer than M metres (0 keeps all; default 12)")
    imp.add_argument("--network", default="streets", metavar="NETWORK",
                     help="which ways are streets, the same online and offline: streets (default: drivable roads, "
                     "service roads and pedestrian streets), or osmnx's drive, drive_service, all (footways and "
                     "paths too, e.g. a campus)")
    imp.add_argument("--oneway", action="store_true",
                     help="respect one-way streets (default: rescue robots drive both ways)")
    imp.add_argument("--min-buildings", type=int, default=10, help="fail below this many buildings (default 10)")
    imp.add_argument("--n-max", type=int, help="pad the street graph to this many node slots")
    imp.add_argument("--out", required=True, help="where to write MAP.npz")
    imp.set_defaults(func=_import)

    show = msub.add_parser("show", help="describe a compiled map, draw it to a PNG, measure its missions")
    show.add_argument("map", help="a compiled MAP.npz or an embedded map: buffalo, helsinki, kotka")
    show.add_argument("--png", help="where to write the picture")
    show.add_argument(
        "--stats", action="store_true",
        help="the distances of the train and test scenarios: depot to suspects, between suspects, the tour of all",
    )
    add_mission_argument(show)
    show.add_argument("--json", action="store_true", help="print one JSON object")
    show.set_defaults(func=_show)


def parse_bbox(text: str) -> tuple[float, float, float, float]:
    """Parse ``NORTH,SOUTH,EAST,WEST`` degrees."""
    try:
        north, south, east, west = (float(v) for v in text.split(","))
    except ValueError:
        raise SwarmjaxError(f"bounding box {text!r} must be four numbers NORTH,SOUTH,EAST,WEST") from None
    if not (-90 <= south < north <= 90 and -180 <= west < east <= 180):
        raise SwarmjaxError(f"bounding box {text!r} needs south < north and west < east, in degrees")
    return north, south, east, west


def _import(args: argparse.Namespace) -> int:
    from swarmjax.maps import save_map
    from swarmjax.maps.osm import ImportOptions, import_bbox, import_file, import_place

    if not args.out.endswith(".npz"):
        raise SwarmjaxError(f"--out {args.out!r} must end in .npz")
    if args.crop and not args.osm:
        raise SwarmjaxError("--crop applies to --osm files; use --bbox to download an area")
    opts = ImportOptions(
        bbox=parse_bbox(args.crop) if args.crop else None,
        consolidate_m=args.consolidate,
        network=args.network,
        oneway=args.oneway,
        min_buildings=args.min_buildings,
        n_max=args.n_max,
    )
    t0 = time.perf_counter()
    if args.osm:
        city, info = import_file(args.osm, opts)
    elif args.place:
        city, info = import_place(args.place, opts)
    else:
        city, info = import_bbox(parse_bbox(args.bbox), opts)
    save_map(args.out, city, info)
    w, h = (float(v) for v in city.extent)
    print(
        f"{args.out}: {city.n_nodes} street nodes (N_max {city.n_max}), {city.n_buildings} buildings, "
        f"{w:.0f} x {h:.0f} m, {time.perf_counter() - t0:.2f} s. {info.attribution}"
    )
    return 0


def _show(args: argparse.Namespace) -> int:
    from swarmjax.io import dumps
    from swarmjax.maps import open_map

    if args.png is not None and not args.png.endswith(".png"):
        raise SwarmjaxError(f"--png {args.png!r} must end in .png")
    city, info = open_map(args.map)
    w, h = (float(v) for v in city.extent)
    facts = {
        "name": info.name,
        "source": info.source,
        "street_nodes": city.n_nodes,
        "n_max": city.n_max,
        "buildings": city.n_buildings,
        "b_max": city.b_max,
        "extent_m": [w, h],
        "depot": int(city.depot),
        "attribution": info.attribution,
    }
    if args.png is not None:
        from swarmjax.figures import save_png
        from swarmjax.maps.plot import plot_map

        save_png(plot_map(city, info), args.png, dpi=130)
    mission, stats = _mission_stats(city, args.mission) if args.stats else (None, None)
    if args.json:
        extra = {"mission": mission, "banks": stats} if stats else {}
        sys.stdout.write(dumps({"map": facts} | extra, indent=2) + "\n")
        return 0
    print(
        f"{info.name}: {city.n_nodes} street nodes (N_max {city.n_max}), {city.n_buildings} buildings "
        f"(B_max {city.b_max}), {w:.0f} x {h:.0f} m, depot node {int(city.depot)}. {info.attribution}"
    )
    if args.png is not None:
        print(f"wrote {args.png}")
    if mission is not None:
        print(f"mission {mission['name']}: depot node {mission['depot']}, {mission['suspect_pool']} possible suspects")
    for split, d in (stats or {}).items():
        print(_stats_text(split, d))
    return 0


def _mission_stats(city, mission: str | None) -> tuple[dict, dict]:
    """The mission's layout on ``city`` (name, depot, suspect pool) and its banks' distances."""
    from swarmjax.scenario.banks import SPLITS, mission_distances
    from swarmjax.scenario.missions import get_mission, mission_bank

    chosen = get_mission(mission)
    banks = {split: mission_bank(city, chosen, split) for split in SPLITS}
    laid_out = banks["train"][0]
    layout = {"name": chosen.name, "depot": int(laid_out.depot), "suspect_pool": laid_out.n_buildings}
    return layout, {split: mission_distances(*banks[split]) for split in SPLITS}


def _stats_text(split: str, d: dict) -> str:
    c, s, line = d["cautious"], d["shortest"], d["straight"]
    cut = lambda share: f" ({100 * share:.0f} % cut off)" if share else ""  # noqa: E731
    return "\n".join(
        [
            f"{split} bank: {d['scenarios']} scenarios, {d['suspects_mean']:.1f} suspects each",
            f"  depot -> suspect:  cautious {c['depot_to_suspect_m']:.0f} m{cut(c['depot_to_suspect_unreachable'])}, "
            f"shortest {s['depot_to_suspect_m']:.0f} m, straight {line['depot_to_suspect_m']:.0f} m",
            f"  between suspects:  cautious {c['between_suspects_m']:.0f} m{cut(c['between_suspects_unreachable'])}, "
            f"shortest {s['between_suspects_m']:.0f} m, straight {line['between_suspects_m']:.0f} m",
            f"  nearest-neighbour tour from the depot:  cautious mean {_metres(c['tour_mean_m'])}, max "
            f"{_metres(c['tour_max_m'])} ({c['tour_unreachable']} of {d['scenarios']} cut off); shortest mean "
            f"{_metres(s['tour_mean_m'])}, max {_metres(s['tour_max_m'])}",
        ]
    )


def _metres(value: float | None) -> str:
    """A distance for the stats text; ``n/a`` where no scenario gives one."""
    return "n/a" if value is None else f"{value:.0f} m"
