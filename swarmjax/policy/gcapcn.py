"""Graph Capsule Convolutional Network encoder (GCAPCN; Verma & Zhang 2018, paper §4.A).

One encoder turns a padded graph (node features, weighted adjacency, node mask) into node
embeddings. Per capsule layer it builds, for statistical moments ``p = 1..P`` (elementwise powers
of the features) and Laplacian powers ``k = 0..K`` of ``L = D - Omega``, the filtered features
``L^k F^p``, concatenates the ``P (K + 1)`` capsules, projects them back to the width and applies
``tanh``. A final projection plus the residual ``F0 = linear(X)`` gives the output.

Padding: padded slots have their rows and columns of ``Omega`` zeroed, so they neither receive nor
send messages through ``L``, and their outputs are zeroed. The encoder is therefore equivariant
under any permutation of the node order (padded slots included), and what it computes for real
nodes does not depend on what the padded slots hold.
"""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp

from swarmjax.policy.dense import Dense


def laplacian(adj: jnp.ndarray, mask: jnp.ndarray, normalized: bool = False) -> jnp.ndarray:
    """Graph Laplacian ``L = D - Omega`` of the real nodes, or ``D^-1/2 L D^-1/2``.

    Args:
        adj: ``f32[..., N, N]`` weighted adjacency ``Omega``.
        mask: ``bool[..., N]`` real nodes.
        normalized: the symmetric normalised Laplacian, whose eigenvalues lie in ``[0, 2]``
            whatever the degrees; an isolated node's row stays zero, as in ``L``.

    Returns:
        ``f32[..., N, N]``; rows and columns of padded nodes are zero.
    """
    m = mask.astype(adj.dtype)
    omega = adj * m[..., :, None] * m[..., None, :]
    degree = omega.sum(axis=-1)
    lap = jnp.eye(adj.shape[-1], dtype=adj.dtype) * degree[..., :, None] - omega
    if not normalized:
        return lap
    inv_sqrt = jnp.where(degree > 0, 1.0 / jnp.sqrt(jnp.where(degree > 0, degree, 1.0)), 0.0)
    return inv_sqrt[..., :, None] * lap * inv_sqrt[..., None, :]


class GCAPCN(nn.Module):
    """GCAPCN node encoder.

    Attributes:
        width: embedding length ``h``.
        moments: highest statistical moment ``P`` (the authors use 3-4).
        hops: highest Laplacian power ``K`` (the authors use 2-3).
        layers: number of capsule layers (the authors use 1-2).
        normalized: filter with the normalised Laplacian (:func:`laplacian`).
    """

    width: int = 128
    moments: int = 3
    hops: int = 2
    layers: int = 1
    normalized: bool = False

    @nn.compact
    def __call__(self, x: jnp.ndarray, adj: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
        """Embed the nodes of a graph.

        Args:
            x: ``f32[..., N, F]`` node features.
            adj: ``f32[..., N, N]`` weighted adjacency.
            mask: ``bool[..., N]`` real nodes.

        Returns:
            ``f32[..., N, h]`` node embeddings, zero on padded nodes.
        """
        keep = mask[..., None].astype(x.dtype)
        lap = laplacian(adj, mask, self.normalized)
        f0 = Dense(self.width, name="embed")(x) * keep
        f = f0
        for layer in range(self.layers):
            capsules = []
            for p in range(1, self.moments + 1):
                filtered = f**p
                for _ in range(self.hops + 1):
                    capsules.append(filtered)
                    filtered = lap @ filtered
            # Capsules are (N, h) blocks; concatenating along features keeps nodes independent of
            # each other except through L, which is what makes the layer permutation-equivariant.
            f = jnp.tanh(Dense(self.width, name=f"capsule_{layer}")(jnp.concatenate(capsules, -1))) * keep
        return (Dense(self.width, name="out")(f) + f0) * keep


def masked_mean(f: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """Mean of node embeddings over real nodes.

    Args:
        f: ``f32[..., N, h]``.
        mask: ``bool[..., N]``.

    Returns:
        ``f32[..., h]``; zero for a graph with no real node (e.g. no active adversary).
    """
    m = mask.astype(f.dtype)
    return (f * m[..., None]).sum(-2) / jnp.maximum(m.sum(-1, keepdims=True), 1.0)
