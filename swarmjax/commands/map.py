"""``swarmjax map import|show``: compile a city from OpenStreetMap, or draw a compiled one."""

from __future__ import annotations

import argparse
import time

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

    show = msub.add_parser("show", help="draw a compiled map to a PNG")
    show.add_argument("map", help="a compiled MAP.npz")
    show.add_argument("--png", required=True, help="where to write the picture")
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
    from swarmjax.figures import save_png
    from swarmjax.maps import load_map
    from swarmjax.maps.plot import plot_map

    if not args.png.endswith(".png"):
        raise SwarmjaxError(f"--png {args.png!r} must end in .png")
    city, info = load_map(args.map)
    save_png(plot_map(city, info), args.png, dpi=130)
    print(f"{args.png}: {info.name}, {city.n_nodes} street nodes, {city.n_buildings} buildings")
    return 0
