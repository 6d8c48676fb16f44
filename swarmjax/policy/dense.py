"""``Dense``: ``flax.linen.Dense`` with its weight gradient in the order XLA's CPU backend runs fast.

JAX's transpose rule for ``y = x W`` computes the weight gradient as ``(dy^T x)^T``. XLA:CPU
lowers that product with a copy of ``dy`` into transposed layout and fuses the elementwise
backward chain that produces ``dy`` (the ``tanh``, the node masks, the GCAPCN moments) into the
copy, which then runs in a cache-hostile order; written as ``x^T dy``, the same product goes to
YNNPACK (:mod:`swarmjax._compile`) without a copy. In the quick network's minibatch gradient those
copies took a fifth of the time. The layer's parameters, initialisation and function are
``nn.Dense``'s; its gradients agree with the plain computation to float rounding. Measured on CPU
only; on an accelerator the rewrite is the same product and was not timed.

The decoders' products stay plain einsums: written the same way, the query's (whose input, the
context, all three decoders share) ran 10 % slower, the others within 2 %.
"""

from __future__ import annotations

import functools

import flax.linen as nn
import jax
import jax.numpy as jnp


@jax.custom_vjp
def project(x: jnp.ndarray, kernel: jnp.ndarray) -> jnp.ndarray:
    """``x @ kernel`` (``f32[..., i] x f32[i, o]``) whose weight gradient is computed as ``x^T dy``."""
    return x @ kernel


def _project_fwd(x: jnp.ndarray, kernel: jnp.ndarray) -> tuple[jnp.ndarray, tuple[jnp.ndarray, jnp.ndarray]]:
    return project(x, kernel), (x, kernel)


def _project_bwd(saved: tuple[jnp.ndarray, jnp.ndarray], dy: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    x, kernel = saved
    return dy @ kernel.T, jnp.einsum("...i,...o->io", x, dy)


project.defvjp(_project_fwd, _project_bwd)


def dot_general(lhs, rhs, dimension_numbers, precision=None, preferred_element_type=None):
    """``lax.dot_general`` for ``nn.Dense``: the input's last axis contracted with the kernel's
    first goes through the rewritten gradient; any other contraction is left to lax."""
    if (
        dimension_numbers != (((lhs.ndim - 1,), (0,)), ((), ()))
        or precision is not None
        or preferred_element_type is not None
    ):
        return jax.lax.dot_general(lhs, rhs, dimension_numbers, precision, preferred_element_type)
    return project(lhs, rhs)


#: ``nn.Dense`` computing with :func:`dot_general`: same parameters, same function.
Dense = functools.partial(nn.Dense, dot_general=dot_general)
