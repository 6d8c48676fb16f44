"""Import a real city from OpenStreetMap through osmnx, offline from a file or online by place/bbox.

Offline import reads ``.osm`` XML or ``.osm.pbf`` with pyosmium, keeps the street ways and the
buildings, and hands osmnx two small OSM XML files (osmnx 2.x reads XML but not PBF, and applies no
network filter to XML). Which ways are streets is one Overpass filter (:data:`NETWORKS`): online
imports send it to Overpass as osmnx's ``custom_filter``, offline imports apply the same filter to
each way's tags (:func:`keeps_way`), so an area imports the same either way. Two repairs happen on
the way:

* a way that refers to nodes missing from the file (PBF extracts are clipped at their border, and
  cropping to a bounding box clips the same way) is split at the missing nodes, keeping every run
  of at least two present nodes, instead of failing;
* a building with a missing node cannot form a footprint and is dropped.

Then osmnx builds and simplifies the street graph, projects it to UTM, optionally merges the
intersections of dual carriageways, and swarmjax keeps the largest strongly connected component and
compiles it with :func:`swarmjax.maps.compile.compile_city`.

UAVs and UGVs share that one graph: the simulator routes every platoon, and computes each
scenario's three path classes, on it (the paper's UAVs fly along the streets). Where UGVs can use
footways and paths (a campus), ``network="all"`` gives both kinds of platoon those ways.

Needs the ``osm`` extra (``pip install swarmjax[osm]``); loading a compiled map does not.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
import warnings
from pathlib import Path
from xml.sax.saxutils import quoteattr

import networkx as nx
import numpy as np

from swarmjax.errors import SwarmjaxError
from swarmjax.maps.citymap import ATTRIBUTION_OSM, CityMap, MapInfo
from swarmjax.maps.compile import Building, compile_city

#: ``highway=*`` values of the ``streets`` network: what a car or a ground robot can drive on,
#: service roads and pedestrian streets included. Footways, cycleways, steps and paths are left
#: out: in a city they multiply the node count (memory is O(N^2)) without adding routes a platoon
#: would take.
STREET_HIGHWAYS = (
    "motorway", "motorway_link", "trunk", "trunk_link", "primary", "primary_link",
    "secondary", "secondary_link", "tertiary", "tertiary_link", "unclassified",
    "residential", "living_street", "service", "pedestrian", "road",
)  # fmt: skip

#: The street networks an import can keep (``--network``): ``streets`` (the default, what the
#: embedded maps are built with) and osmnx's own ``drive`` (no service roads), ``drive_service``
#: and ``all`` (every way in use, footways and paths included), with osmnx's Overpass filters.
NETWORKS = ("streets", "drive", "drive_service", "all")

#: One clause of an Overpass way filter: ``["key"]``, ``["key"~"regex"]`` or ``["key"!~"regex"]``.
_CLAUSE = re.compile(r'\["([^"]+)"(?:(!?~)"([^"]*)")?\]')


def network_filter(network: str) -> str:
    """The Overpass way filter of ``network`` (one of :data:`NETWORKS`)."""
    if network == "streets":
        return f'["highway"~"^({"|".join(STREET_HIGHWAYS)})$"]["area"!~"yes"]'
    from osmnx import _overpass

    return _overpass._get_network_filter(network)  # osmnx's filters, exactly as it sends them


def parse_filter(text: str) -> list[tuple[str, str | None, str | None]]:
    """An Overpass way filter as ``(key, operator, regex)`` clauses (operator ``None``: the key is present)."""
    clauses = [(m.group(1), m.group(2), m.group(3)) for m in _CLAUSE.finditer(text)]
    if "".join(m.group(0) for m in _CLAUSE.finditer(text)) != text:
        raise SwarmjaxError(f"cannot read the Overpass filter {text!r}")
    return clauses


def keeps_way(clauses, tags: dict[str, str]) -> bool:
    """Whether a way with ``tags`` passes the filter, as Overpass judges it: ``["k"]`` needs the
    key, ``~`` a value matching the (unanchored) regex, ``!~`` no such value (a missing key passes)."""
    for key, op, regex in clauses:
        value = tags.get(key)
        if op is None and value is None:
            return False
        if op == "~" and (value is None or not re.search(regex, value)):
            return False
        if op == "!~" and value is not None and re.search(regex, value):
            return False
    return True

#: Floors of a building that tags neither ``building:levels`` nor ``height``.
DEFAULT_FLOORS = 3.0
#: Metres per floor when only ``height`` is tagged.
FLOOR_HEIGHT_M = 3.0


@dataclasses.dataclass(frozen=True)
class ImportOptions:
    """How a city is turned into a map.

    Attributes:
        bbox: ``(north, south, east, west)`` in degrees to crop a file to, or ``None``.
        network: which ways are streets, one of :data:`NETWORKS` (the same filter online and offline).
        oneway: respect one-way streets. Off by default: rescue robots are not bound by traffic
            rules (UAVs fly over the street graph, UGVs are emergency vehicles), and in central
            Helsinki one-way streets leave the depot with a single way out.
        consolidate_m: merge intersections closer than this (osmnx), 0 to keep them all.
        max_entrance_m: drop buildings farther than this from every street node.
        min_area_m2: drop footprints smaller than this (kiosks, sheds: nobody searches them).
        min_buildings: fewer usable buildings is an error (the scenarios need suspect slots).
        min_component_fraction: the largest strongly connected piece must hold at least this
            share of the street nodes, else the graph "falls apart" and the import fails.
        n_max, b_max: padded sizes (default: rounded up from the counts).
    """

    bbox: tuple[float, float, float, float] | None = None
    network: str = "streets"
    oneway: bool = False
    consolidate_m: float = 12.0
    max_entrance_m: float = 120.0
    min_area_m2: float = 40.0
    min_buildings: int = 10
    min_component_fraction: float = 0.5
    n_max: int | None = None
    b_max: int | None = None

    def __post_init__(self):
        if self.network not in NETWORKS:
            raise SwarmjaxError(f"unknown street network {self.network!r}; choose one of {', '.join(NETWORKS)}")


def _require_osmnx():
    try:
        import osmium  # noqa: F401
        import osmnx
    except ImportError as err:
        raise SwarmjaxError(
            f"importing OpenStreetMap data needs the osm extra ({err.name} is missing): pip install 'swarmjax[osm]'"
        ) from None
    return osmnx


# --------------------------------------------------------------------------------------------
# Reading a file with pyosmium and writing the two XML files osmnx reads.


@dataclasses.dataclass
class _Extract:
    nodes: dict[int, tuple[float, float]]  # id -> (lat, lon)
    streets: list[tuple[list[int], dict[str, str]]]
    building_ways: dict[int, tuple[list[int], dict[str, str]]]
    building_relations: list[tuple[int, list[tuple[int, str]], dict[str, str]]]
    part_ways: dict[int, list[int]]  # ways referenced by building multipolygons


def _read_extract(path: Path, opts: ImportOptions) -> _Extract:
    import osmium

    north, south, east, west = opts.bbox if opts.bbox else (90.0, -90.0, 180.0, -180.0)
    streets = parse_filter(network_filter(opts.network))
    ex = _Extract({}, [], {}, [], {})
    all_way_nodes: dict[int, list[int]] = {}

    class Handler(osmium.SimpleHandler):
        def node(self, n):
            if n.location.valid():
                lat, lon = n.location.lat, n.location.lon
                if south <= lat <= north and west <= lon <= east:
                    ex.nodes[n.id] = (lat, lon)

        def way(self, w):
            refs = [nd.ref for nd in w.nodes]
            tags = {t.k: t.v for t in w.tags}
            all_way_nodes[w.id] = refs
            if keeps_way(streets, tags):
                ex.streets.append((refs, tags))
            elif "building" in tags:
                ex.building_ways[w.id] = (refs, tags)

        def relation(self, r):
            tags = {t.k: t.v for t in r.tags}
            if tags.get("type") == "multipolygon" and "building" in tags:
                members = [(m.ref, m.role) for m in r.members if m.type == "w"]
                ex.building_relations.append((r.id, members, tags))

    try:
        Handler().apply_file(str(path), locations=False)
    except RuntimeError as err:
        raise SwarmjaxError(f"{str(path)!r} is not a readable OSM file (.osm or .osm.pbf): {err}") from None
    for _, members, _ in ex.building_relations:
        for ref, _role in members:
            if ref in all_way_nodes:
                ex.part_ways[ref] = all_way_nodes[ref]
    return ex


def split_at_missing(refs: list[int], present) -> list[list[int]]:
    """Split a way's node list into the runs of >= 2 consecutive nodes that are ``present``."""
    runs, run = [], []
    for ref in refs:
        if ref in present:
            run.append(ref)
        else:
            if len(run) >= 2:
                runs.append(run)
            run = []
    if len(run) >= 2:
        runs.append(run)
    return runs


def _xml_way(way_id: int, refs: list[int], tags: dict[str, str]) -> str:
    nds = "".join(f'<nd ref="{r}"/>' for r in refs)
    tg = "".join(f"<tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items())
    return f'<way id="{way_id}" version="1">{nds}{tg}</way>\n'


def _write_xml(path: Path, nodes: dict[int, tuple[float, float]], body: list[str]) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="swarmjax">\n')
        for nid, (lat, lon) in nodes.items():
            f.write(f'<node id="{nid}" version="1" lat="{lat:.7f}" lon="{lon:.7f}"/>\n')
        f.writelines(body)
        f.write("</osm>\n")


def _write_streets(ex: _Extract, path: Path) -> int:
    """Write the (split) street ways; returns how many pieces were written."""
    body, used = [], set()
    next_id = 1
    for refs, tags in ex.streets:
        for run in split_at_missing(refs, ex.nodes):
            body.append(_xml_way(next_id, run, tags))
            used.update(run)
            next_id += 1
    _write_xml(path, {n: ex.nodes[n] for n in used}, body)
    return len(body)


def _write_buildings(ex: _Extract, path: Path) -> int:
    """Write complete building ways and multipolygons; returns how many buildings were written."""
    complete = lambda refs: len(refs) >= 4 and all(r in ex.nodes for r in refs)  # noqa: E731
    body, used, count = [], set(), 0
    for wid, (refs, tags) in ex.building_ways.items():
        if complete(refs):
            body.append(_xml_way(wid, refs, tags))
            used.update(refs)
            count += 1
    for rid, members, tags in ex.building_relations:
        ways = [(ref, role) for ref, role in members if ref in ex.part_ways]
        if not ways or len(ways) != len(members) or not all(complete(ex.part_ways[r]) for r, _ in ways):
            continue
        for ref, _ in ways:
            if ref not in ex.building_ways:
                body.append(_xml_way(ref, ex.part_ways[ref], {}))
            used.update(ex.part_ways[ref])
        mem = "".join(f'<member type="way" ref="{r}" role={quoteattr(role)}/>' for r, role in ways)
        tg = "".join(f"<tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items())
        body.append(f'<relation id="{rid}" version="1">{mem}{tg}</relation>\n')
        count += 1
    _write_xml(path, {n: ex.nodes[n] for n in used}, body)
    return count


# --------------------------------------------------------------------------------------------
# From osmnx objects to the compiled map.


def _floors(tags: dict) -> float:
    def number(value) -> float | None:
        try:
            v = float(str(value).split(";")[0].replace("m", "").strip())
        except (TypeError, ValueError):
            return None
        return v if math.isfinite(v) and v > 0 else None

    levels = number(tags.get("building:levels"))
    if levels is not None:
        return max(1.0, round(levels))
    height = number(tags.get("height"))
    if height is not None:
        return max(1.0, round(height / FLOOR_HEIGHT_M))
    return DEFAULT_FLOORS


def _buildings_from_gdf(gdf, crs) -> list[Building]:
    import osmnx as ox

    if gdf is None or len(gdf) == 0:
        return []
    gdf = gdf[gdf.geometry.geom_type.isin(["Polygon", "MultiPolygon"])]
    if len(gdf) == 0:
        return []
    projected = ox.projection.project_gdf(gdf, to_crs=crs)
    out = []
    for (_, row), geom in zip(gdf.iterrows(), projected.geometry):
        tags = {k: row[k] for k in ("building:levels", "height", "name") if k in row.index and _present(row[k])}
        c = geom.centroid
        out.append(
            Building(
                x=float(c.x),
                y=float(c.y),
                area=float(geom.area),
                perimeter=float(geom.length),
                floors=_floors(tags),
                name=str(tags.get("name", "")),
            )
        )
    return out


def _present(value) -> bool:
    return value is not None and not (isinstance(value, float) and math.isnan(value))


def _street_digraph(multigraph, oneway: bool) -> nx.DiGraph:
    """Collapse osmnx's MultiDiGraph to a DiGraph keeping the shortest parallel street; unless
    ``oneway``, every street is made two-way."""
    g = nx.DiGraph()
    for u, data in multigraph.nodes(data=True):
        g.add_node(u, x=float(data["x"]), y=float(data["y"]))
    for u, v, data in multigraph.edges(data=True):
        if u == v:
            continue
        length = float(data.get("length", 0.0))
        for a, b in ((u, v),) if oneway else ((u, v), (v, u)):
            if not g.has_edge(a, b) or g[a][b]["length"] > length:
                g.add_edge(a, b, length=length)
    return g


def _wider_network(opts: ImportOptions) -> str:
    """What to try when the ways kept are too few: a hint naming the ``--network`` flag."""
    if opts.network == "all":
        return ""
    return f", or keep footways, paths and service roads too: --network all (ImportOptions.network; now {opts.network})"


def _strong_core(g: nx.DiGraph, opts: ImportOptions) -> nx.DiGraph:
    if g.number_of_nodes() == 0:
        raise SwarmjaxError(f"the area has no streets of the {opts.network!r} network{_wider_network(opts)}")
    core = max(nx.strongly_connected_components(g), key=len)
    if len(core) < max(2, opts.min_component_fraction * g.number_of_nodes()):
        raise SwarmjaxError(
            f"the street graph falls apart: its largest strongly connected piece has only {len(core)} of "
            f"{g.number_of_nodes()} nodes; import a larger or better-connected area{_wider_network(opts)}"
        )
    return g.subgraph(core).copy()


def _finish(multigraph, buildings_gdf, opts: ImportOptions, *, name: str, source: str) -> tuple[CityMap, MapInfo]:
    import osmnx as ox

    projected = ox.project_graph(multigraph)
    if opts.consolidate_m > 0 and projected.number_of_nodes() > 1:
        projected = ox.consolidate_intersections(projected, tolerance=opts.consolidate_m, rebuild_graph=True)
    crs = projected.graph["crs"]
    streets = _strong_core(_street_digraph(projected, opts.oneway), opts)
    buildings = [b for b in _buildings_from_gdf(buildings_gdf, crs) if b.area >= opts.min_area_m2]
    city, names = compile_city(
        streets,
        buildings,
        n_max=opts.n_max,
        b_max=opts.b_max,
        min_buildings=opts.min_buildings,
        max_entrance_m=opts.max_entrance_m,
    )
    xs = [d["x"] for _, d in streets.nodes(data=True)] + [b.x for b in buildings]
    ys = [d["y"] for _, d in streets.nodes(data=True)] + [b.y for b in buildings]
    info = MapInfo(
        name=name,
        source=source,
        crs=str(crs),
        attribution=ATTRIBUTION_OSM,
        building_names=names,
        origin=(float(np.min(xs)), float(np.min(ys))),
    )
    return city, info


def import_file(
    path: str | Path, opts: ImportOptions = ImportOptions(), *, name: str | None = None
) -> tuple[CityMap, MapInfo]:
    """Import a local ``.osm`` or ``.osm.pbf`` file (offline).

    Raises:
        SwarmjaxError: the file is missing, empty, truncated or not OSM; it has no streets or too
            few buildings; or its street graph falls apart.
    """
    ox = _require_osmnx()
    p = Path(path)
    if not p.is_file():
        raise SwarmjaxError(f"OSM file {str(p)!r} does not exist")
    if p.stat().st_size == 0:
        raise SwarmjaxError(f"OSM file {str(p)!r} is empty")
    ex = _read_extract(p, opts)
    if not ex.nodes:
        raise SwarmjaxError(f"{str(p)!r} holds no OSM nodes (inside the bounding box, if one was given)")
    with tempfile.TemporaryDirectory(prefix="swarmjax-osm-") as tmp:
        streets_xml, buildings_xml = Path(tmp, "streets.osm"), Path(tmp, "buildings.osm")
        if _write_streets(ex, streets_xml) == 0:
            raise SwarmjaxError(f"{str(p)!r} has no streets of the {opts.network!r} network{_wider_network(opts)}")
        n_buildings = _write_buildings(ex, buildings_xml)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                graph = ox.graph_from_xml(streets_xml, simplify=True, retain_all=True)
                gdf = ox.features_from_xml(buildings_xml, tags={"building": True}) if n_buildings else None
            except ox._errors.InsufficientResponseError:
                gdf = None
            except (ValueError, KeyError) as err:
                raise SwarmjaxError(f"osmnx could not build a street graph from {str(p)!r}: {err}") from None
    return _finish(graph, gdf, opts, name=name or p.name.split(".")[0], source=f"file {p.name}")


def import_place(place: str, opts: ImportOptions = ImportOptions()) -> tuple[CityMap, MapInfo]:
    """Import a named place (geocoded by Nominatim; needs internet)."""
    ox = _require_osmnx()
    streets = network_filter(opts.network)
    try:
        graph = ox.graph_from_place(place, custom_filter=streets, simplify=True, retain_all=True)
        gdf = ox.features_from_place(place, tags={"building": True})
    except Exception as err:  # noqa: BLE001 - network and geocoding failures have many types
        raise SwarmjaxError(f"could not download {place!r} from OpenStreetMap: {err}") from None
    return _finish(graph, gdf, opts, name=place, source=f"place {place!r}")


def import_bbox(
    bbox: tuple[float, float, float, float], opts: ImportOptions = ImportOptions()
) -> tuple[CityMap, MapInfo]:
    """Import a bounding box ``(north, south, east, west)`` in degrees (needs internet)."""
    ox = _require_osmnx()
    north, south, east, west = bbox
    if not (north > south and east > west):
        raise SwarmjaxError(f"bounding box {bbox} must have north > south and east > west")
    streets = network_filter(opts.network)
    try:
        graph = ox.graph_from_bbox((west, south, east, north), custom_filter=streets, simplify=True, retain_all=True)
        gdf = ox.features_from_bbox((west, south, east, north), tags={"building": True})
    except Exception as err:  # noqa: BLE001 - network failures have many types
        raise SwarmjaxError(f"could not download bounding box {bbox} from OpenStreetMap: {err}") from None
    return _finish(graph, gdf, opts, name=f"bbox {bbox}", source=f"bbox {bbox}")
