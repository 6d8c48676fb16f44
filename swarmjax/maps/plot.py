"""Drawing a compiled map: streets, buildings sized by footprint and shaded by floors, the depot."""

from __future__ import annotations

import numpy as np

from swarmjax.maps.citymap import CityMap, MapInfo, to_numpy


def draw_map(ax, city: CityMap, info: MapInfo | None = None, *, label_buildings: bool = False) -> None:
    """Draw ``city`` on a matplotlib axis in metres, north up."""
    a = to_numpy(city)
    xy, e = a["node_xy"], a["edge_len"]
    i, j = np.nonzero(np.isfinite(e) & ~np.eye(len(e), dtype=bool))
    segments = np.stack([xy[i], xy[j]], axis=1)
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(segments, colors="#9aa0a6", linewidths=1.2, zorder=1))
    nm = a["node_mask"]
    ax.scatter(xy[nm, 0], xy[nm, 1], s=4, c="#5f6368", zorder=2)
    bm = a["bld_mask"]
    side = np.sqrt(a["bld_area"][bm])
    sc = ax.scatter(
        a["bld_xy"][bm, 0], a["bld_xy"][bm, 1], s=np.clip(side, 4, 60) ** 1.3 / 2, marker="s",
        c=a["bld_floors"][bm], cmap="copper_r", alpha=0.75, edgecolors="k", linewidths=0.3, zorder=3,
    )
    d = int(a["depot"])
    ax.scatter([xy[d, 0]], [xy[d, 1]], marker="*", s=260, c="tab:blue", edgecolors="k", zorder=5, label="depot")
    if label_buildings and info is not None:
        for k in np.flatnonzero(bm):
            if info.building_names and info.building_names[k]:
                ax.annotate(info.building_names[k], a["bld_xy"][k], fontsize=5, alpha=0.7)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return sc


def plot_map(city: CityMap, info: MapInfo, *, ax=None):
    """A readable picture of the map (title, counts, attribution) on ``ax`` if given, else on a new
    figure; returns the figure."""
    from swarmjax.figures import panels

    w, h = (float(v) for v in np.asarray(city.extent))
    fig, ax = panels(ax, figsize=(7, 7 * min(1.6, max(0.6, h / w))))
    sc = draw_map(ax, city, info)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="floors")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{info.name}: {city.n_nodes} street nodes, {city.n_buildings} buildings")
    fig.text(0.01, 0.005, info.attribution, fontsize=6, alpha=0.8)
    return fig
