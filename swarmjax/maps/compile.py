"""Compile a street graph and its buildings into a padded :class:`~swarmjax.maps.citymap.CityMap`.

This is the one place where host-side geometry (networkx graphs, building tables) becomes tensors;
the OSM importer and the procedural generator both end here, so every map obeys the same checks.
"""

from __future__ import annotations

import dataclasses
import math

import networkx as nx
import numpy as np

from swarmjax.errors import SwarmjaxError
from swarmjax.maps.citymap import CityMap, from_numpy, validate_map


@dataclasses.dataclass(frozen=True)
class Building:
    """One building footprint, in the map's metric frame."""

    x: float
    y: float
    area: float
    perimeter: float
    floors: float
    name: str = ""


def padded_size(n: int, multiple: int = 32) -> int:
    """The padded slot count for ``n`` real entities: the next multiple of ``multiple``."""
    return max(multiple, int(math.ceil(n / multiple)) * multiple)


def largest_strongly_connected(graph: nx.DiGraph) -> nx.DiGraph:
    """The largest strongly connected component, so every node can reach every other."""
    if graph.number_of_nodes() == 0:
        raise SwarmjaxError("the street graph is empty")
    comp = max(nx.strongly_connected_components(graph), key=len)
    return graph.subgraph(comp).copy()


def compile_city(
    graph: nx.DiGraph,
    buildings: list[Building],
    *,
    depot_xy: tuple[float, float] | None = None,
    n_max: int | None = None,
    b_max: int | None = None,
    min_buildings: int = 1,
    max_entrance_m: float = math.inf,
) -> tuple[CityMap, tuple[str, ...]]:
    """Turn a metric street graph and buildings into a padded map.

    Args:
        graph: directed street graph; nodes carry ``x`` and ``y`` in metres, edges ``length`` in
            metres (the shortest parallel edge is kept). It must be strongly connected: take
            :func:`largest_strongly_connected` first.
        buildings: footprints; those whose entrance would be farther than ``max_entrance_m`` from
            every street node are dropped.
        depot_xy: where to put the depot (nearest node); default the node nearest the centroid.
        n_max, b_max: padded sizes; default :func:`padded_size` of the counts.
        min_buildings: fewer buildings than this is an error (scenarios need suspect slots).

    Returns:
        The map and the building names (aligned with the building slots).
    """
    if graph.number_of_nodes() < 2:
        raise SwarmjaxError("the street graph has fewer than 2 nodes")
    if not nx.is_strongly_connected(graph):
        raise SwarmjaxError(
            "the street graph falls apart into several pieces; keep its largest strongly connected component"
        )
    nodes = sorted(graph.nodes)
    index = {u: i for i, u in enumerate(nodes)}
    xy = np.array([[graph.nodes[u]["x"], graph.nodes[u]["y"]] for u in nodes], dtype=np.float64)
    if not np.isfinite(xy).all():
        raise SwarmjaxError("a street node has no finite position")
    n = len(nodes)
    n_max = n_max or padded_size(n)
    if n > n_max:
        raise SwarmjaxError(f"the street graph has {n} nodes, more than n_max={n_max}")

    # Entrances are the nearest street node; buildings far from every street are not reachable.
    kept: list[tuple[Building, int]] = []
    for b in buildings:
        d = np.hypot(xy[:, 0] - b.x, xy[:, 1] - b.y)
        j = int(np.argmin(d))
        if d[j] <= max_entrance_m and b.area > 0 and b.perimeter > 0:
            kept.append((b, j))
    if len(kept) < min_buildings:
        raise SwarmjaxError(
            f"the map has {len(kept)} usable buildings, fewer than the {min_buildings} the scenarios need; "
            "import a larger area"
        )
    b_count = len(kept)
    b_max = b_max or padded_size(b_count, 16)
    if b_count > b_max:
        kept = sorted(kept, key=lambda kb: -kb[0].area)[:b_max]
        b_count = b_max

    lo = np.minimum(xy.min(axis=0), np.array([[b.x, b.y] for b, _ in kept]).min(axis=0))
    hi = np.maximum(xy.max(axis=0), np.array([[b.x, b.y] for b, _ in kept]).max(axis=0))
    xy = xy - lo

    edge = np.full((n_max, n_max), np.inf, dtype=np.float64)
    for u, v, data in graph.edges(data=True):
        i, j = index[u], index[v]
        if i == j:
            continue
        length = float(data.get("length", np.hypot(*(xy[i] - xy[j]))))
        # Zero-length edges appear where OSM nodes coincide; keep them traversable but positive.
        edge[i, j] = min(edge[i, j], max(length, 0.1))
    edge[np.arange(n), np.arange(n)] = 0.0

    if depot_xy is None:
        centre = xy[:n].mean(axis=0)
    else:
        centre = np.asarray(depot_xy, dtype=np.float64) - lo
    depot = int(np.argmin(np.hypot(*(xy[:n] - centre).T)))

    node_xy = np.zeros((n_max, 2))
    node_xy[:n] = xy
    node_mask = np.zeros(n_max, bool)
    node_mask[:n] = True
    bld = np.zeros((b_max, 2))
    area = np.zeros(b_max)
    perim = np.zeros(b_max)
    floors = np.ones(b_max)
    ent = np.zeros(b_max, np.int32)
    bmask = np.zeros(b_max, bool)
    names = []
    for k, (b, j) in enumerate(kept):
        bld[k] = (b.x - lo[0], b.y - lo[1])
        area[k], perim[k], floors[k], ent[k] = b.area, b.perimeter, max(1.0, b.floors), j
        bmask[k] = True
        names.append(b.name)
    names += [""] * (b_max - b_count)
    city = from_numpy(
        dict(
            node_xy=node_xy,
            node_mask=node_mask,
            edge_len=edge,
            bld_xy=bld,
            bld_area=area,
            bld_perimeter=perim,
            bld_floors=floors,
            bld_entrance=ent,
            bld_mask=bmask,
            depot=np.int32(depot),
            extent=np.maximum(hi - lo, 1.0),
        )
    )
    validate_map(city)
    return city, tuple(names)
