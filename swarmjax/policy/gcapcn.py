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

A capsule layer computes that model with its parameters (``capsule_<layer>``: kernel and bias
shaped and initialised as ``nn.Dense`` over the ``P (K + 1) h`` concatenated capsules) in another
order. The projection of the concatenation is a sum of blocks, ``sum_pk (L^k F^p) W_pk``, and
``L^k`` commutes out of each: ``sum_k L^k G_k`` with ``G_k = sum_p F^p W_pk``, evaluated as
``G_0 + L (G_1 + L (G_2 + ...))``. The multiply-adds of the projection are the same; the Laplacian
products fall from ``P K`` to ``K`` per layer and the ``P (K + 1) h`` wide concatenation to ``P h``.
``swarmjax bench train`` times the update it is part of; ``tests/test_policy.py`` checks it against
the capsules computed and concatenated the plain way.
"""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp

from swarmjax.policy.dense import Dense, project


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
            f = jnp.tanh(_Capsules(self.width, self.moments, self.hops, name=f"capsule_{layer}")(f, lap)) * keep
        return (Dense(self.width, name="out")(f) + f0) * keep


class _Capsules(nn.Module):
    """The projection of one layer's capsules ``L^k F^p`` (``p = 1..P``, ``k = 0..K``, concatenated
    p-major), computed in Horner form in ``L`` (module docstring); ``nn.Dense``'s parameters."""

    width: int
    moments: int
    hops: int

    @nn.compact
    def __call__(self, f: jnp.ndarray, lap: jnp.ndarray) -> jnp.ndarray:
        h, n_p, n_k = self.width, self.moments, self.hops + 1
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (n_p * n_k * h, h))
        bias = self.param("bias", nn.initializers.zeros, (h,))
        # Row block (p, k) of the kernel is W_pk; laid out [p h, k h], one product gives every G_k.
        w = kernel.reshape(n_p, n_k, h, h).transpose(0, 2, 1, 3).reshape(n_p * h, n_k * h)
        g = project(jnp.concatenate([f**p for p in range(1, n_p + 1)], -1), w)  # [..., N, K+1 blocks of h]
        out = g[..., (n_k - 1) * h :]
        for k in range(n_k - 2, -1, -1):
            # Nodes meet only through L here, which keeps the layer permutation-equivariant.
            out = g[..., k * h : (k + 1) * h] + lap @ out
        return out + bias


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
