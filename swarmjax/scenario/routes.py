"""The three path classes and their all-pairs routes, computed by Floyd-Warshall inside ``jit``.

* aggressive (0): the shortest path on the whole street graph;
* normal (1): avoids streets that pass within the danger radius of hazards of level >= 2
  (bombs and the patrol routes of dynamic adversaries);
* cautious (2): avoids streets near any hazard (level >= 1, smoke included).

An avoided street is removed, not penalised, so a destination that cannot be reached on a class is
``inf`` away and the environment masks it out. Everything here is shape-static and pure, so a
batch of scenarios is one ``vmap``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

AGGRESSIVE, NORMAL, CAUTIOUS = 0, 1, 2
PATH_CLASSES = ("aggressive", "normal", "cautious")
N_PATH_CLASSES = 3


@struct.dataclass
class Routes:
    """All-pairs routes per path class.

    Attributes:
        dist: ``f32[3, N, N]`` shortest street distance in metres (``inf`` if unreachable).
        next_hop: ``i32[3, N, N]`` the node after ``i`` on a shortest path to ``j``; ``j`` for a
            direct street, ``i`` when ``i == j``, ``-1`` if unreachable.
    """

    dist: jnp.ndarray
    next_hop: jnp.ndarray


def floyd_warshall(weights: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """All-pairs shortest paths of a dense ``f32[N, N]`` weight matrix (``inf`` = no edge).

    Returns ``(dist, next_hop)`` as documented in :class:`Routes`. ``O(N^3)`` work in ``N``
    vectorised relaxations; ties keep the earlier path, so results are deterministic.
    """
    n = weights.shape[-1]
    idx = jnp.arange(n, dtype=jnp.int32)
    dist = weights.at[idx, idx].set(jnp.minimum(jnp.diagonal(weights), 0.0))
    nxt = jnp.where(jnp.isfinite(dist), idx[None, :], -1)
    nxt = nxt.at[idx, idx].set(idx)

    def relax(k, carry):
        d, h = carry
        through = d[:, k, None] + d[None, k, :]
        better = through < d
        return jnp.where(better, through, d), jnp.where(better, h[:, k, None], h)

    return jax.lax.fori_loop(0, n, relax, (dist, nxt))


def segment_point_distance(a: jnp.ndarray, b: jnp.ndarray, p: jnp.ndarray) -> jnp.ndarray:
    """Distance from point ``p`` to the segment ``a``-``b`` (coordinates on a trailing axis of size 2,
    broadcasting over the leading axes).

    Written out per coordinate: XLA's CPU backend turns a norm or a sum over a trailing axis of size 2
    into a reduction kernel, which in the simulator's tick cost ~40 % of the tick
    (``swarmjax bench env`` times the tick).
    """
    (ax, ay), (bx, by), (px, py) = (a[..., 0], a[..., 1]), (b[..., 0], b[..., 1]), (p[..., 0], p[..., 1])
    abx, aby = bx - ax, by - ay
    t = jnp.clip(((px - ax) * abx + (py - ay) * aby) / jnp.maximum(abx * abx + aby * aby, 1e-9), 0.0, 1.0)
    dx, dy = px - (ax + t * abx), py - (ay + t * aby)
    return jnp.sqrt(dx * dx + dy * dy)


def path_class_weights(
    edge_len: jnp.ndarray,
    node_xy: jnp.ndarray,
    hazard_xy: jnp.ndarray,
    hazard_radius: jnp.ndarray,
    hazard_level: jnp.ndarray,
) -> jnp.ndarray:
    """Edge weights ``f32[3, N, N]`` of the three path classes.

    Args:
        edge_len: ``f32[N, N]`` street lengths (``inf`` = no street).
        node_xy: ``f32[N, 2]`` node positions.
        hazard_xy: ``f32[H, 2]`` hazard points (adversary positions, patrol waypoints).
        hazard_radius: ``f32[H]`` danger radius of each point.
        hazard_level: ``i32[H]`` 0 = inactive slot, 1 = avoided by cautious only, 2 = avoided by
            normal and cautious.
    """
    a = node_xy[:, None, None, :]
    b = node_xy[None, :, None, :]
    d = segment_point_distance(a, b, hazard_xy[None, None, :, :])  # [N, N, H]
    near = d < hazard_radius[None, None, :]
    near_any = jnp.any(near & (hazard_level >= 1), axis=-1)
    near_danger = jnp.any(near & (hazard_level >= 2), axis=-1)
    diag = jnp.eye(edge_len.shape[0], dtype=bool)
    normal = jnp.where(near_danger & ~diag, jnp.inf, edge_len)
    cautious = jnp.where(near_any & ~diag, jnp.inf, edge_len)
    return jnp.stack([edge_len, normal, cautious])


def compute_routes(
    edge_len: jnp.ndarray,
    node_xy: jnp.ndarray,
    hazard_xy: jnp.ndarray,
    hazard_radius: jnp.ndarray,
    hazard_level: jnp.ndarray,
) -> Routes:
    """Routes of the three path classes; see :func:`path_class_weights` for the arguments."""
    w = path_class_weights(edge_len, node_xy, hazard_xy, hazard_radius, hazard_level)
    dist, nxt = jax.vmap(floyd_warshall)(w)
    return Routes(dist=dist, next_hop=nxt)


def path_nodes(next_hop, source: int, target: int) -> list[int]:
    """The node sequence from ``source`` to ``target`` following a host-side ``next_hop[N, N]``.

    For rendering and tests; returns ``[]`` if ``target`` is unreachable.
    """
    import numpy as np

    nh = np.asarray(next_hop)
    if nh[source, target] < 0:
        return []
    path = [int(source)]
    while path[-1] != target and len(path) <= nh.shape[0]:
        path.append(int(nh[path[-1], target]))
    return path
