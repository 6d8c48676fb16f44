"""The stratified bootstrap over seeds, scenarios and episodes: its resamples against exact
enumerations of small tests, intervals of width 0 exactly where every outcome is the same, pairing,
the joint spread, and the outcome files."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmjax.errors import SwarmjaxError
from swarmjax.study.intervals import (
    StratifiedBootstrap,
    episode_layout,
    percentile_interval,
    read_outcomes,
    write_outcomes,
)

MANY = 20_000  # resamples where a test compares frequencies with exact probabilities


def exact_distribution(values, scenario, seed):
    """``{statistic: probability}`` of the resampled mean, by enumerating every resample: every
    draw of seeds, every draw of scenarios, and in each drawn (scenario, seed) cell every draw of
    its episodes, all equally likely."""
    scenarios, seeds = sorted(set(scenario)), sorted(set(seed))
    cells = {(j, k): [values[i] for i in range(len(values)) if scenario[i] == j and seed[i] == k]
             for j in scenarios for k in seeds}  # fmt: skip
    mass: dict[float, float] = {}
    for drawn_seeds in itertools.product(seeds, repeat=len(seeds)):
        for drawn_scenarios in itertools.product(scenarios, repeat=len(scenarios)):
            pools = [cells[j, k] for j in drawn_scenarios for k in drawn_seeds]
            draws = [itertools.product(pool, repeat=len(pool)) for pool in pools]
            weight = 1.0 / (len(seeds) ** len(seeds) * len(scenarios) ** len(scenarios))
            combos = list(itertools.product(*draws))
            for combo in combos:
                drawn = [x for cell in combo for x in cell]
                key = round(float(np.mean(drawn)), 9)
                mass[key] = mass.get(key, 0.0) + weight / len(combos)
    return mass


def assert_matches(samples, mass):
    keys = np.round(samples, 9)
    assert set(np.unique(keys)) <= set(mass)
    for value, p in mass.items():
        frequency = np.mean(keys == value)
        assert abs(frequency - p) <= 4 * np.sqrt(p * (1 - p) / samples.size) + 1e-12, (value, frequency, p)


def test_one_seed_two_scenarios_of_two_episodes_match_the_enumeration_and_the_closed_form():
    scenario, seed = episode_layout([4], 2)  # episodes 0, 2 play scenario 0; episodes 1, 3 scenario 1
    values = np.array([0.0, 2.0, 1.0, 6.0])
    samples = StratifiedBootstrap(scenario, seed, resamples=MANY).means(values)
    assert_matches(samples, exact_distribution(values, scenario, seed))
    # Closed form: the mean of S = 2 independent draws, each a scenario drawn uniformly and the mean
    # of m = 2 of its episodes drawn with replacement. Var = (between + within / m) / S.
    cell_means, cell_vars = np.array([0.5, 4.0]), np.array([0.25, 4.0])  # plug-in variances of {0, 1}, {2, 6}
    variance = (np.mean((cell_means - cell_means.mean()) ** 2) + np.mean(cell_vars) / 2) / 2
    assert samples.mean() == pytest.approx(values.mean(), abs=4 * np.sqrt(variance / MANY))
    assert samples.var() == pytest.approx(variance, rel=0.05)


def test_two_seeds_are_resampled_across_the_scenarios_and_cells_of_unequal_size_keep_their_weight():
    # Seed 0 and seed 1, each one episode of scenario 0 and one of scenario 1: 16 equally likely resamples.
    scenario, seed = episode_layout([2, 2], 2)
    values = np.array([0.0, 1.0, 3.0, 7.0])
    assert_matches(StratifiedBootstrap(scenario, seed, resamples=MANY).means(values),
                   exact_distribution(values, scenario, seed))  # fmt: skip
    # Three episodes over two scenarios: scenario 0 holds two of them, so a draw of it counts twice.
    scenario, seed = episode_layout([3], 2)
    values = np.array([1.0, 0.0, 0.0])
    assert_matches(StratifiedBootstrap(scenario, seed, resamples=MANY).means(values),
                   exact_distribution(values, scenario, seed))  # fmt: skip


def test_seeds_that_agree_still_get_the_scenarios_and_episodes_spread():
    # A deterministic commander: every seed rescues exactly the same episodes, scenario 3 always lost.
    scenario, seed = episode_layout([40, 40, 40], 8)
    won = np.tile(np.arange(40) % 8 != 3, 3)
    low, high = StratifiedBootstrap(scenario, seed).interval(won)
    assert low < won.mean() < high and high - low > 0.1
    # Seeds with the same rate on different episodes (scenario 0: half of its episodes won by each seed).
    half = np.tile(np.arange(40) % 8 != 0, 3)
    half[[0, 48, 96]], half[[8, 56, 104]] = True, False
    assert [half[k * 40:(k + 1) * 40].mean() for k in range(3)] == [half[:40].mean()] * 3
    low, high = StratifiedBootstrap(scenario, seed).interval(half)
    assert high - low > 0.0


def test_outcomes_that_never_differ_give_an_interval_of_width_0():
    scenario, seed = episode_layout([12, 12], 4)
    boot = StratifiedBootstrap(scenario, seed)
    assert boot.interval(np.ones(24)) == [1.0, 1.0]
    assert boot.interval(np.full(24, 0.7)) == [0.7, 0.7]
    assert boot.difference_interval(np.full((2, 24), 0.3), np.zeros((2, 24))) == [0.3, 0.3]
    assert boot.spread_interval(np.stack([np.ones(24), np.zeros(24)])) == [1.0, 1.0]


@settings(max_examples=40, deadline=None)
@given(
    seeds=st.integers(1, 3),
    episodes=st.integers(1, 9),
    scenarios=st.integers(1, 4),
    outcomes=st.lists(st.booleans(), min_size=27, max_size=27),
    rewards=st.lists(st.floats(-2.0, 2.0), min_size=27, max_size=27),
)
def test_a_mean_has_width_0_exactly_where_its_outcomes_are_all_the_same(seeds, episodes, scenarios, outcomes, rewards):
    scenario, seed = episode_layout([episodes] * seeds, scenarios)
    boot = StratifiedBootstrap(scenario, seed)
    for values in (np.asarray(outcomes[: seeds * episodes]), np.asarray(rewards[: seeds * episodes])):
        low, high = boot.interval(values)
        assert values.min() <= low <= high <= values.max()  # a rate stays in [0, 1], to the last bit
        assert (high > low) == (values.min() != values.max())


def test_paired_sides_read_the_same_resamples():
    scenario, seed = episode_layout([30, 30], 10)
    boot = StratifiedBootstrap(scenario, seed)
    rng = np.random.default_rng(4)
    fixed = rng.random(60) < np.repeat(rng.random(10), 6)
    codesign = fixed.copy()
    codesign[5] = not codesign[5]  # one episode of sixty differs
    low, high = boot.difference_interval(codesign, fixed)
    assert low <= codesign.mean() - fixed.mean() <= high
    # Each side alone carries the scenarios' spread; their difference only that one episode's.
    own = boot.interval(codesign)
    assert own[1] - own[0] > 3 * (high - low) > 0
    # Talent points at two ranges, row by row: the pooled difference.
    far, near = np.stack([codesign, fixed]), np.stack([fixed, fixed])
    assert boot.difference_interval(far, near) == pytest.approx([low / 2, high / 2])


def test_the_spread_is_bootstrapped_as_one_statistic():
    scenario, seed = episode_layout([20], 5)
    rng = np.random.default_rng(2)
    row = rng.random(20) < 0.5
    boot = StratifiedBootstrap(scenario, seed)
    # Two points with the same episodes: every resample gives both the same mean, so the spread is 0.
    assert boot.spread_interval(np.stack([row, row])) == [0.0, 0.0]
    means = boot.means(np.stack([row, ~row]))
    assert means.shape == (boot.counts.shape[0], 2)
    np.testing.assert_allclose(means.sum(axis=1), 1.0)
    low, high = boot.spread_interval(np.stack([row, ~row]))
    assert low == pytest.approx(np.quantile(np.abs(2 * means[:, 0] - 1), 0.025))


def test_a_mean_over_some_episodes_leaves_out_resamples_that_drew_none():
    scenario, seed = episode_layout([4], 4)
    times, success = np.array([100.0, 200.0, 300.0, 400.0]), np.array([True, False, False, False])
    boot = StratifiedBootstrap(scenario, seed)
    samples = boot.means(times, where=success)
    assert np.isnan(samples).any() and np.all(samples[~np.isnan(samples)] == 100.0)
    assert boot.interval(times, where=success) == [100.0, 100.0]
    assert boot.interval(times, where=np.zeros(4, bool)) == [None, None]
    assert percentile_interval(np.array([np.nan])) == [None, None]


def test_the_resamples_are_the_same_every_time_and_bad_layouts_are_refused():
    scenario, seed = episode_layout([7, 7], 3)
    counts = StratifiedBootstrap(scenario, seed).counts
    np.testing.assert_array_equal(counts, StratifiedBootstrap(scenario, seed).counts)
    assert counts.shape == (2000, 14) and counts.sum(axis=1).min() > 0
    with pytest.raises(SwarmjaxError):
        StratifiedBootstrap([], [])
    with pytest.raises(SwarmjaxError):
        StratifiedBootstrap([0, 1], [0])
    with pytest.raises(SwarmjaxError):
        StratifiedBootstrap(scenario, seed).interval(np.ones(3))


def test_outcomes_are_written_whole_and_read_back(tmp_path):
    groups = {"codesign": {"success": np.array([True, False]), "scenario": np.array([0, 1])},
              "along_5km_curve": {"success": np.ones((3, 2), bool), "talents": np.zeros((3, 3))}}  # fmt: skip
    write_outcomes(tmp_path / "outcomes.npz", groups)
    back = read_outcomes(tmp_path / "outcomes.npz")
    assert set(back) == set(groups) and all(set(back[g]) == set(groups[g]) for g in groups)
    for g, fields in groups.items():
        for f, a in fields.items():
            np.testing.assert_array_equal(back[g][f], a)
    assert [p.name for p in tmp_path.iterdir()] == ["outcomes.npz"]


def test_outcomes_that_are_all_the_same_keep_the_rule_of_threes_width():
    scenario = np.arange(100) % 10
    boot = StratifiedBootstrap(scenario)
    assert boot.interval(np.ones(100)) == [1.0, 1.0]  # no bounds: nothing is known beyond the outcomes
    assert boot.interval(np.ones(100), bounds=(0.0, 1.0)) == pytest.approx([0.97, 1.0])
    zeros = np.zeros((5, 100))
    assert boot.difference_interval(zeros, zeros, bounds=(-1.0, 1.0)) == pytest.approx([-0.03, 0.03])
    assert boot.spread_interval(np.ones((5, 100)), bounds=(0.0, 1.0)) == pytest.approx([0.0, 0.03])
    agreeing = np.broadcast_to((np.arange(100) % 4 == 0).astype(float), (5, 100))  # same outcome per episode
    assert boot.spread_interval(agreeing, bounds=(0.0, 1.0)) == pytest.approx([0.0, 0.03])
    assert boot.spread_interval(agreeing) == [0.0, 0.0]
    mixed = (np.arange(100) % 3 == 0).astype(float)
    assert boot.interval(mixed, bounds=(0.0, 1.0)) == boot.interval(mixed)  # outcomes that differ: unchanged
