"""Multi-head-attention pointer decoder (paper §4.C; the attention model of Kool et al. 2019).

The context vector is the query and the building embeddings are keys and values. A multi-head
attention "glimpse" over the real buildings refines the query; its single-head compatibility with a
second projection of the buildings, clipped by ``C tanh(.)``, gives one logit per building slot.

The decoder computes exactly that model, with its parameters (``query``, ``key``, ``value``,
``combine``, ``pointer``, shaped and initialised as ``nn.DenseGeneral`` would), in another order:
instead of projecting every building into key, value and pointer space, it projects the query back
into building space (``q Wk^T``, ``g Wp^T``) and pools the buildings before projecting the values
(``(a F) Wv``). The projections are linear and bias-free, so this is the same function. What grows
with the number of buildings ``B`` is then ``n H`` multiply-adds per building and projection
instead of ``n h``: at the quick preset's sizes (``B = 10``, ``n = h = 32``, 4 heads) a decoder does
a third of the multiply-adds of the plain order, the whole network about 30 % fewer
(``swarmjax bench train`` times the update). ``tests/test_policy.py`` checks it against the model
computed the plain way.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

#: Logit given to impossible choices. Finite (not ``-inf``) so that ``p log p`` and gradients stay
#: finite; after ``softmax`` its probability underflows to exactly zero.
MASKED_LOGIT = -1e9


class _Kernel(nn.Module):
    """A bias-free projection's weights, ``f32[*shape]``, initialised as ``nn.DenseGeneral`` would
    (LeCun normal, the first axis the fan-in; its standard deviation times ``scale``), for a decoder
    that contracts them in its own order."""

    shape: tuple[int, ...]
    scale: float = 1.0

    @nn.compact
    def __call__(self) -> jnp.ndarray:
        flat = (self.shape[0], int(np.prod(self.shape[1:])))
        init = nn.initializers.variance_scaling(self.scale**2, "fan_in", "truncated_normal")
        return self.param("kernel", lambda key, shape: init(key, flat).reshape(shape), self.shape)


class AttentionDecoder(nn.Module):
    """One decoder: context and building embeddings to building logits.

    Attributes:
        width: embedding length ``h`` (must be divisible by ``heads``).
        heads: attention heads (the paper uses 8).
        clip: tanh clipping ``C`` of the logits (the paper uses 10).
        pointer_init_scale: the pointer projection's initial weights relative to LeCun normal.
            Small values start the policy near uniform over the valid actions (at 1 the quick
            network's first policy has about half the maximum entropy).
    """

    width: int = 128
    heads: int = 8
    clip: float = 10.0
    pointer_init_scale: float = 1.0

    @nn.compact
    def __call__(self, context: jnp.ndarray, nodes: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
        """Logits over building slots.

        Args:
            context: ``f32[..., C]`` query (the ``6h`` context).
            nodes: ``f32[..., B, n]`` building embeddings.
            mask: ``bool[..., B]`` slots the glimpse may attend to (real buildings).

        Returns:
            ``f32[..., B]`` logits in ``[-C, C]``; slots outside ``mask`` are not masked here (the
            action mask is applied by the caller, per path class).
        """
        if self.width % self.heads:
            raise ValueError(f"width {self.width} is not divisible by heads {self.heads}")
        head_dim = self.width // self.heads
        n = nodes.shape[-1]
        w_query = _Kernel((context.shape[-1], self.heads, head_dim), name="query")()
        w_key = _Kernel((n, self.heads, head_dim), name="key")()
        w_value = _Kernel((n, self.heads, head_dim), name="value")()
        w_pointer = _Kernel((n, self.width), self.pointer_init_scale, name="pointer")()
        q = jnp.einsum("...c,chd->...hd", context, w_query)
        # q . (F Wk) = F . (Wk q): the query meets the buildings in their own space.
        q_in_nodes = jnp.einsum("...hd,nhd->...hn", q, w_key) / jnp.sqrt(head_dim)
        compat = jnp.einsum("...hn,...bn->...hb", q_in_nodes, nodes)
        compat = jnp.where(mask[..., None, :], compat, MASKED_LOGIT)
        # A graph with no real building attends to nothing (all weights zero) instead of uniformly
        # to padding.
        attn = jax.nn.softmax(compat, axis=-1) * mask[..., None, :].any(-1, keepdims=True)
        # a (F Wv) = (a F) Wv: pool the buildings, then project once per head.
        pooled = jnp.einsum("...hb,...bn->...hn", attn, nodes)
        heads = jnp.einsum("...hn,nhd->...hd", pooled, w_value)
        glimpse = nn.DenseGeneral(self.width, axis=(-2, -1), name="combine")(heads)  # [..., h]
        glimpse_in_nodes = jnp.einsum("...k,nk->...n", glimpse, w_pointer) / jnp.sqrt(self.width)
        scores = jnp.einsum("...n,...bn->...b", glimpse_in_nodes, nodes)
        return self.clip * jnp.tanh(scores)
