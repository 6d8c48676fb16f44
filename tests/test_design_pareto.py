"""The Pareto model: protocol, fits (degree by cross-validation, quantile coverage), decoder
properties (bounds, jit, gradients), the 5 km point and files. The figures are checked by
tests/test_cli_design.py, which draws them through ``swarmjax pareto``."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmjax.design import pareto, quadcopter
from swarmjax.errors import SwarmjaxError

#: The small protocol budget shared with tests/test_cli_design.py (one compilation for both).
SMALL = {"runs": 2, "pop": 40, "gens": 10}

decode = jax.jit(pareto.decode)


@pytest.fixture(scope="module")
def model():
    return pareto.default_pareto()


@pytest.fixture(scope="module")
def synthetic():
    """A front with a known surrogate (quadratic) and a uniform cruise band of known quantiles."""
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 1, 1500)
    c = 20 + 10 * (1 - s) * rng.uniform(0, 1, 1500)
    r = 2000 + 8000 * (1 - s) ** 2 + 300 * (30 - c)
    return np.stack([s, c, r], axis=1)


def test_shipped_model_was_made_by_the_paper_protocol(model):
    facts = pareto.load_extra(pareto.DEFAULT_PATH)
    assert facts["protocol"] == {"seed": 0, "runs": 6, "pop": 120, "gens": 40}
    d = facts["diagnostics"]
    assert d["n_points"] > 200 and d["range_r2"] > 0.9
    assert 0.85 <= d["quantile_coverage"] <= 0.95
    lo, hi = pareto.talent_bounds(model)
    assert np.all(np.asarray(lo) < np.asarray(hi)) and float(lo[0]) >= 0 and float(hi[0]) <= 1
    # The fixed baseline is a decodable 5 km point, not the nearest edge of the decoder (a stale
    # shipped file once put it at a 5.5 km corner, with the search speed at its maximum).
    talents, y = pareto.point_with_range(model, 5000.0)
    assert abs(float(talents[2]) - 5000.0) <= 25.0 and np.all((y > 0) & (y <= 1)) and float(y[0]) < 1


def test_small_protocol_gives_a_feasible_non_dominated_front():
    protocol = pareto.run_protocol(jax.random.PRNGKey(1), **SMALL)
    t = protocol.talents
    assert len(t) >= 10 and t.shape[1] == 3 and protocol.designs.shape == (len(t), 7)
    worse_everywhere = np.all(t[:, None, :] <= t[None, :, :], axis=-1) & np.any(t[:, None] < t[None], axis=-1)
    assert not worse_everywhere.any()  # nobody is dominated (all talents maximised)
    g = np.asarray(quadcopter.batch_constraints(protocol.designs))
    assert np.all(g <= 1e-6)
    np.testing.assert_allclose(np.asarray(quadcopter.batch_talents(protocol.designs)), t, rtol=1e-5)


def test_fit_recovers_a_known_surrogate_and_band(synthetic):
    m = pareto.fit_pareto(synthetic)
    d = pareto.diagnostics(m, synthetic)
    assert m.range_degree >= 2
    assert d["range_rmse_m"] < 1.0
    assert d["quantile_coverage"] == pytest.approx(0.90, abs=0.02)
    assert d["below_q05"] == pytest.approx(0.05, abs=0.015) and d["above_q95"] == pytest.approx(0.05, abs=0.015)


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.5, 1.5), st.floats(-0.5, 1.5))
def test_every_decoded_triple_is_inside_the_bounds(y0, y1):
    model = pareto.default_pareto()
    lo, hi = (np.asarray(b) for b in pareto.talent_bounds(model))
    t = np.asarray(decode(model, jnp.array([y0, y1], jnp.float32)))
    assert np.all(t >= lo - 1e-3 * np.abs(lo)) and np.all(t <= hi + 1e-3 * np.abs(hi))


def test_decoder_is_jittable_vmappable_and_differentiable(model):
    y = jax.random.uniform(jax.random.PRNGKey(0), (64, 2), minval=0.05, maxval=0.95)
    t = decode(model, y)
    assert t.shape == (64, 3)
    # Interior search and cruise speeds follow y linearly, with positive slopes.
    grads = jax.jit(jax.vmap(jax.jacobian(pareto.decode, argnums=1), in_axes=(None, 0)))(model, y)
    assert np.all(np.isfinite(np.asarray(grads)))
    assert np.all(np.asarray(grads[:, 0, 0]) > 0) and np.all(np.asarray(grads[:, 1, 1]) > 0)
    np.testing.assert_allclose(np.asarray(jax.jit(pareto.encode)(model, t)), np.asarray(y), atol=1e-4)


def test_point_with_a_given_range(model):
    lo, hi = pareto.decodable_ranges(model)
    assert float(model.lo[2]) <= lo < hi <= float(model.hi[2])
    target = 0.5 * (lo + hi)
    talents, y = pareto.point_with_range(model, target)
    assert talents[2] == pytest.approx(target, rel=0.005)
    np.testing.assert_allclose(np.asarray(decode(model, y)), talents, rtol=1e-5)
    for unreachable in (0.5 * lo, 2 * hi):
        with pytest.raises(SwarmjaxError, match="decoder reaches"):
            pareto.point_with_range(model, unreachable)
    with pytest.raises(SwarmjaxError, match="finite"):
        pareto.point_with_range(model, float("nan"), nearest=True)
    # The baseline's fallback: an unreachable range moves to the nearest decodable one.
    near_lo, _ = pareto.point_with_range(model, 0.5 * lo, nearest=True)
    near_hi, _ = pareto.point_with_range(model, 2 * hi, nearest=True)
    assert near_lo[2] == pytest.approx(lo, rel=1e-3) and near_hi[2] == pytest.approx(hi, rel=1e-3)


def test_save_and_load_round_trip(model, tmp_path):
    path = tmp_path / "m.npz"
    pareto.save_pareto(path, model, {"note": "test"})
    loaded = pareto.load_pareto(path)
    assert loaded.range_degree == model.range_degree and pareto.load_extra(path) == {"note": "test"}
    y = jnp.array([[0.3, 0.7]])
    np.testing.assert_array_equal(np.asarray(decode(loaded, y)), np.asarray(decode(model, y)))
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]  # no temporary file left behind


def test_bad_files_and_fronts_are_user_errors(tmp_path):
    with pytest.raises(SwarmjaxError, match="does not exist"):
        pareto.load_pareto(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_text("not a model")
    with pytest.raises(SwarmjaxError, match="not a Pareto model"):
        pareto.load_pareto(tmp_path / "junk.npz")
    with pytest.raises(SwarmjaxError, match="NaN"):
        pareto.fit_pareto(np.full((20, 3), np.nan))
    with pytest.raises(SwarmjaxError, match="at least 10"):
        pareto.fit_pareto(np.ones((3, 3)))
