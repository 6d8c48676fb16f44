"""Threefry-2x32 written out round by round: the hash behind ``jax.random``, bit for bit.

On the CPU, XLA lowers ``jax.random``'s Threefry as a rolled loop over the 20 rounds (it compiles
faster), a chain of tiny kernels that runs about 10x slower than the unrolled hash, which XLA fuses
into one vectorised kernel. The simulator draws inside every tick and NSGA-II inside every
generation, so both hash with this copy; their tests check the bits against ``jax.random``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def threefry2x32(k0, k1, x0, x1) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Threefry-2x32, 20 rounds (Salmon et al. 2011), of the key words ``(k0, k1)`` and the
    counter words ``(x0, x1)`` (``uint32``, broadcast together)."""
    u32 = lambda v: jnp.asarray(v, jnp.uint32)  # noqa: E731
    k0, k1 = u32(k0), u32(k1)
    ks = (k0, k1, k0 ^ k1 ^ u32(0x1BD11BDA))
    x0, x1 = u32(x0) + ks[0], u32(x1) + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x0 = x0 + x1
            x1 = ((x1 << u32(r)) | (x1 >> u32(32 - r))) ^ x0
        x0, x1 = x0 + ks[(i + 1) % 3], x1 + ks[(i + 2) % 3] + u32(i + 1)
    return x0, x1


def unit_float(bits: jnp.ndarray) -> jnp.ndarray:
    """``f32`` in ``[0, 1)`` from ``uint32`` bits, as ``jax.random.uniform`` makes them: the top
    23 bits as the mantissa of a float in ``[1, 2)``, minus one."""
    one = np.array(1.0, np.float32).view(np.uint32)
    return jax.lax.bitcast_convert_type((bits >> jnp.uint32(9)) | jnp.uint32(one), jnp.float32) - jnp.float32(1.0)
