"""Floyd-Warshall and the three path classes: against networkx, jit vs eager, no retracing."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import networkx as nx
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.routes import (
    AGGRESSIVE,
    CAUTIOUS,
    NORMAL,
    compute_routes,
    floyd_warshall,
    path_nodes,
    segment_point_distance,
)

N_PAD = 12
_fw_jit = jax.jit(floyd_warshall)


@st.composite
def padded_digraphs(draw):
    """A random directed graph on n <= N_PAD nodes, as a padded weight matrix."""
    n = draw(st.integers(2, N_PAD))
    mask = draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n))
    weights = draw(st.lists(st.floats(0.5, 100.0), min_size=n * n, max_size=n * n))
    w = np.full((N_PAD, N_PAD), np.inf, np.float32)
    for k, (m, x) in enumerate(zip(mask, weights)):
        i, j = divmod(k, n)
        if m and i != j:
            w[i, j] = x
    w[np.arange(n), np.arange(n)] = 0.0
    return n, w


@settings(max_examples=60, deadline=None)
@given(padded_digraphs())
def test_floyd_warshall_matches_networkx(graph):
    n, w = graph
    dist, nxt = (np.asarray(a) for a in _fw_jit(jnp.asarray(w)))
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    for i, j in zip(*np.nonzero(np.isfinite(w[:n, :n]))):
        if i != j:
            g.add_edge(int(i), int(j), weight=float(w[i, j]))
    ref = dict(nx.all_pairs_dijkstra_path_length(g))
    for i in range(n):
        for j in range(n):
            if j in ref[i]:
                np.testing.assert_allclose(dist[i, j], ref[i][j], rtol=1e-5)
                # Following next hops walks a path whose length is the distance.
                path = path_nodes(nxt, i, j)
                assert path[0] == i and path[-1] == j
                np.testing.assert_allclose(sum(w[a, b] for a, b in zip(path, path[1:])), ref[i][j], rtol=1e-5)
            else:
                assert np.isinf(dist[i, j]) and nxt[i, j] == -1
    # Padded slots stay unreachable.
    assert np.isinf(dist[n:, :n]).all() and (nxt[:n, n:] == -1).all()


def _hazards(seed: int):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 700, (4, 2)).astype(np.float32)
    radius = rng.uniform(40, 90, 4).astype(np.float32)
    level = np.array([2, 1, 2, 0], np.int32)  # bomb, smoke, dynamic, inactive slot
    return jnp.asarray(xy), jnp.asarray(radius), jnp.asarray(level)


def test_path_classes_avoid_their_hazards():
    city, _ = procedural_city(0)
    hz = _hazards(1)
    routes = jax.jit(compute_routes)(city.edge_len, city.node_xy, *hz)
    xy = np.asarray(city.node_xy)
    hxy, hr, hl = (np.asarray(a) for a in hz)
    dist = np.asarray(routes.dist)
    n = city.n_nodes
    # Restricting the graph can only lengthen routes.
    assert (dist[NORMAL][:n, :n] >= dist[AGGRESSIVE][:n, :n] - 1e-3).all()
    assert (dist[CAUTIOUS][:n, :n] >= dist[NORMAL][:n, :n] - 1e-3).all()
    for cls, min_level in ((NORMAL, 2), (CAUTIOUS, 1)):
        for i in range(n):
            for j in range(n):
                path = path_nodes(routes.next_hop[cls], i, j)
                for a, b in zip(path, path[1:]):
                    d = np.asarray(segment_point_distance(xy[a], xy[b], hxy))
                    assert not np.any((d < hr) & (hl >= min_level)), (cls, a, b)


def test_jit_equals_eager_and_vmaps_over_scenarios():
    city, _ = procedural_city(0)
    hz = _hazards(2)
    eager = compute_routes(city.edge_len, city.node_xy, *hz)
    jitted = jax.jit(compute_routes)(city.edge_len, city.node_xy, *hz)
    chex.assert_trees_all_close(eager, jitted)
    batch = [_hazards(s) for s in range(3)]
    stacked = jax.tree.map(lambda *a: jnp.stack(a), *batch)
    many = jax.vmap(compute_routes, in_axes=(None, None, 0, 0, 0))(city.edge_len, city.node_xy, *stacked)
    for k, h in enumerate(batch):
        one = compute_routes(city.edge_len, city.node_xy, *h)
        chex.assert_trees_all_close(jax.tree.map(lambda a: a[k], many), one)


def test_no_retracing_across_scenarios_and_same_size_maps():
    @jax.jit
    @chex.assert_max_traces(n=1)
    def routes(edge_len, node_xy, hxy, hr, hl):
        return compute_routes(edge_len, node_xy, hxy, hr, hl)

    for seed in range(3):
        city, _ = procedural_city(seed, n_max=64)
        jax.block_until_ready(routes(city.edge_len, city.node_xy, *_hazards(seed)))
