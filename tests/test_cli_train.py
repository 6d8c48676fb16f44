"""``swarmjax train`` end to end on the real simulator and Pareto model: the run layout, a kill and
``--resume`` ending where an uninterrupted run ends, the trained policy, and errors.

(That training improves on its untrained start is tested in ``test_ppo.py`` on a toy task, where a
few seconds of training give a clear signal; on the real simulator it takes minutes, see the
benchmarks and ``docs/training.md``.)"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarmjax
from swarmjax.cli import main
from swarmjax.design import pareto
from swarmjax.env import EnvConfig
from swarmjax.env.types import TALENT_NAMES, EnvParams
from swarmjax.errors import SwarmjaxError
from swarmjax.scenario.banks import scenario_bank
from swarmjax.train import config as train_config
from swarmjax.train import progress
from swarmjax.devices import auto_devices, use_devices
from swarmjax.train.checkpoint import CheckpointStore
from swarmjax.train.run import build_env, load_policy, training_env

#: What ``--preset quick`` means in these tests: the real simulator with a tiny network.
TINY = train_config.QUICK.replace(
    total_steps=32 * 16 * 4, num_envs=32, num_steps=16, update_epochs=4, num_minibatches=2,
    width=8, moments=2, hops=1, heads=2, lr=3e-3, train_scenarios=30,
)  # fmt: skip
SEEDS = 2


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An uninterrupted run, and the same run killed after its first chunk and resumed."""
    mp = pytest.MonkeyPatch()
    mp.setitem(train_config.PRESETS, "quick", TINY)
    base = tmp_path_factory.mktemp("runs")
    args = ["train", "--mode", "codesign", "--seeds", str(SEEDS), "--checkpoint-every", "0", "--no-progress"]
    assert main([*args, "--out", str(base / "whole")]) == 0

    calls = {"n": 0}
    real_update = progress.ProgressBar.update

    def killed_after_first_chunk(self, rows):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        real_update(self, rows)

    mp.setattr(progress.ProgressBar, "update", killed_after_first_chunk)
    assert main([*args, "--out", str(base / "resumed")]) == 130
    mp.setattr(progress.ProgressBar, "update", real_update)
    killed_at = CheckpointStore(base / "resumed" / "checkpoints").latest_step()
    assert main([*args, "--out", str(base / "resumed"), "--resume"]) == 0
    yield base / "whole", base / "resumed", killed_at
    mp.undo()


def test_run_layout(runs):
    whole, _, _ = runs
    for name in ("config.json", "metrics.csv", "metrics.jsonl", "talents.json", "curves.png"):
        assert (whole / name).is_file(), name
    rows = [json.loads(line) for line in (whole / "metrics.jsonl").read_text().splitlines()]
    assert len(rows) == TINY.num_updates * SEEDS
    assert len((whole / "metrics.csv").read_text().splitlines()) == len(rows) + 1
    talents = json.loads((whole / "talents.json").read_text())
    lo, hi = (np.asarray(b) for b in pareto.talent_bounds(pareto.default_pareto()))
    for row in [talents, *talents["per_seed"], *rows]:
        values = np.array([row[name] for name in TALENT_NAMES])
        assert np.all(values >= lo - 1e-3 * np.abs(lo)) and np.all(values <= hi + 1e-3 * np.abs(hi)), row


def test_resume_after_kill_ends_where_an_uninterrupted_run_ends(runs):
    whole, resumed, killed_at = runs
    assert 0 < killed_at < TINY.num_updates  # it really was cut short
    assert (resumed / "metrics.jsonl").read_text() == (whole / "metrics.jsonl").read_text()
    assert (resumed / "talents.json").read_text() == (whole / "talents.json").read_text()
    a = CheckpointStore(whole / "checkpoints").restore_params()
    b = CheckpointStore(resumed / "checkpoints").restore_params()
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(x, y)


def test_load_policy_acts_deterministically_within_the_mask(runs):
    whole, _, _ = runs
    policy_fn, talents = load_policy(whole)
    chosen = json.loads((whole / "talents.json").read_text())
    np.testing.assert_allclose(talents, [chosen[name] for name in TALENT_NAMES], rtol=1e-6)
    env = build_env(None).env
    obs = jax.jit(jax.vmap(lambda k: env.reset(k, EnvParams(talents=jnp.asarray(talents)))[1].observation))(
        jax.random.split(jax.random.PRNGKey(0), 8)
    )
    action = policy_fn(jax.random.PRNGKey(0), obs)
    np.testing.assert_array_equal(action, policy_fn(jax.random.PRNGKey(1), obs))
    assert action.shape == (8,) and bool(jnp.take_along_axis(obs.action_mask, action[:, None], 1).all())


def test_train_json_is_the_talents_document(runs, tmp_path, capsys):
    whole, _, _ = runs
    args = ["train", "--mode", "codesign", "--seeds", str(SEEDS), "--checkpoint-every", "0", "--no-progress"]
    capsys.readouterr()
    assert main([*args, "--json", "--out", str(tmp_path / "again")]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads((whole / "talents.json").read_text())


def test_top_level_load_policy_gives_the_runs_talents_as_params(runs):
    whole, _, _ = runs
    policy_fn, params = swarmjax.load_policy(whole)
    _, talents = load_policy(whole)
    assert isinstance(params, EnvParams)
    np.testing.assert_array_equal(params.talents, talents)


def test_bad_input_is_one_error_line(runs, tmp_path, capsys):
    whole, _, _ = runs
    assert main(["train", "--mode", "codesign", "--out", str(whole), "--no-progress"]) == 2  # exists, no --resume
    assert main(["train", "--mode", "fixed", "--out", str(whole), "--resume", "--no-progress"]) == 2  # other settings
    assert main(["train", "--mode", "codesign", "--steps", "10", "--out", str(tmp_path / "r")]) == 2  # < one update
    for devices in ("two", "0"):
        assert main(["train", "--mode", "codesign", "--devices", devices, "--out", str(tmp_path / "d")]) == 2
    assert main(["codesign", "--devices", "-1", "--out", str(tmp_path / "s")]) == 2
    assert main(["train", "--mode", "codesign", "--train-scenarios", "1001", "--out", str(tmp_path / "b")]) == 2
    assert main(["train", "--mode", "codesign", "--set", "greedy_prior=-1", "--out", str(tmp_path / "g")]) == 2
    missing = str(tmp_path / "none.npz")
    assert main(["train", "--mode", "codesign", "--pareto", missing, "--out", str(tmp_path / "p")]) == 2
    # another Pareto model than the run was trained with
    resume = ["train", "--mode", "codesign", "--seeds", str(SEEDS), "--checkpoint-every", "0", "--no-progress"]
    assert main([*resume, "--resume", "--pareto", str(pareto.DEFAULT_PATH), "--out", str(whole)]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 10 and all(line.startswith("error: ") for line in errors)
    assert "does not exist" in errors[8] and "(pareto_model)" in errors[9]
    assert not any((tmp_path / name).exists() for name in ("d", "s", "b", "g", "p"))


def test_process_flags_are_checked_before_any_process_joins(tmp_path, capsys):
    cases = (
        ["--num-processes", "2"],
        ["--coordinator", "host0"],
        ["--coordinator", "host0:1234", "--num-processes", "2"],
        ["--coordinator", "host0:1234", "--num-processes", "2", "--process-id", "2"],
        ["--coordinator", "auto", "--process-id", "0"],
    )
    for flags in cases:
        assert main(["train", "--mode", "codesign", *flags, "--out", str(tmp_path / "r")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == len(cases) and all(line.startswith("error: ") for line in errors)
    assert not (tmp_path / "r").exists()
    with pytest.raises(SwarmjaxError, match="does not split over 2 processes"):
        use_devices(3, processes=2)
    with pytest.raises(SwarmjaxError, match="trains on all of them"):
        use_devices(2, processes=2)  # this one process stands for two, with one device between them


@pytest.mark.parametrize("command", [["train", "--mode", "fixed"], ["codesign"]])
def test_set_reaches_the_training_config_and_its_own_flags_are_refused(command, tmp_path, monkeypatch, capsys):
    seen = []

    def stop_with(config):
        seen.append(config)
        raise SwarmjaxError("stopped before training")

    monkeypatch.setattr("swarmjax.train.run.train_run", lambda run, config, **kw: stop_with(config))
    monkeypatch.setattr(
        "swarmjax.study.codesign.run_codesign", lambda out, cfg, **kw: stop_with(cfg.train_config("fixed"))
    )
    args = [*command, "--devices", "1", "--out", str(tmp_path / "run")]
    assert main([*args, "--set", "greedy_prior=6", "--set", "lr=5e-4", "--steps", "8192"]) == 2
    [config] = seen
    assert (config.network.greedy_prior, config.lr, config.total_steps, config.mode) == (6.0, 5e-4, 8192, "fixed")
    capsys.readouterr()
    assert main([*args, "--set", "total_steps=8192"]) == 2
    assert main([*args, "--set", "mode=codesign"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert errors[0] == "error: --set total_steps: use --steps" and errors[1].startswith("error: --set mode: ")
    assert len(seen) == 1 and not (tmp_path / "run").exists()


def test_auto_devices_divide_the_environment_batch():
    for num_envs in (1, 7, 128):
        n = auto_devices(num_envs)
        assert 1 <= n <= len(jax.devices()) and num_envs % n == 0


def test_training_draws_fresh_victims_unless_the_config_says_not():
    assert build_env(None).env.generator.shuffle_goals
    assert not build_env(None, fresh_victims=False).env.generator.shuffle_goals


def test_a_larger_training_bank_extends_the_shipped_one_and_bad_sizes_are_refused():
    shipped = build_env(None).env.generator.bank
    assert shipped.goal.shape[0] == 30
    assert training_env(TINY, None) is build_env(None)  # the default bank is built once per process
    larger = training_env(TINY.replace(train_scenarios=33), None).env.generator.bank
    assert larger.goal.shape[0] == 33
    for name in ("bld", "goal", "adv_type", "patrol", "robots", "t_max", "route_dist"):
        np.testing.assert_array_equal(np.asarray(getattr(larger, name))[:30], np.asarray(getattr(shipped, name)))
    # The three new ones are new missions, not copies of the first.
    assert not np.array_equal(np.asarray(larger.bld)[30:], np.asarray(shipped.bld)[:3])
    with pytest.raises(SwarmjaxError, match="train_scenarios"):
        TINY.replace(train_scenarios=0)
    with pytest.raises(SwarmjaxError, match="only the train bank"):
        scenario_bank(build_env(None).env.city, EnvConfig(), "test", size=41)
