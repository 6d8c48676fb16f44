"""The experiment scripts: the ablation sweep's ``--set`` overrides (typed, checked) and clear refusals."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmjax.errors import SwarmjaxError
from swarmjax.study.ablations import AblationConfig, parse_variant, variant
from swarmjax.train.config import QUICK, TrainConfig, parse_overrides

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


def test_overrides_take_their_fields_types_and_reach_every_variant():
    overrides = parse_overrides(["num_steps=16", "lr=5e-4", "anneal_lr=False", "encoder=mlp"])
    assert overrides == (("num_steps", 16), ("lr", 5e-4), ("anneal_lr", False), ("encoder", "mlp"))
    cfg = AblationConfig(variants=("codesign", "fixed_talents"), transfers=(), overrides=overrides)
    for name in cfg.variants:
        train = cfg.train_config(name)
        assert (train.num_steps, train.lr, train.anneal_lr, train.network.encoder) == (16, 5e-4, False, "mlp")
    assert cfg.train_config("fixed_talents").mode == "fixed"


def test_the_network_settings_read_and_write_flat():
    config = QUICK.replace(width=16, heads=2, lr=5e-4)
    assert (config.network.width, config.network.heads, config.network.hops, config.lr) == (16, 2, 1, 5e-4)
    flat = config.to_dict()
    assert "network" not in flat and (flat["width"], flat["lr"]) == (16, 5e-4)
    assert TrainConfig.from_dict(json.loads(json.dumps(flat))) == config
    with pytest.raises(SwarmjaxError, match="divisible by heads"):
        QUICK.replace(heads=5)
    with pytest.raises(SwarmjaxError, match="unknown training settings: network"):
        TrainConfig.from_dict({"network": {}})


def test_a_variant_is_data_from_python_or_the_command_line():
    assert parse_variant("low_lr:lr=5e-4,anneal_lr=false") == variant("low_lr", lr=5e-4, anneal_lr=False)
    cfg = AblationConfig(variants=("codesign",), custom=(variant("low_lr", lr=5e-4),), transfers=())
    assert cfg.names == ["codesign", "low_lr"]
    assert cfg.train_config("low_lr").lr == 5e-4 and cfg.train_config("codesign").lr != 5e-4


@pytest.mark.parametrize(
    "custom, message",
    [((variant("codesign", lr=1e-3),), "is taken"), ((variant("a", lr=1e-3), variant("a", lr=2e-3)), "is taken"),
     ((variant("a", learning_rate=1e-3),), "learning_rate"), ((variant("a"),), "must change")],
)
def test_bad_custom_variants_are_refused_by_name(custom, message):
    with pytest.raises(SwarmjaxError, match=message):
        AblationConfig(custom=custom, transfers=())


@pytest.mark.parametrize("text, message", [("low_lr", "NAME:FIELD=VALUE"), ("low_lr:lr=fast", "--variant lr wants")])
def test_bad_variant_flags_are_refused(text, message):
    with pytest.raises(SwarmjaxError, match=message):
        parse_variant(text)


@given(
    lr=st.floats(min_value=1e-9, max_value=1.0, allow_nan=False), steps=st.integers(1, 10**6), anneal=st.booleans()
)
def test_overrides_read_back_what_was_written(lr, steps, anneal):
    text = [f"lr={lr!r}", f"num_steps={steps}", f"anneal_lr={str(anneal).lower()}"]
    assert parse_overrides(text) == (("lr", lr), ("num_steps", steps), ("anneal_lr", anneal))


@pytest.mark.parametrize(
    "assignment, message",
    [("num_step=16", "TrainConfig field"), ("num_steps", "FIELD=VALUE"), ("num_steps=1.5", "wants a int"),
     ("anneal_lr=yes", "wants a bool")],
)
def test_bad_overrides_are_refused_by_name(assignment, message):
    with pytest.raises(SwarmjaxError, match=message):
        parse_overrides([assignment])


def test_the_script_refuses_a_bad_override_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.run(
        [sys.executable, str(EXPERIMENTS / "ablations.py"), "--variants", "codesign", "--transfers", "",
         "--set", "num_steps=0", "--out", str(out)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["error: TrainConfig.num_steps must be at least 1, got 0"]
    assert not out.exists()


def test_the_paper_reproduction_refuses_a_bad_seed_count_before_running_anything(tmp_path):
    out = tmp_path / "paper"
    proc = subprocess.run(
        [sys.executable, str(EXPERIMENTS / "paper_reproduction.py"), "--seeds", "0", "--out", str(out)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["error: need at least one seed and one episode, got 0 and 250"]
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--test-episodes", "0"], "error: --test-episodes and --train-episodes must be at least 1"),
    ([], "is not a training run (no config.json)"),
])
def test_learned_vs_greedy_refuses_bad_input_with_one_line_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "compare.json"
    proc = subprocess.run(
        [sys.executable, str(EXPERIMENTS / "learned_vs_greedy.py"), str(tmp_path / "no-run"), *args, "--out", str(out)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    [line] = proc.stderr.strip().splitlines()
    assert line.startswith("error: ") and message in line
    assert not out.exists()


@pytest.mark.parametrize("is_run, args, message", [
    (True, ["--episodes", "0"], "error: --episodes must be at least 1"),
    (True, ["--seed-index", "3"], "error: --seed-index must be in 0..2, got 3"),
    (False, [], "is not a training run (no config.json)"),
])
def test_scenario_orders_refuses_bad_input_with_one_line_and_writes_nothing(tmp_path, is_run, args, message):
    run = tmp_path / "run"
    run.mkdir()
    if is_run:
        (run / "config.json").write_text(json.dumps({"seeds": 3, "map": None, "train": {}}))
    out = tmp_path / "orders.json"
    script = EXPERIMENTS / "scenario_orders.py"
    command = [sys.executable, str(script), str(run), "--scenario", "1", *args, "--out", str(out)]
    proc = subprocess.run(command, capture_output=True, text=True)
    assert proc.returncode == 2
    [line] = proc.stderr.strip().splitlines()
    assert line.startswith("error: ") and message in line
    assert not out.exists()
