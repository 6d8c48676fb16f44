"""The talent head and the hybrid (behaviour, talent) action distribution (paper §2.C).

The talent network of the paper has zero, frozen input weights, so its output is a trainable bias
whatever the state: here it *is* that bias (a zero matrix times the state adds nothing but cost).
``sigmoid(bias)`` is the mean of ``m - 1 = 2`` independent Normals with a learnable log-std. A
sample ``y`` is drawn once per episode; ``clip(y, 0, 1)`` goes through the Pareto decoder to give
the three talents (search speed, cruise speed, range), so the talents always lie on the Pareto
model whatever the sample.

As in Stable-Baselines3 for bounded continuous actions, the log-probability is that of the
*unclipped* sample under the Normal: the clipping belongs to the environment side of the action,
and the Normal's density is smooth in the parameters where the censored one is not.

The hybrid action of a step is ``(a, y)``: ``a`` the categorical behaviour action, ``y`` the
talents, which exist only at an episode's first step. Hence
``log pi(a, y | s) = log pi(a | s) + first * log N(y)`` and likewise for the entropy.
"""

from __future__ import annotations

import math
from typing import Callable

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

#: Pareto decoder: ``f32[..., 2]`` in ``[0, 1]^2`` to talents ``f32[..., 3]`` (see
#: :func:`swarmjax.design.pareto.decode`).
Decoder = Callable[[jnp.ndarray], jnp.ndarray]

#: Number of sampled talent coordinates (``m - 1``; the range follows from the other two).
TALENT_DIM = 2


@struct.dataclass
class TalentDistribution:
    """Diagonal Normal over the decoder's unit square.

    Attributes:
        mean: ``f32[2]`` ``sigmoid(bias)``.
        log_std: ``f32[2]``.
    """

    mean: jnp.ndarray
    log_std: jnp.ndarray

    def sample(self, key: jax.Array, shape: tuple[int, ...] = ()) -> jnp.ndarray:
        """Unclipped samples ``f32[*shape, 2]``."""
        noise = jax.random.normal(key, (*shape, TALENT_DIM), self.mean.dtype)
        return self.mean + jnp.exp(self.log_std) * noise

    def log_prob(self, y: jnp.ndarray) -> jnp.ndarray:
        """``f32[...]`` joint log-density of unclipped samples ``y`` ``f32[..., 2]``."""
        z = (y - self.mean) * jnp.exp(-self.log_std)
        return jnp.sum(-0.5 * z**2 - self.log_std - 0.5 * math.log(2 * math.pi), axis=-1)

    def entropy(self) -> jnp.ndarray:
        """``f32[]`` differential entropy."""
        return jnp.sum(self.log_std + 0.5 * math.log(2 * math.pi * math.e))

    def mode(self) -> jnp.ndarray:
        """``f32[2]`` the deterministic (testing-phase) choice: the mean."""
        return self.mean


class TalentHead(nn.Module):
    """State-independent talent network: a trainable bias and log-std.

    Attributes:
        init_mean: initial ``sigmoid(bias)`` (0.5: the middle of the Pareto band).
        init_log_std: initial log-std; ``log 0.3`` spreads the first episodes over most of the band.
    """

    init_mean: float = 0.5
    init_log_std: float = math.log(0.3)

    @nn.compact
    def __call__(self) -> TalentDistribution:
        logit = math.log(self.init_mean / (1.0 - self.init_mean))
        bias = self.param("bias", nn.initializers.constant(logit), (TALENT_DIM,))
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (TALENT_DIM,))
        return TalentDistribution(mean=jax.nn.sigmoid(bias), log_std=log_std)


def decode_sample(decode: Decoder, y: jnp.ndarray) -> jnp.ndarray:
    """Talents ``f32[..., 3]`` of unclipped samples ``y`` ``f32[..., 2]``: clip to the unit square, decode."""
    return decode(jnp.clip(y, 0.0, 1.0))


def categorical_log_prob(logits: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
    """``f32[...]`` log-probability of ``action`` ``i32[...]`` under masked ``logits`` ``f32[..., A]``."""
    logp = jax.nn.log_softmax(logits, axis=-1)
    return jnp.take_along_axis(logp, action[..., None], axis=-1)[..., 0]


def categorical_entropy(logits: jnp.ndarray) -> jnp.ndarray:
    """``f32[...]`` entropy of masked ``logits`` ``f32[..., A]`` (masked actions contribute 0)."""
    logp = jax.nn.log_softmax(logits, axis=-1)
    return -jnp.sum(jnp.exp(logp) * logp, axis=-1)


def hybrid_log_prob(
    logits: jnp.ndarray,
    action: jnp.ndarray,
    talents: TalentDistribution | None,
    y: jnp.ndarray,
    first: jnp.ndarray,
) -> jnp.ndarray:
    """Log-probability of the hybrid action.

    Args:
        logits: ``f32[..., A]`` masked behaviour logits.
        action: ``i32[...]`` behaviour action.
        talents: the talent distribution, or ``None`` for a fixed design.
        y: ``f32[..., 2]`` the episode's unclipped talent sample.
        first: ``bool[...]`` whether the step is its episode's first (where ``y`` was chosen).

    Returns:
        ``f32[...]`` ``log pi(a | s) + first * log N(y)``.
    """
    logp = categorical_log_prob(logits, action)
    if talents is None:
        return logp
    return logp + jnp.where(first, talents.log_prob(y), 0.0)


def hybrid_entropy(logits: jnp.ndarray, talents: TalentDistribution | None, first: jnp.ndarray) -> jnp.ndarray:
    """``f32[...]`` entropy of the hybrid action: ``H(a | s) + first * H(y)``."""
    entropy = categorical_entropy(logits)
    if talents is None:
        return entropy
    return entropy + jnp.where(first, talents.entropy(), 0.0)
