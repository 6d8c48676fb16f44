"""Multi-head-attention pointer decoder (paper §4.C; the attention model of Kool et al. 2019).

The context vector is the query and the building embeddings are keys and values. A multi-head
attention "glimpse" over the real buildings refines the query; its single-head compatibility with a
second projection of the buildings, clipped by ``C tanh(.)``, gives one logit per building slot.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

#: Logit given to impossible choices. Finite (not ``-inf``) so that ``p log p`` and gradients stay
#: finite; after ``softmax`` its probability underflows to exactly zero.
MASKED_LOGIT = -1e9


class AttentionDecoder(nn.Module):
    """One decoder: context and building embeddings to building logits.

    Attributes:
        width: embedding length ``h`` (must be divisible by ``heads``).
        heads: attention heads (the paper uses 8).
        clip: tanh clipping ``C`` of the logits (the paper uses 10).
    """

    width: int = 128
    heads: int = 8
    clip: float = 10.0

    @nn.compact
    def __call__(self, context: jnp.ndarray, nodes: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
        """Logits over building slots.

        Args:
            context: ``f32[..., C]`` query (the ``6h`` context).
            nodes: ``f32[..., B, h]`` building embeddings.
            mask: ``bool[..., B]`` slots the glimpse may attend to (real buildings).

        Returns:
            ``f32[..., B]`` logits in ``[-C, C]``; slots outside ``mask`` are not masked here (the
            action mask is applied by the caller, per path class).
        """
        if self.width % self.heads:
            raise ValueError(f"width {self.width} is not divisible by heads {self.heads}")
        head_dim = self.width // self.heads
        dense = lambda name: nn.DenseGeneral((self.heads, head_dim), use_bias=False, name=name)  # noqa: E731
        q = dense("query")(context)  # [..., H, d]
        k = dense("key")(nodes)  # [..., B, H, d]
        v = dense("value")(nodes)  # [..., B, H, d]
        compat = jnp.einsum("...hd,...bhd->...hb", q, k) / jnp.sqrt(head_dim)
        compat = jnp.where(mask[..., None, :], compat, MASKED_LOGIT)
        # A graph with no real building attends to nothing (all weights zero) instead of uniformly
        # to padding.
        attn = jax.nn.softmax(compat, axis=-1) * mask[..., None, :].any(-1, keepdims=True)
        heads = jnp.einsum("...hb,...bhd->...hd", attn, v)
        glimpse = nn.DenseGeneral(self.width, axis=(-2, -1), name="combine")(heads)  # [..., h]
        pointer = nn.Dense(self.width, use_bias=False, name="pointer")(nodes)  # [..., B, h]
        scores = jnp.einsum("...h,...bh->...b", glimpse, pointer) / jnp.sqrt(self.width)
        return self.clip * jnp.tanh(scores)
