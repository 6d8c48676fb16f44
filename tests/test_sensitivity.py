"""The talent-sensitivity map and the fixed design's choice: paired episodes, the iso-range curve,
the paired intervals from the kept outcomes, and a choice that never reads the test bank."""

import math

import numpy as np
import pytest

from swarmjax.design.pareto import default_pareto
from swarmjax.errors import SwarmjaxError
from swarmjax.study.evaluate import paired_difference
from swarmjax.study.intervals import StratifiedBootstrap, read_outcomes
from swarmjax.study.sensitivity import (
    SensitivityConfig,
    iso_range_points,
    map_sensitivity,
    select_fixed_design,
    write_sensitivity,
)

TINY = SensitivityConfig(episodes=6, curve_points=2, grid=1)


@pytest.fixture(scope="module")
def sensitivity(tmp_path_factory):
    import swarmjax.scenario.banks as banks

    real = banks.scenario_bank

    def train_only(city, config, split, *args, **kwargs):
        if split != "train":
            raise AssertionError(f"the sensitivity map read the {split} bank")
        return real(city, config, split, *args, **kwargs)

    mp = pytest.MonkeyPatch()
    mp.setattr(banks, "scenario_bank", train_only)
    try:
        yield map_sensitivity(None, TINY)
    finally:
        mp.undo()


def test_the_iso_range_curve_holds_the_range_and_runs_from_slow_to_fast_search():
    talents, y = iso_range_points(default_pareto(), 5_000.0, 4)
    assert talents.shape == (4, 3) and y.shape == (4, 2)
    np.testing.assert_allclose(talents[:, 2], 5_000.0, rtol=0.005)
    assert np.all(np.diff(talents[:, 0]) > 0)
    with pytest.raises(SwarmjaxError, match="no decodable point"):
        iso_range_points(default_pareto(), 500_000.0, 4)


def test_the_map_flies_every_point_on_the_training_scenarios_only(sensitivity):
    sensitivity, _ = sensitivity
    assert len(sensitivity["along_5km_curve"]) == len(sensitivity["at_long_range"]) == TINY.curve_points
    assert len(sensitivity["surface"]) == TINY.grid**2
    for near, far in zip(sensitivity["along_5km_curve"], sensitivity["at_long_range"]):
        assert far["talents"]["range_m"] == TINY.long_range_m
        assert far["talents"]["search_speed"] == near["talents"]["search_speed"]
        assert 0.0 <= near["success"] <= 1.0 and near["ci95"][0] <= near["success"] <= near["ci95"][1]
    for point in [*sensitivity["along_5km_curve"], *sensitivity["at_long_range"], *sensitivity["surface"]]:
        path = point["critical_path"]
        assert path["successful"]["episodes"] + path["failed"]["episodes"] == TINY.episodes
        assert path["successful"]["episodes"] == round(point["success"] * TINY.episodes)
    gains = [f["success"] - n["success"] for n, f in zip(sensitivity["along_5km_curve"], sensitivity["at_long_range"])]
    assert sensitivity["range_15km_minus_5km"] == pytest.approx(np.mean(gains))
    rates = [n["success"] for n in sensitivity["along_5km_curve"]]
    assert sensitivity["along_5km_spread"] == pytest.approx(max(rates) - min(rates))
    low, high = sensitivity["along_5km_spread_ci95"]
    assert 0.0 <= low <= high <= 1.0


def test_the_kept_outcomes_give_back_every_interval(sensitivity, tmp_path):
    """The per-episode outcomes written beside ``sensitivity.json`` hold the summary: its rates and,
    through the same bootstrap over the training scenarios, its intervals."""
    summary, outcomes = sensitivity
    written = write_sensitivity(tmp_path, summary, outcomes)
    kept = read_outcomes(written["outcomes"])
    assert set(kept) == {"along_5km_curve", "at_long_range", "surface"}
    near, far = kept["along_5km_curve"], kept["at_long_range"]
    assert near["success"].shape == (TINY.curve_points, TINY.episodes) and near["scenario"].shape == (TINY.episodes,)
    np.testing.assert_array_equal(near["scenario"], far["scenario"])
    bootstrap = StratifiedBootstrap(near["scenario"], near["seed"])
    assert summary["ci95"] == bootstrap.difference_interval(far["success"], near["success"], bounds=(-1.0, 1.0))
    assert summary["along_5km_spread_ci95"] == bootstrap.spread_interval(near["success"], bounds=(0.0, 1.0))
    for point, success in zip(summary["along_5km_curve"], near["success"]):
        assert point["success"] == success.mean() and point["ci95"] == bootstrap.interval(success, bounds=(0.0, 1.0))
    np.testing.assert_allclose(kept["surface"]["talents"][:, 2], [p["talents"]["range_m"] for p in summary["surface"]])


def test_the_same_talents_meet_the_same_episodes():
    from swarmjax.env import EnvConfig, SwarmEnv
    from swarmjax.maps import default_map
    from swarmjax.scenario.banks import scenario_bank
    from swarmjax.study.sensitivity import greedy_outcomes

    import jax

    city, _ = default_map()
    bank = scenario_bank(city, EnvConfig(), "train").generator()
    env = SwarmEnv(city, EnvConfig(), bank)
    design = [0.5, 25.0, 8_000.0]
    out = greedy_outcomes(env, bank, [design, design], jax.random.key(3), 6)
    np.testing.assert_array_equal(out["success"][0], out["success"][1])
    np.testing.assert_array_equal(out["reward"][0], out["reward"][1])


def test_the_fixed_design_is_the_best_scored_candidate_and_reward_breaks_ties():
    rows = ((0.1, 0.5, 1.6), (0.5, 0.7, 1.2), (0.9, 0.7, 1.3))
    along = [{"talents": {"search_speed": s}, "success": r, "reward": w} for s, r, w in rows]
    chosen = select_fixed_design({"along_5km_curve": along})
    assert chosen["chosen"] == 2 and chosen["scores"] == [0.5, 0.7, 0.7]
    assert chosen["talents"] == {"search_speed": 0.9}


def test_the_paired_seed_interval_is_the_t_interval_of_the_differences():
    a, b = [0.80, 0.75, 0.90, 0.70, 0.85], [0.70, 0.72, 0.80, 0.69, 0.74]
    d = np.subtract(a, b)
    half = 2.776 * d.std(ddof=1) / math.sqrt(5)  # Student t, 4 degrees of freedom, 97.5 %
    out = paired_difference(a, b)
    assert out["difference"] == pytest.approx(d.mean()) and out["seeds"] == 5
    np.testing.assert_allclose(out["ci95_seeds"], [d.mean() - half, d.mean() + half], rtol=1e-3)
    assert paired_difference([0.5], [0.4])["ci95_seeds"] == [None, None]
    with pytest.raises(SwarmjaxError):
        paired_difference([0.5, 0.6], [0.4])


def test_bad_settings_are_refused():
    with pytest.raises(SwarmjaxError, match="long_range_m"):
        SensitivityConfig(range_m=15_000.0, long_range_m=5_000.0)
    with pytest.raises(SwarmjaxError, match="at least 2 episodes"):
        SensitivityConfig(episodes=1)
