"""Random numbers: ``jax.random``'s bits from fewer, faster hashes.

* :func:`threefry2x32` is Threefry-2x32 written out round by round, bit for bit the hash behind
  ``jax.random``. On the CPU, XLA lowers ``jax.random``'s Threefry as a rolled loop over the 20
  rounds (it compiles faster), a chain of tiny kernels; the unrolled hash fuses into one vectorised
  kernel. The simulator draws inside every tick and NSGA-II inside every generation, so both hash
  with it (``swarmjax bench env`` and ``swarmjax bench nsga2`` time them). That was measured on
  the CPU only, so on any other backend every function here calls ``jax.random`` (or
  ``jax.extend.random.threefry_2x32``) instead: the same bits (:func:`hash_by_hand`).
* :func:`split_key` and :func:`uniform` are ``jax.random.split`` and ``jax.random.uniform`` for one
  key through that hash, in both ``jax_threefry_partitionable`` layouts; any other key
  implementation goes through ``jax.random`` itself.
* :func:`uniforms` and :func:`stream_uniforms` carve several arrays out of one draw: each
  ``jax.random`` call site compiles its own copy of the hash, so an optimiser that needs several
  random arrays per generation takes them all from one.

``tests/test_rng.py`` checks every function here against ``jax.random``.
"""

from __future__ import annotations

import math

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


def hash_by_hand() -> bool:
    """Whether the hash is written out here: on the CPU, where it pays (module docstring). Other
    backends fuse ``jax.random``'s own Threefry, and the bits are the same either way."""
    return jax.default_backend() == "cpu"


def _threefry_key(key) -> tuple[bool, bool]:
    """``(is a typed key, hash it here)``: threefry2x32 keys on the CPU (:func:`hash_by_hand`)."""
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    impl = str(jax.random.key_impl(key)) if typed else str(jax.config.jax_default_prng_impl)
    return typed, impl == "threefry2x32" and hash_by_hand()


def split_key(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``tuple(jax.random.split(key))`` for one key, bit for bit."""
    typed, threefry = _threefry_key(key)
    if not threefry:
        new = jax.random.split(key)
        return new[0], new[1]
    data = jax.random.key_data(key) if typed else key
    k1, k2 = data[..., 0], data[..., 1]
    if jax.config.jax_threefry_partitionable:
        first, second = threefry2x32(k1, k2, 0, 0), threefry2x32(k1, k2, 0, 1)
    else:  # counts 0..3 hashed as the pairs (0, 2), (1, 3); the keys are (h0[0], h1[0]), (h0[1], h1[1])
        a, b = threefry2x32(k1, k2, 0, 2), threefry2x32(k1, k2, 1, 3)
        first, second = (a[0], b[0]), (a[1], b[1])
    out = [jnp.stack(k, axis=-1) for k in (first, second)]
    if typed:
        out = [jax.random.wrap_key_data(k, impl=jax.random.key_impl(key)) for k in out]
    return out[0], out[1]


def uniform(key: jax.Array, n: int) -> jnp.ndarray:
    """``jax.random.uniform(key, (n,))`` for one key, bit for bit."""
    typed, threefry = _threefry_key(key)
    if not threefry:
        return jax.random.uniform(key, (n,))
    data = jax.random.key_data(key) if typed else key
    k1, k2 = data[..., 0], data[..., 1]
    count = jnp.arange(n, dtype=jnp.uint32)
    if jax.config.jax_threefry_partitionable:
        bits = jnp.bitwise_xor(*threefry2x32(k1, k2, jnp.zeros_like(count), count))
    else:
        half = (n + 1) // 2
        padded = jnp.concatenate([count, jnp.zeros(2 * half - n, jnp.uint32)])
        bits = jnp.concatenate(threefry2x32(k1, k2, padded[:half], padded[half:]))[:n]
    return unit_float(bits)


def _carve(flat: jnp.ndarray, shapes) -> list[jnp.ndarray]:
    """Consecutive pieces of ``flat`` with the given shapes."""
    sizes = [math.prod(s) for s in shapes]
    starts = np.cumsum([0] + sizes)
    return [flat[a : a + size].reshape(shape) for a, size, shape in zip(starts, sizes, shapes)]


def uniforms(key: jax.Array, *shapes: tuple[int, ...]) -> list[jnp.ndarray]:
    """Independent ``U[0, 1)`` arrays of the given shapes from a single ``jax.random.uniform`` draw."""
    return _carve(jax.random.uniform(key, (sum(math.prod(s) for s in shapes),)), shapes)


def stream_uniforms(key: jnp.ndarray, stream: jnp.ndarray, shapes) -> list[jnp.ndarray]:
    """Independent ``U[0, 1)`` arrays of ``shapes`` for one stream of ``key: u32[2]``.

    Threefry is a counter-based generator: hashing the counter pairs ``(stream, 0 .. S - 1)`` gives
    every stream (NSGA-II: every run and generation) its own numbers from one hash in the whole
    program (the same bits as ``jax.extend.random.threefry_2x32(key, [stream] * S + [0 .. S - 1])``).
    Deriving keys with ``split`` or ``fold_in`` would add a hash per call site, and each costs
    compilation time.
    """
    half = -(-sum(math.prod(s) for s in shapes) // 2)  # each counter pair hashes to two words
    counters = (jnp.full(half, stream, jnp.uint32), jnp.arange(half, dtype=jnp.uint32))
    if hash_by_hand():
        bits = jnp.concatenate(threefry2x32(key[0], key[1], *counters))
    else:
        bits = jax.extend.random.threefry_2x32((key[0], key[1]), jnp.concatenate(counters))
    return _carve(unit_float(bits), shapes)
