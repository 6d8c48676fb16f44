"""cpu_tuned_jit: the CPU options change speed, not results, and an option XLA refuses is dropped."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax._compile import FAST_COMPILE, cpu_tuned_jit


def mlp_loss(w, x):
    return jnp.mean(jnp.tanh(x @ w) ** 2 + jax.nn.softmax(x @ w, axis=-1))


def test_tuned_program_computes_what_plain_jit_computes():
    w, x = jax.random.normal(jax.random.PRNGKey(0), (32, 32)), jax.random.normal(jax.random.PRNGKey(1), (256, 32))
    grad = jax.grad(mlp_loss)
    np.testing.assert_allclose(cpu_tuned_jit(grad, FAST_COMPILE)(w, x), jax.jit(grad)(w, x), rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize(
    "options", [{"xla_no_such_option_anywhere": 1}, {"xla_cpu_experimental_ynn_fusion_type": "LIBRARY_FUSION_TYPE_NONE_SUCH"}]
)
def test_an_option_xla_refuses_is_dropped_for_good(options):
    fn = cpu_tuned_jit(lambda x: x * 2.0, options)
    np.testing.assert_array_equal(fn(jnp.arange(3.0)), [0.0, 2.0, 4.0])
    assert fn._tuned is None


def test_other_errors_are_not_swallowed():
    fn = cpu_tuned_jit(lambda x: jnp.ones(3) @ x, FAST_COMPILE)
    with pytest.raises(TypeError):
        fn(jnp.ones(4))
