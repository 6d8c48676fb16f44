"""``evaluate``: the SPEC section 7 keys, intervals over seeds, per-episode talents, bad arguments."""

import jax
import pytest

from swarmjax.env import EnvConfig, SwarmEnv, random_policy
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import sample_bank
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges
from swarmjax.study.evaluate import METRICS, evaluate


@pytest.fixture(scope="module")
def setup():
    city, _ = procedural_city(6)
    config = EnvConfig()
    bank = BankGenerator(sample_bank(city, config, ScenarioRanges(), 4, seed=5))
    return SwarmEnv(city, config, bank), bank


def test_evaluate_reports_metrics_with_intervals(setup):
    env, bank = setup
    talents = []

    def params_fn(key):
        p = env.default_params()
        talents.append(True)  # traced once: params_fn is part of the jitted rollout
        return p.replace(talents=p.talents.at[1].set(jax.random.uniform(key, minval=15.0, maxval=30.0)))

    result = evaluate(env, random_policy, scenarios=bank, episodes=24, seeds=3, key=jax.random.key(0), params_fn=params_fn)
    assert talents and result["episodes"] == 72 and result["seeds"] == 3 and len(result["per_seed"]) == 3
    assert 0.0 <= result["success_rate"] <= 1.0 and 0.0 <= result["survival_rate"] <= 1.0
    assert -1.0 <= result["reward_mean"] <= 2.0
    for metric in METRICS:
        low, high = result["ci95"][metric]
        if result[metric] is not None and low is not None:
            assert low <= result[metric] + 1e-9 and result[metric] <= high + 1e-9
    assert result["decisions_mean"] > 1


def test_bad_arguments(setup):
    env, bank = setup
    with pytest.raises(SwarmjaxError):
        evaluate(env, random_policy, scenarios=bank, episodes=0, seeds=1, key=jax.random.key(0))
