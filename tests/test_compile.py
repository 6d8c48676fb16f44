"""``cpu_tuned_jit``: compiled with its options at the top level, plain inside another trace; the
options change speed, not results; an option XLA refuses is dropped."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax._compile import compile_seconds, cpu_tuned_jit, device_array


def test_works_inside_eval_shape_and_an_outer_jit():
    # JAX refuses compiler options on a nested jit; the abstract state of a run is an eval_shape.
    double = cpu_tuned_jit(lambda x: 2.0 * x)
    assert jax.eval_shape(double, jnp.ones(3)).shape == (3,)
    np.testing.assert_array_equal(jax.jit(lambda x: double(x) + 1.0)(jnp.ones(2)), [3.0, 3.0])
    np.testing.assert_array_equal(double(jnp.ones(2)), [2.0, 2.0])


def mlp_loss(w, x):
    return jnp.mean(jnp.tanh(x @ w) ** 2 + jax.nn.softmax(x @ w, axis=-1))


def test_tuned_program_computes_what_plain_jit_computes():
    w, x = jax.random.normal(jax.random.PRNGKey(0), (32, 32)), jax.random.normal(jax.random.PRNGKey(1), (256, 32))
    grad = jax.grad(mlp_loss)
    tuned = cpu_tuned_jit(grad)
    np.testing.assert_allclose(tuned(w, x), jax.jit(grad)(w, x), rtol=1e-5, atol=1e-7)
    assert tuned._tuned is not None  # the options were accepted, not dropped


@pytest.mark.parametrize(
    "options",
    [{"xla_no_such_option_anywhere": 1}, {"xla_cpu_experimental_ynn_fusion_type": "LIBRARY_FUSION_TYPE_NONE_SUCH"}],
)
def test_an_option_xla_refuses_is_dropped_for_good(options):
    fn = cpu_tuned_jit(lambda x: x * 2.0, options)
    np.testing.assert_array_equal(fn(jnp.arange(3.0)), [0.0, 2.0, 4.0])
    assert fn._tuned is None


def test_other_errors_are_not_swallowed():
    fn = cpu_tuned_jit(lambda x: jnp.ones(3) @ x)
    with pytest.raises(TypeError):
        fn(jnp.ones(4))
    assert fn._tuned is not None


def test_device_array_puts_host_data_on_the_device_without_compiling():
    # A shape and dtype that no other program of the test session has, so nothing could be reused.
    host = np.arange(13 * 3, dtype=np.int16).reshape(13, 3)
    before = compile_seconds()
    on_device = device_array(host, np.float32)
    assert compile_seconds() == before
    assert on_device.dtype == np.float32 and not on_device.committed  # like a fresh jnp array
    np.testing.assert_array_equal(on_device, host.astype(np.float32))
