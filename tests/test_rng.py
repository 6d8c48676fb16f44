"""``swarmjax.rng``: every function returns ``jax.random``'s bits (both Threefry layouts, typed and
raw keys), and the carved draws are the pieces of one draw. Each runs both ways: hashed by hand
(the CPU's way) and through ``jax.random`` (every other backend's)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.extend.random import threefry_2x32

from swarmjax import rng


def _key_bits(keys):
    return np.asarray(jax.random.key_data(keys) if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key) else keys)


def test_threefry_is_jax_bit_for_bit():
    key = jax.random.key_data(jax.random.PRNGKey(2024))
    for stream in (0, 17, 2**32 - 1):
        counters = jnp.concatenate([jnp.full(500, stream, jnp.uint32), jnp.arange(500, dtype=jnp.uint32)])
        ours = jnp.concatenate(jax.jit(rng.threefry2x32)(key[0], key[1], counters[:500], counters[500:]))
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(threefry_2x32(key, counters)))


@pytest.fixture(params=[True, False], ids=["by_hand", "jax_random"])
def hashing(request, monkeypatch):
    monkeypatch.setattr(rng, "hash_by_hand", lambda: request.param)
    return request.param


@pytest.mark.parametrize("partitionable", [True, False])
def test_split_key_and_uniform_match_jax_random(partitionable, hashing):
    def both(keys):
        ours = [jax.vmap(lambda k: rng.uniform(k, n))(keys) for n in (8, 7)]
        ref = [jax.vmap(lambda k: jax.random.uniform(k, (n,)))(keys) for n in (8, 7)]
        return (jax.vmap(rng.split_key)(keys), ours), (jax.vmap(jax.random.split)(keys), ref)

    old = jax.config.jax_threefry_partitionable
    jax.config.update("jax_threefry_partitionable", partitionable)
    try:
        typed = jax.random.split(jax.random.key(42), 256)
        results = jax.jit(lambda a, b: (both(a), both(b)))(typed, jax.random.key_data(typed))
    finally:
        jax.clear_caches()
        jax.config.update("jax_threefry_partitionable", old)
    for ((k0, k1), u), (kk, v) in results:  # typed keys, then raw uint32 keys
        np.testing.assert_array_equal(_key_bits(k0), _key_bits(kk)[:, 0])
        np.testing.assert_array_equal(_key_bits(k1), _key_bits(kk)[:, 1])
        for a, b in zip(u, v):  # bit for bit
            np.testing.assert_array_equal(np.asarray(a).view(np.uint32), np.asarray(b).view(np.uint32))


SHAPES = ((3, 2), (5,), (1, 1, 4))


def test_uniforms_are_the_pieces_of_one_jax_random_draw():
    key = jax.random.PRNGKey(7)
    flat = np.asarray(jax.random.uniform(key, (15,)))
    pieces = rng.uniforms(key, *SHAPES)
    assert [p.shape for p in pieces] == list(SHAPES)
    np.testing.assert_array_equal(np.concatenate([np.asarray(p).ravel() for p in pieces]), flat)


def test_stream_uniforms_hash_the_counters_of_their_stream(hashing):
    key = jax.random.key_data(jax.random.PRNGKey(3))
    draw = jax.jit(rng.stream_uniforms, static_argnums=2)
    for stream in (0, 9):
        pieces = draw(key, jnp.uint32(stream), SHAPES)
        assert [p.shape for p in pieces] == list(SHAPES)
        counters = jnp.concatenate([jnp.full(8, stream, jnp.uint32), jnp.arange(8, dtype=jnp.uint32)])
        expected = np.asarray(rng.unit_float(threefry_2x32(key, counters)))[:15]
        np.testing.assert_array_equal(np.concatenate([np.asarray(p).ravel() for p in pieces]), expected)
    assert not np.array_equal(draw(key, jnp.uint32(0), SHAPES)[0], draw(key, jnp.uint32(1), SHAPES)[0])
    jax.clear_caches()  # the jitted draws above were traced with this test's way of hashing
