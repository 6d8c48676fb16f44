"""MDPSO: recovery of known designs, against evosax's PSO, unreachable targets, and the ask/tell
mechanics (discrete values, bounds, feasibility first, NaN fitness)."""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.bench.mdpso import TARGET_DESIGNS, _evosax_pso
from swarmjax.design import mdpso, quadcopter
from swarmjax.errors import SwarmjaxError


@pytest.fixture(scope="module")
def targets():
    return np.asarray(quadcopter.batch_talents(TARGET_DESIGNS))


def test_known_designs_are_recovered_from_their_talents(targets):
    t0 = time.perf_counter()
    results = [mdpso.finalize(t, key=jax.random.PRNGKey(i)) for i, t in enumerate(targets)]
    elapsed = time.perf_counter() - t0
    for target, r in zip(targets, results):
        assert r.reached and r.error < 0.01
        np.testing.assert_allclose(r.talents, target, rtol=0.01)  # every talent within 1 %
        quadcopter.validate(r.x)  # a buildable design: in bounds, catalogue values
        assert np.all(np.asarray(quadcopter.constraints(r.x)) <= 0)
        assert np.all(np.diff(r.history) <= 0) and r.history.shape == (80,)
    assert elapsed < 3 * 5.0  # paper budget (150 x 80) three times, compilation included


def test_beats_evosax_pso_at_equal_evaluations(targets):
    pytest.importorskip("evosax")  # a bench extra, not a runtime dependency
    scale = jnp.asarray(mdpso.default_scale())
    ours, theirs = [], []
    for seed in range(2):
        key = jax.random.PRNGKey(seed)
        ours.append(mdpso.finalize(targets[0], key=key).error)
        error, violation = _evosax_pso(key, jnp.asarray(targets[0]), scale, pop=150, iters=80)
        theirs.append(float(error))
    assert np.median(ours) < np.median(theirs)


def test_unreachable_target_returns_the_closest_feasible_design():
    r = mdpso.finalize([1.0, 40.0, 40_000.0], key=jax.random.PRNGKey(0))
    assert not r.reached and r.error > mdpso.REACHED_TOLERANCE
    assert np.all(np.asarray(quadcopter.constraints(r.x)) <= 0)
    with pytest.raises(SwarmjaxError, match="finite"):
        mdpso.finalize([0.5, float("nan"), 5000.0], key=jax.random.PRNGKey(0))
    with pytest.raises(SwarmjaxError, match="three"):
        mdpso.finalize([0.5, 20.0], key=jax.random.PRNGKey(0))


def test_ask_tell_on_a_mixed_constrained_problem_with_nan_regions():
    """Minimise ||x - (0.3, 2)||^2 with x[1] in {0, 1, 2, 3}, subject to x[0] >= 0.25; NaN for x[0] > 0.9."""
    params = mdpso.default_params([0.0, 0.0], [1.0, 3.0], [False, True], [[0, 0, 0, 0], [0, 1, 2, 3]], pop_size=30)

    @jax.jit
    def optimise(key):
        def step(state, k):
            x, state = mdpso.ask(k, state, params)
            fit = jnp.where(x[:, 0] > 0.9, jnp.nan, jnp.sum((x - jnp.array([0.3, 2.0])) ** 2, axis=1))
            state = mdpso.tell(x, fit, state, params, jnp.maximum(0.25 - x[:, 0], 0.0))
            return state, x

        return jax.lax.scan(step, mdpso.init(key, params), jax.random.split(key, 40))

    state, xs = optimise(jax.random.PRNGKey(0))
    xs = np.asarray(xs)
    assert set(np.unique(xs[..., 1])) <= {0.0, 1.0, 2.0, 3.0}
    assert np.all(xs[..., 0] >= 0) and np.all(xs[..., 0] <= 1)
    np.testing.assert_allclose(np.asarray(state.global_x), [0.3, 2.0], atol=1e-2)
    assert float(state.global_violation) == 0 and np.isfinite(float(state.global_fitness))
    assert 0 <= float(mdpso.diversity(state, params)) <= 1


def test_feasibility_first_comparison():
    better = mdpso._better
    assert bool(better(5.0, 0.0, 1.0, 0.1))  # feasible beats infeasible whatever the fitness
    assert bool(better(9.0, 0.1, 1.0, 0.2))  # less violation wins between infeasible ones
    assert bool(better(1.0, 0.0, 2.0, 0.0)) and not bool(better(2.0, 0.0, 1.0, 0.0))
    with pytest.raises(SwarmjaxError, match="values"):
        mdpso.default_params([0.0], [1.0], [True, False])
