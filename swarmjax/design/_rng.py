"""One random draw per step, carved into arrays.

Each ``jax.random`` call compiles its own copy of the Threefry hash, and on CPU that costs about
0.3 s of compilation per call site (measured with jax 0.10). The optimisers here need several random
arrays per generation, so they take them all from one draw.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp


def uniforms(key: jax.Array, *shapes: tuple[int, ...]) -> list[jnp.ndarray]:
    """Independent ``U[0, 1)`` arrays of the given shapes from a single draw."""
    sizes = [math.prod(s) for s in shapes]
    flat = jax.random.uniform(key, (sum(sizes),))
    starts = [sum(sizes[:i]) for i in range(len(sizes))]
    return [flat[a : a + n].reshape(s) for a, n, s in zip(starts, sizes, shapes)]
