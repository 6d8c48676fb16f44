"""``cpu_tuned_jit``: compiled with its options at the top level, plain inside another trace."""

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax._compile import cpu_tuned_jit


def test_works_inside_eval_shape_and_an_outer_jit():
    # JAX refuses compiler options on a nested jit; the abstract state of a run is an eval_shape.
    double = cpu_tuned_jit(lambda x: 2.0 * x)
    assert jax.eval_shape(double, jnp.ones(3)).shape == (3,)
    np.testing.assert_array_equal(jax.jit(lambda x: double(x) + 1.0)(jnp.ones(2)), [3.0, 3.0])
    np.testing.assert_array_equal(double(jnp.ones(2)), [2.0, 2.0])
