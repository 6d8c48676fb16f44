"""The nested baseline at a tiny scale: population training equals per-design training, infeasible
designs are masked, a population split over two devices trains as on one, a killed search resumes
where it stopped, the study writes its report, and bad input is one ``error:`` line.

Every test shares one set of compiled population programs (4 lanes, a width-8 network, 2 PPO
updates of 8 x 8 decisions per design), so the module compiles the population programs once."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.cli import main
from swarmjax.design import nsga2, quadcopter
from swarmjax.errors import SwarmjaxError
from swarmjax.study import nested
from swarmjax.study.stages import run_stages
from swarmjax.train import config as train_config
from swarmjax.train.run import load_run
from two_devices import run_on_two_devices

TINY = train_config.QUICK.replace(
    update_epochs=1, num_minibatches=2, width=8, moments=2, hops=1, heads=2, train_scenarios=30
)
SMALL = dict(
    population=4, generations=2, steps=128, num_envs=8, num_steps=8, fitness_episodes=8, episodes=8, throughput=(4,)
)
EVAL_KEYS = {"episodes", "success_rate", "reward_mean", "survival_rate", "completion_time_s", "ci95"}


@pytest.fixture(scope="module")
def tiny():
    """The ``quick`` training preset shrunk for the whole module."""
    mp = pytest.MonkeyPatch()
    mp.setitem(train_config.PRESETS, "quick", TINY)
    yield nested.NestedConfig(**SMALL)
    mp.undo()


@pytest.fixture(scope="module")
def study(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("nested")
    return out, nested.run_nested(out, tiny, log=lambda s: None, progress=False)


def test_report_has_the_expected_keys_and_figures(study, tiny):
    out, report = study
    assert EVAL_KEYS <= set(report["nested"]) and report["nested"]["seeds"] == tiny.population
    assert set(report["talents"]) == {"search_speed", "cruise_speed_mps", "range_m"}
    assert set(report["morphology"]) == set(quadcopter.VARIABLES)
    assert {"search", "final", "evaluate", "throughput", "total"} <= set(report["timings_s"])
    compute = report["compute"]
    assert compute["designs_evaluated"] == 8 and compute["env_steps_search"] == 8 * 128
    assert [r["population"] for r in report["throughput"]] == [4]
    cost = report["cost_model"]
    assert cost["paper_estimate_hours"] == 2333.0 and cost["hours_this_machine"] > 0
    assert cost["paper_protocol"]["designs"] == 120 * 40
    for name in report["figures"].values():
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert "## Cost model" in (out / "report.md").read_text()
    assert json.loads((out / "report.json").read_text()) == report
    history = json.loads((out / "search" / "history.json").read_text())
    assert [h["generation"] for h in history] == [1, 2]
    for h in history:
        assert np.asarray(h["designs"]).shape == (4, quadcopter.N_VARIABLES)
        assert np.asarray(h["talents"]).shape == (4, 3)
        assert len(h["success_rate"]) == len(h["feasible"]) == 4
    # The best design's policy is an ordinary run: `swarmjax evaluate DIR/final` can read it.
    _, _, talents, chosen = load_run(out / "final")
    assert talents.shape == (tiny.population, 3) and chosen["mode"] == "fixed"


def test_rerun_reuses_every_stage(study, tiny):
    out, report = study
    lines = []
    again = nested.run_nested(out, tiny, log=lines.append, progress=False)
    assert sum("reused" in line for line in lines) == 4
    assert again["nested"] == report["nested"] and again["design"] == report["design"]


def test_the_cost_model_counts_designs_trained_side_by_side():
    from swarmjax.study.nested_report import paper_protocol_cost

    # 1,000 decisions/s over 4 lanes, 10 decisions per episode: a design is 200,000 decisions, so
    # 200 s of the machine, and one takes 800 s from start to end with three others beside it.
    four = paper_protocol_cost(1000.0, 4, 10.0, other_s_per_design=5.0)
    assert four["seconds_per_design"] == pytest.approx(205.0)
    assert four["design_latency_s"] == pytest.approx(820.0)
    assert four["hours_per_generation"] == pytest.approx(120 * 205.0 / 3600)
    assert four["hours_this_machine"] == pytest.approx(120 * 40 * 205.0 / 3600)
    assert four["codesign_training_hours_this_machine"] == pytest.approx(3_000_000 / 1000.0 / 3600)
    # The machine's rate sets the run's length; how it is split over lanes only sets the latency.
    one = paper_protocol_cost(1000.0, 1, 10.0, other_s_per_design=5.0)
    assert one["hours_this_machine"] == pytest.approx(four["hours_this_machine"])
    assert one["design_latency_s"] == pytest.approx(205.0)


def test_population_training_equals_training_one_design(tiny):
    programs = nested._programs(tiny)
    key = jax.random.PRNGKey(3)
    designs = nested.initial_designs(jax.random.PRNGKey(4), tiny.population)
    result = nested.evaluate_population(programs, designs, key)
    lane = 2
    # The keys evaluate_population gives lane 2, and one design trained alone with them.
    k_train = jax.vmap(jax.random.split)(jax.random.split(key, tiny.population))[lane, 0]
    alone, _ = jax.jit(programs.trainer.train)(k_train, jnp.asarray(result.talents[lane]))
    for a, b in zip(jax.tree.leaves(alone.params), jax.tree.leaves(result.state.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b[lane]), rtol=1e-4, atol=1e-5)


def test_a_population_split_over_two_devices_trains_as_on_one(tiny):
    # Two host devices need a process of their own; the one-device reference is this process's
    # programs, which the module compiles anyway (compiling both in the child doubled its time).
    two = run_on_two_devices(
        """
        import json
        import jax, numpy as np
        from test_nested import SMALL, TINY
        from swarmjax.study import nested
        from swarmjax.train import config as train_config
        from swarmjax.train.run import training_env
        train_config.PRESETS["quick"] = TINY
        cfg = nested.NestedConfig(**SMALL)
        env = training_env(cfg.train_config(), None)
        programs = nested.PopulationPrograms(cfg.train_config(), env, cfg.fitness_episodes, 2)
        designs = nested.initial_designs(jax.random.PRNGKey(4), cfg.population)
        result = nested.evaluate_population(programs, designs, jax.random.PRNGKey(3))
        # Lanes cut from a larger population, as the throughput stage cuts them: the first two
        # of four sit on one device, to be split again; a single lane runs on one device.
        rows = nested.measure_throughput(programs, (1, 2, 4), rounds=1, log=lambda s: None)
        print(json.dumps({
            "params": [np.asarray(x).tolist() for x in jax.tree.leaves(result.state.params)],
            "success": [f["success_rate"] for f in result.fitness],
            "devices": len(jax.tree.leaves(result.state.params)[0].sharding.device_set),
            "throughput_devices": [r["devices"] for r in rows],
        }))
        """,
        timeout=600,
    )
    designs = nested.initial_designs(jax.random.PRNGKey(4), tiny.population)
    programs = nested._programs(tiny)
    one = nested.evaluate_population(programs, designs, jax.random.PRNGKey(3))
    assert len(jax.tree.leaves(one.state.params)[0].sharding.device_set) == 1
    assert [programs.lane_devices(p) for p in (1, 2, 4)] == [1, 1, 1]  # what the throughput rows report
    assert two["devices"] == 2 and two["throughput_devices"] == [1, 2, 2]  # the lanes did live on both devices
    for a, b in zip(jax.tree.leaves(one.state.params), two["params"]):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
    assert [f["success_rate"] for f in one.fitness] == pytest.approx(two["success"], abs=1e-6)


def test_infeasible_designs_are_masked_and_lose(tiny):
    programs = nested._programs(tiny)
    designs = nested.initial_designs(jax.random.PRNGKey(5), tiny.population)
    # Smallest motors carrying the heaviest battery and payload cannot reach thrust-to-weight 2.
    weak = designs[0].copy()
    weak[[quadcopter.MOTOR_POWER, quadcopter.BATTERY_CAPACITY, quadcopter.CELLS, quadcopter.PAYLOAD]] = [100, 16, 6, 2]
    designs[-1] = weak
    result = nested.evaluate_population(programs, designs, jax.random.PRNGKey(6))
    assert result.feasible.tolist() == [True, True, True, False]
    assert result.constraints[-1].max() > 0 and result.fitness[-1] is None
    assert all(f is not None and np.isfinite(f["reward_mean"]) for f in result.fitness[:-1])
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(result.state.params))
    # The single-objective GA ranks by reward alone; both give untrained designs the worst score.
    ga = nested.objectives("ga", result)
    assert ga.shape == (4, 1) and ga[-1, 0] == 1.0 and (ga[:-1, 0] <= 1.0).all()
    f = nested.objectives("nsga2", result)
    np.testing.assert_array_equal(f[-1], [0.0, 1.0])
    bounds = nsga2.default_params(quadcopter.LOWER, quadcopter.UPPER)
    x, g = jnp.asarray(designs), jnp.asarray(result.constraints)
    state = jax.jit(nsga2.init)(x, jnp.asarray(f), g, bounds)
    # Deb's rules: the infeasible design ranks behind every feasible one, and is never the pick.
    violated = np.asarray(state.violation) > 0
    assert violated.sum() == 1 and np.asarray(state.rank)[violated][0] == np.asarray(state.rank).max()
    assert not violated[nested.best_index(np.asarray(state.f), ~violated)]
    with pytest.raises(SwarmjaxError, match="no feasible design"):
        nested.best_index(np.zeros((3, 2)), np.zeros(3, bool))


def test_a_killed_search_resumes_where_it_stopped(study, tiny, tmp_path, monkeypatch):
    out, _ = study
    real = nested.evaluate_population
    calls = {"n": 0}

    def killed_in_second_generation(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(nested, "evaluate_population", killed_in_second_generation)
    stages = nested.nested_stages(tiny, compare=False, log=lambda s: None, progress=False)[:1]
    with pytest.raises(KeyboardInterrupt):
        run_stages(tmp_path, stages, {"tiny": True}, log=lambda s: None)
    assert len(json.loads((tmp_path / "search" / "history.json").read_text())) == 1
    monkeypatch.setattr(nested, "evaluate_population", real)
    run_stages(tmp_path, stages, {"tiny": True}, log=lambda s: None)
    resumed = json.loads((tmp_path / "search" / "history.json").read_text())
    whole = json.loads((out / "search" / "history.json").read_text())
    for a, b in zip(resumed, whole):
        assert a["designs"] == b["designs"] and a["success_rate"] == b["success_rate"]


def test_cli_bad_input_is_one_error_line(tmp_path, capsys):
    missing = tmp_path / "missing.npz"
    assert main(["nested", "--map", str(missing), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "a").exists()
    assert main(["nested", "--population", "1", "--out", str(tmp_path / "b")]) == 2
    assert "population must be at least 2" in capsys.readouterr().err
    assert main(["nested", "--devices", "none", "--out", str(tmp_path / "d")]) == 2
    assert "--devices must be a positive count or 'auto'" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
    with pytest.raises(SystemExit) as exit_info:
        main(["nested", "--throughput", "one,two", "--out", str(tmp_path / "c")])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.startswith("error: ")
