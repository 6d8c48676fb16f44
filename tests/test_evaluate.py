"""``evaluate``: the SPEC section 7 keys, intervals over seeds, scenarios and episodes (and over seeds
alone), per-episode talents and outcomes, bad arguments."""

import importlib
import json

import jax
import numpy as np
import pytest

from swarmjax.env import EnvConfig, SwarmEnv, greedy_policy, random_policy
from swarmjax.env.render import trajectory
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import sample_bank
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges
from swarmjax.study.evaluate import METRICS, Entrant, combine, evaluate, evaluate_entrants, interval95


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

    result = evaluate(
        env, random_policy, scenarios=bank, episodes=24, seeds=3, key=jax.random.key(0), params_fn=params_fn
    )
    assert talents and result["episodes"] == 72 and result["seeds"] == 3 and len(result["per_seed"]) == 3
    assert 0.0 <= result["success_rate"] <= 1.0 and 0.0 <= result["survival_rate"] <= 1.0
    assert -1.0 <= result["reward_mean"] <= 2.0
    for metric in METRICS:
        for interval in ("ci95", "ci95_seeds"):
            low, high = result[interval][metric]
            if result[metric] is not None and low is not None:
                assert low <= result[metric] + 1e-9 and result[metric] <= high + 1e-9
    assert result["decisions_mean"] > 1
    per_scenario = result["per_scenario_success"]
    # 24 episodes per seed over 4 scenarios: each scenario met 6 times per seed, so its rates average to the pool's.
    assert len(per_scenario) == bank.num_scenarios and all(0.0 <= r <= 1.0 for r in per_scenario)
    np.testing.assert_allclose(np.mean(per_scenario), result["success_rate"])


def episode_arrays(success, reward=None):
    n = len(success)
    return {"success": np.asarray(success, bool), "reward": np.zeros(n) if reward is None else np.asarray(reward),
            "survival": np.ones(n), "time_s": np.arange(n, dtype=float), "decisions": np.ones(n)}


def test_per_scenario_success_pools_each_scenarios_episodes_over_seeds():
    # Scenario of episode i is i mod 3; the second seed's 4th episode wraps round to scenario 0.
    result = combine([episode_arrays([1, 0, 0]), episode_arrays([0, 0, 1, 1])], num_scenarios=3)
    assert result["per_scenario_success"] == [2 / 3, 0.0, 0.5]
    assert combine([episode_arrays([1])], num_scenarios=2)["per_scenario_success"] == [1.0, None]
    assert "per_scenario_success" not in combine([episode_arrays([1])])


def test_seeds_that_rescue_the_same_episodes_still_get_the_tests_interval():
    """Three seeds that win the same 7 of 8 scenarios, every time: the seeds' t-interval has no
    width, the bootstrap over the scenarios and episodes has; one seed gets no t-interval at all."""
    won = np.arange(24) % 8 != 5
    seeds = [episode_arrays(won, reward=np.linspace(0.0, 1.0, 24)) for _ in range(3)]
    result = combine(seeds, num_scenarios=8)
    assert result["ci95_seeds"]["success_rate"] == [result["success_rate"]] * 2
    low, high = result["ci95"]["success_rate"]
    assert low < result["success_rate"] < high
    widths = {metric: high - low for metric, (low, high) in result["ci95"].items()}
    assert widths["reward_mean"] > 0 and widths["completion_time_s"] > 0
    # Every robot of every one of the 72 episodes came back: the rule of three's 3 / 72 below 1.
    assert result["ci95"]["survival_rate"] == pytest.approx([1.0 - 3 / 72, 1.0])
    alone = combine(seeds[:1], num_scenarios=8)
    assert alone["ci95_seeds"]["success_rate"] == [None, None] and None not in alone["ci95"]["success_rate"]
    # Completion time is a mean over the successes only.
    assert alone["completion_time_s"] == pytest.approx(np.arange(24)[won].mean())
    assert combine([episode_arrays([False, False])])["ci95"]["completion_time_s"] == [None, None]


def test_interval_is_the_student_t_interval_and_absent_below_two_seeds():
    low, high = interval95([0.6, 0.7, 0.8])
    half = 4.303 * 0.1 / np.sqrt(3)  # t(0.975, 2 dof) x sample std / sqrt(n)
    np.testing.assert_allclose([low, high], [0.7 - half, 0.7 + half], rtol=1e-3)
    assert interval95([0.7]) == [None, None] and interval95([]) == [None, None]
    assert interval95([0.7, float("nan")]) == [None, None]


def test_policies_tested_together_meet_what_each_meets_alone(setup):
    """One batch of several policies (how a study tests its four) plays, for each policy, exactly
    the episodes its own evaluation plays: same keys, same scenarios, same outcomes."""
    env, bank = setup
    traces = []

    def greedy(_params, key, obs):
        traces.append(True)  # runs only while JAX traces
        return greedy_policy(key, obs)

    entrants = {
        "greedy": Entrant(greedy, seeds=2),
        "greedy_again": Entrant(greedy, seeds=2),  # same function: one batch, one trace
        "random": Entrant(lambda _p, k, obs: random_policy(k, obs), seeds=3),
    }
    # Recording an episode for a replay changes nothing else.
    together = evaluate_entrants(
        env, entrants, scenarios=bank, episodes=6, key=jax.random.key(1), replay={"greedy": (1, 2)}, keep_outcomes=True
    )
    assert len(traces) == 1
    # The kept outcomes are the episodes the result pools, seed by seed, with their scenario and seed.
    kept = together["random"].pop("outcomes")
    np.testing.assert_array_equal(kept["scenario"], np.tile(np.arange(6) % bank.num_scenarios, 3))
    np.testing.assert_array_equal(kept["seed"], np.repeat(np.arange(3), 6))
    assert kept["success"].mean() == together["random"]["success_rate"]
    assert [kept["success"][kept["seed"] == k].mean() for k in range(3)] == [
        s["success_rate"] for s in together["random"]["per_seed"]
    ]
    assert together["greedy_again"]["per_seed"] == together["greedy"]["per_seed"]  # same keys, same episodes
    alone = evaluate(env, greedy_policy, scenarios=bank, episodes=6, seeds=2, key=jax.random.key(1))
    assert together["random"]["seeds"] == 3 and together["greedy"]["episodes"] == 12
    for mine, own in zip(together["greedy"]["per_seed"], alone["per_seed"]):
        assert mine["success_rate"] == own["success_rate"] and mine["completion_time_s"] == own["completion_time_s"]
        assert mine["reward_mean"] == pytest.approx(own["reward_mean"], abs=1e-6)
    assert together["greedy"]["decisions_mean"] == alone["decisions_mean"]

    # The recorded episode is what a plain host loop over the same episode plays, order by order.
    seed_key = jax.random.split(jax.random.key(1), 2)[1]
    reset_key = jax.random.split(jax.random.split(seed_key, 3)[0], 6)[2]
    scenario = bank.get(2)
    state, ts = env.reset_to(reset_key, env.default_params(), scenario)
    step = jax.jit(env.step)
    orders = []
    while not bool(state.done):
        who = int(state.acting)
        node = int(state.platoons.node[who])
        state, ts = step(state, greedy_policy(None, ts.observation))
        orders.append((who, int(state.platoons.path[who]), node, int(state.platoons.goal[who])))
    want = trajectory(env, scenario, np.asarray(orders).reshape(-1, 4), state)
    got = together["greedy"]["replay"]
    assert got.routes == want.routes and got.decisions == want.decisions == len(orders) > 0
    assert (got.success, got.time_s) == (want.success, want.time_s)
    np.testing.assert_array_equal(got.dead, want.dead)
    with pytest.raises(SwarmjaxError, match="to replay"):
        evaluate_entrants(env, entrants, scenarios=bank, episodes=6, key=jax.random.key(1), replay={"greedy": (2, 0)})


def test_bad_arguments(setup):
    env, bank = setup
    with pytest.raises(SwarmjaxError):
        evaluate(env, random_policy, scenarios=bank, episodes=0, seeds=1, key=jax.random.key(0))
    with pytest.raises(SwarmjaxError):
        none = {"none": Entrant(random_policy, seeds=0)}
        evaluate_entrants(env, none, scenarios=bank, episodes=4, key=jax.random.key(0))


def test_cli_flies_a_baseline_with_given_talents(capsys, tmp_path):
    """``evaluate --policy greedy --talents``: a slow body takes the greedy commander longer on the
    shipped test bank (the same 40 missions, so the comparison is paired; on the paper's mission the
    success rate itself does not move with the talents, ``docs/results.md``), and bad talents or
    talents with a RUN are one error line each. ``--replay`` animates an episode or draws it."""
    from PIL import Image

    from swarmjax.cli import main

    def success(*extra):
        args = ["evaluate", "--policy", "greedy", "--episodes", "40", "--seeds", "1", "--json", *extra]
        assert main(args) == 0
        return json.loads(capsys.readouterr().out)

    gif, png = tmp_path / "replay.gif", tmp_path / "replay.png"
    default, poor = success("--replay", str(gif)), success("--talents", "0.1,16,3000", "--replay", str(png))
    with Image.open(gif) as frames, Image.open(png) as still:
        assert frames.n_frames > 2 and still.format == "PNG" and default["replay"] == str(gif)
    assert poor["talents"] == {"search_speed": pytest.approx(0.1), "cruise_speed_mps": 16.0, "range_m": 3000.0}
    assert poor["completion_time_s"] > default["completion_time_s"] + 5.0
    for bad in (["--policy", "greedy", "--talents", "1,2"], ["--policy", "random", "--talents", "2,20,5000"],
                [str(tmp_path), "--talents", "0.5,20,5000"], ["--policy", "greedy", "--replay", "replay.avi"]):
        assert main(["evaluate", *bad]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 4 and all(line.startswith("error: ") for line in errors)


def test_batches_played_in_blocks_meet_what_one_program_plays_and_share_the_simulator(setup, monkeypatch):
    """``play_in_blocks`` (how an evaluation runs) against ``play`` (one ``lax.while_loop``): the
    same episodes end the same way, block boundaries, the padded last block and a recorded
    episode in the second block included; two batches of other banks and policies step through
    the same two compiled simulator programs."""
    module = importlib.import_module("swarmjax.study.evaluate")  # the package exports a function of its name
    env, bank = setup
    monkeypatch.setattr(module, "EPISODE_BLOCK", 8)  # 4 seeds x 3 episodes: blocks of 8 and 4
    entrants = [
        Entrant(lambda _p, k, obs: greedy_policy(k, obs), seeds=2, talents=np.array([[0.2, 18.0, 4000.0]] * 2)),
        Entrant(lambda _p, k, obs: random_policy(k, obs), seeds=2),
    ]
    keys = [jax.random.split(jax.random.key(3), 2), jax.random.split(jax.random.key(4), 2)]
    record = [(1, 1, 0)]  # flat episode 8: the second block
    (g, r), (orders, finals) = module.play_in_blocks(env, bank, entrants, keys, 3, record)
    [g_ref, r_ref], (orders_ref, finals_ref) = jax.jit(
        lambda ks: module.play(env, bank, entrants, ks, 3, record)
    )(keys)
    assert g["success"].shape == (2, 3)
    for mine, ref in ((g, g_ref), (r, r_ref)):
        for name in ("success", "decisions", "failure_cause"):
            np.testing.assert_array_equal(mine[name], ref[name], err_msg=name)
        for name in ("reward", "survival", "time_s", "split_s"):
            np.testing.assert_allclose(mine[name], ref[name], rtol=1e-5, atol=1e-4, err_msg=name)
    np.testing.assert_array_equal(orders, orders_ref)
    np.testing.assert_array_equal(finals.steps, finals_ref.steps)

    simulator = module._simulator(env)

    def compiled():
        return [(p._tuned or p._plain)._cache_size() for p in (simulator.reset, simulator.step)]

    before = compiled()
    # Another environment on a copy of the map, with a bank of 3 scenarios (9 episodes: blocks of 8 and 1).
    other = BankGenerator(jax.tree.map(lambda x: x[:3], bank.bank))
    other_env = SwarmEnv(jax.tree.map(np.array, env.city), env.config, other)
    greedy = Entrant(lambda _p, k, obs: greedy_policy(k, obs), seeds=3)
    module.play_in_blocks(other_env, other, [greedy], [jax.random.split(jax.random.key(5), 3)], 3)
    assert module._simulator(other_env) is simulator and compiled() == before
