"""The quadcopter talent model f_M: layout, physics sanity, constraints, conflicts, validation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.design import quadcopter as q
from swarmjax.env.types import TALENT_NAMES
from swarmjax.errors import SwarmjaxError

REFERENCE = np.array([0.30, 0.020, 400.0, 8.0, 6.0, 12.0, 1.0], np.float32)


@pytest.fixture(scope="module")
def sampled():
    x = q.sample(jax.random.PRNGKey(0), 3000)
    talents = np.asarray(q.batch_talents(x))
    feasible = np.all(np.asarray(q.batch_constraints(x)) <= 0, axis=1)
    return np.asarray(x), talents, feasible


def test_layout_matches_the_talent_contract():
    assert len(q.VARIABLES) == q.N_VARIABLES == q.LOWER.size == q.UPPER.size
    assert np.all(q.LOWER < q.UPPER)
    assert TALENT_NAMES == ("search_speed", "cruise_speed_mps", "range_m")
    assert q.talents(REFERENCE).shape == (3,)
    assert q.constraints(REFERENCE).shape == (len(q.CONSTRAINTS),)


def test_reference_design_is_plausible():
    search, cruise, flight_range = np.asarray(q.talents(REFERENCE))
    assert search == pytest.approx((1.0 - 0.1) / (2.0 - 0.1))
    assert 15 < cruise < 40 and 3_000 < flight_range < 30_000
    assert np.all(np.asarray(q.constraints(REFERENCE)) <= 0)
    assert 2.0 < float(q.total_mass(REFERENCE)) < 5.0


def test_cruise_speed_is_the_fastest_speed_within_the_power_limit():
    v = float(q.cruise_speed(REFERENCE))
    limit = q.CRUISE_POWER_FRACTION * float(q.installed_power(REFERENCE))
    assert float(q.electric_power(REFERENCE, v)) == pytest.approx(limit, rel=1e-3)
    assert float(q.electric_power(REFERENCE, v + 0.5)) > limit


def test_talents_respond_to_the_design_the_right_way():
    heavier = REFERENCE.copy()
    heavier[q.PAYLOAD] = 1.8
    bigger_battery = REFERENCE.copy()
    bigger_battery[q.BATTERY_CAPACITY] = 12.0
    stronger = REFERENCE.copy()
    stronger[q.MOTOR_POWER] = 700.0
    base, heavy, battery, strong = (np.asarray(q.talents(x)) for x in (REFERENCE, heavier, bigger_battery, stronger))
    assert heavy[0] > base[0] and heavy[2] < base[2]  # a heavier sensor searches faster but flies less far
    assert battery[2] > base[2]
    assert strong[1] > base[1] and strong[2] < base[2]  # more power: faster, but heavier and thirstier


def test_constraints_catch_clashing_propellers_and_weak_motors():
    clash = REFERENCE.copy()
    clash[q.ARM_LENGTH], clash[q.PROP_DIAMETER] = 0.15, 18.0
    assert float(q.constraints(clash)[1]) > 0
    weak = REFERENCE.copy()
    weak[q.MOTOR_POWER], weak[q.BATTERY_CAPACITY], weak[q.PAYLOAD] = 100.0, 16.0, 2.0
    assert float(q.constraints(weak)[0]) > 0


def test_sampled_talents_span_a_useful_space_and_conflict(sampled):
    _, talents, feasible = sampled
    assert 0.3 < feasible.mean() < 0.8
    t = talents[feasible]
    assert np.all(np.isfinite(t))
    assert t[:, 0].min() >= 0 and t[:, 0].max() <= 1
    assert 15 < np.percentile(t[:, 1], 5) and np.percentile(t[:, 1], 95) < 35
    assert 1_000 < np.percentile(t[:, 2], 5) and np.percentile(t[:, 2], 95) < 20_000
    corr = np.corrcoef(t.T)
    # Paper 2.A, principle 4: each talent conflicts with the others.
    assert corr[0, 1] < 0 and corr[0, 2] < 0 and corr[1, 2] < 0


def test_snap_and_sample_stay_on_the_catalogues(sampled):
    x, _, _ = sampled
    for values, i in ((q.CELL_COUNTS, q.CELLS), (q.PROPELLER_CATALOGUE_IN, q.PROP_DIAMETER)):
        assert set(np.unique(x[:, i])) == set(values)
    relaxed = jnp.asarray([[0.1, 0.05, 50.0, 20.0, 4.6, 12.4, 3.0]])
    snapped = np.asarray(q.snap(relaxed))[0]
    np.testing.assert_allclose(snapped, [0.15, 0.04, 100.0, 16.0, 5.0, 12.0, 2.0], rtol=1e-6)


def test_designs_validate_by_name():
    design = q.to_dict(REFERENCE)
    np.testing.assert_array_equal(q.from_dict(design), REFERENCE)
    with pytest.raises(SwarmjaxError, match="catalogue"):
        q.from_dict({**design, "propeller_diameter_in": 12.5})
    with pytest.raises(SwarmjaxError, match="outside its bounds"):
        q.from_dict({**design, "payload_kg": 5.0})
    with pytest.raises(SwarmjaxError, match="finite"):
        q.from_dict({**design, "arm_length_m": float("nan")})
    with pytest.raises(SwarmjaxError, match="unknown"):
        q.from_dict({**design, "wings": 2})


def test_sweep_power_ratio_is_the_power_model_by_hand():
    """``P(v_sweep) / P(V_cruise)`` of one design, with the power of forward flight written out in numpy."""
    x = REFERENCE.astype(np.float64)
    m = float(q.total_mass(jnp.asarray(x, jnp.float32)))
    area = 4 * np.pi * (x[q.PROP_DIAMETER] * q.INCH / 2) ** 2
    frontal = (
        q.BODY_FRONTAL_M2
        + q.PAYLOAD_FRONTAL_M2_PER_KG * x[q.PAYLOAD]
        + 2 * x[q.ARM_LENGTH] * x[q.ARM_WIDTH]
    )

    def power(v):
        drag = 0.5 * q.RHO_AIR * v**2 * q.DRAG_COEFF * frontal
        thrust = np.hypot(m * q.GRAVITY, drag)
        vh2 = thrust / (2 * q.RHO_AIR * area)
        vi = np.sqrt(0.5 * (np.sqrt(v**4 + 4 * vh2**2) - v**2))
        return (thrust * vi / q.FIGURE_OF_MERIT + drag * v) / q.ETA_ELECTRIC

    cruise = float(q.cruise_speed(jnp.asarray(x, jnp.float32)))
    expected = power(q.SWEEP_SPEED_MPS) / power(cruise)
    assert 0.05 < expected < 0.6  # slow flight costs about hover power, a fraction of the cruise power
    np.testing.assert_allclose(float(q.sweep_power_ratio(jnp.asarray(x, jnp.float32))), expected, rtol=1e-4)


def test_the_simulator_spends_sweep_range_by_the_fit_shipped_with_the_pareto_model():
    """``EnvConfig.sweep_power_coef`` is the fit saved with the shipped Pareto front (rounded), and the
    fit explains the front's sweep power well."""
    from swarmjax.design import pareto
    from swarmjax.env import EnvConfig

    saved = pareto.load_extra(pareto.DEFAULT_PATH)["sweep_power"]
    assert saved["terms"] == list(q.SWEEP_POWER_TERMS)
    assert saved["sweep_speed_mps"] == EnvConfig().sweep_speed == q.SWEEP_SPEED_MPS
    assert saved["r2"] > 0.9
    np.testing.assert_allclose(EnvConfig().sweep_power_coef, saved["coef"], rtol=1e-4, atol=1e-6)
