"""A seeded procedural city: jittered grid streets with random gaps and buildings in the blocks.

For tests and domain randomisation. The same ``seed`` always gives the same map.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from swarmjax.maps.citymap import CityMap, MapInfo
from swarmjax.maps.compile import Building, compile_city, largest_strongly_connected


def procedural_city(
    seed: int = 0,
    *,
    blocks: tuple[int, int] = (6, 6),
    block_m: float = 120.0,
    jitter: float = 0.15,
    drop_streets: float = 0.15,
    buildings_per_block: tuple[int, int] = (0, 2),
    n_max: int | None = None,
    b_max: int | None = None,
) -> tuple[CityMap, MapInfo]:
    """Generate a city of ``blocks[0] x blocks[1]`` blocks of about ``block_m`` metres.

    Streets are two-way; a fraction ``drop_streets`` of them is removed (the largest strongly
    connected component is kept). Each block holds a random number of buildings in
    ``buildings_per_block`` (inclusive), with 1-12 floors.
    """
    rng = np.random.default_rng(seed)
    nx_, ny_ = blocks[0] + 1, blocks[1] + 1
    g = nx.DiGraph()
    for i in range(nx_):
        for j in range(ny_):
            x, y = (np.array([i, j]) + rng.uniform(-jitter, jitter, 2)) * block_m
            g.add_node(i * ny_ + j, x=float(x), y=float(y))
    for i in range(nx_):
        for j in range(ny_):
            for di, dj in ((1, 0), (0, 1)):
                a, b = i + di, j + dj
                if a < nx_ and b < ny_ and rng.random() >= drop_streets:
                    u, v = i * ny_ + j, a * ny_ + b
                    length = float(np.hypot(g.nodes[u]["x"] - g.nodes[v]["x"], g.nodes[u]["y"] - g.nodes[v]["y"]))
                    g.add_edge(u, v, length=length)
                    g.add_edge(v, u, length=length)
    g = largest_strongly_connected(g)

    buildings = []
    lo, hi = buildings_per_block
    for i in range(blocks[0]):
        for j in range(blocks[1]):
            for _ in range(int(rng.integers(lo, hi + 1))):
                w, h = rng.uniform(0.15, 0.4, 2) * block_m
                cx, cy = (np.array([i, j]) + rng.uniform(0.3, 0.7, 2)) * block_m
                buildings.append(
                    Building(
                        x=float(cx),
                        y=float(cy),
                        area=float(w * h),
                        perimeter=float(2 * (w + h)),
                        floors=float(rng.integers(1, 13)),
                        name=f"block {i},{j} #{len(buildings)}",
                    )
                )
    city, names = compile_city(g, buildings, n_max=n_max, b_max=b_max, min_buildings=1)
    info = MapInfo(
        name=f"procedural-{seed}",
        source=f"swarmjax.maps.procedural_city(seed={seed}, blocks={blocks})",
        crs="local metres",
        attribution="procedurally generated",
        building_names=names,
    )
    return city, info
