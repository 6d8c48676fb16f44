"""The trained design landscape at a tiny scale: each lane trains what its design trains alone, the
oracle and the best 5 km point are picked on training scenarios, a re-run reuses every stage,
co-design's regret is measured against the oracle, and bad input is one ``error:`` line.

The module trains one tiny landscape (a 2 x 2 lattice and one 5 km point, 2 seeds each: 10 lanes
of a width-8 network, 128 decisions per lane) and shares it between the tests."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax.cli import main
from swarmjax.design.pareto import DEFAULT_PATH
from swarmjax.errors import SwarmjaxError
from swarmjax.study.codesign import StudyConfig
from swarmjax.study.intervals import read_outcomes, write_outcomes
from swarmjax.study.landscape import (
    LandscapeConfig,
    codesign_against_landscape,
    landscape_points,
    lattice_success,
    run_landscape,
)
from swarmjax.train import config as train_config
from swarmjax.train.run import load_run, talent_space, train_run

TINY = train_config.QUICK.replace(
    update_epochs=1, num_minibatches=2, width=8, moments=2, hops=1, heads=2, num_envs=8, num_steps=8
)
SMALL = dict(grid=2, curve_points=1, seeds=2, episodes=8, selection_episodes=8, steps=128)


@pytest.fixture(scope="module")
def tiny():
    mp = pytest.MonkeyPatch()
    mp.setitem(train_config.PRESETS, "quick", TINY)
    yield LandscapeConfig(**SMALL)
    mp.undo()


@pytest.fixture(scope="module")
def landscape(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("landscape")
    return out, run_landscape(out, tiny, log=lambda s: None, progress=False)


def test_every_point_is_trained_tested_and_the_oracle_picked_on_training_scenarios(landscape, tiny):
    out, summary = landscape
    points = summary["points"]
    assert [p["set"] for p in points] == ["surface"] * 4 + ["along_5km_curve"]
    assert json.loads((out / "landscape.json").read_text()) == summary
    assert (out / "fig_landscape.png").read_bytes()[:4] == b"\x89PNG"
    for p in points:
        assert len(p["per_seed_success"]) == tiny.seeds and 0 <= p["success"] <= 1
        assert p["ci95"][0] <= p["success"] <= p["ci95"][1]
    # The picks follow the training-scenario episodes, not the test's.
    rank = lambda p: (p["selection_success"], p["selection_reward"])  # noqa: E731
    assert rank(summary["oracle"]) == max(map(rank, points))
    assert summary["best_5km"]["set"] == "along_5km_curve"
    headroom = np.mean(summary["oracle"]["per_seed_success"]) - np.mean(summary["best_5km"]["per_seed_success"])
    assert summary["headroom"]["difference"] == pytest.approx(headroom)
    lo, hi = summary["headroom"]["ci95"]
    assert lo <= summary["headroom"]["difference"] <= hi
    # Every point's episodes are kept, seed by seed, for the paired intervals.
    kept = read_outcomes(out / "evaluate" / "outcomes.npz")
    assert set(kept) == {p["name"] for p in points}
    assert all(len(o["success"]) == tiny.seeds * tiny.episodes for o in kept.values())


def test_the_lattice_surface_meets_every_lattice_point_and_averages_between_them(landscape):
    _, summary = landscape
    lattice = [p for p in summary["points"] if p["set"] == "surface"]
    at_points = lattice_success(summary, [p["y"] for p in lattice])
    np.testing.assert_allclose(at_points, [p["success"] for p in lattice])
    assert lattice_success(summary, [0.5, 0.5]) == pytest.approx(np.mean([p["success"] for p in lattice]))


def test_a_lane_trains_what_its_design_trains_alone(landscape, tiny, tmp_path):
    out, _ = landscape
    _, lanes, talents, _ = load_run(out / "train")
    point = 3
    design = landscape_points(tiny)[point]["talents"]
    np.testing.assert_allclose(talents[point * 2 : point * 2 + 2], np.stack([design, design]), rtol=1e-6)
    # The same design as a run of its own, two seeds, the study's program and seeds.
    config = tiny.train_config()
    alone_talents = {**talent_space(config), "fixed_talents": jnp.asarray(design)}
    train_run(tmp_path / "alone", config, seeds=2, talents=alone_talents, progress=False)
    _, alone, _, _ = load_run(tmp_path / "alone")
    for a, b in zip(jax.tree.leaves(alone), jax.tree.leaves(lanes)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b[point * 2 : point * 2 + 2]), rtol=1e-4, atol=1e-5)


def test_rerun_reuses_every_stage(landscape, tiny):
    out, summary = landscape
    lines = []
    assert run_landscape(out, tiny, log=lines.append, progress=False) == summary
    assert sum("reused" in line for line in lines) == 4


def _study_like(tmp_path, summary, out, flown: str, per_seed_talents) -> tuple[StudyConfig, dict]:
    """A finished study's results whose co-design policy played exactly as landscape point ``flown``."""
    kept = read_outcomes(out / "evaluate" / "outcomes.npz")
    write_outcomes(tmp_path / "outcomes.npz", {"codesign": kept[flown]})
    point = next(p for p in summary["points"] if p["name"] == flown)
    run = tmp_path / "train_codesign"
    run.mkdir()
    (run / "talents.json").write_text(json.dumps({"seed": 1}))
    rows = [{"update": u, "seed": s, **t} for u in (1, 2) for s, t in enumerate(per_seed_talents)]
    (run / "metrics.jsonl").write_text("\n".join(map(json.dumps, rows)) + "\n")
    results = {
        "evaluate": {"outcomes": str(tmp_path / "outcomes.npz"),
                     "codesign": {"per_seed": [{"success_rate": v} for v in point["per_seed_success"]]}},
        "pareto": {"model": str(DEFAULT_PATH)},
        "train_codesign": {"run": str(run), "per_seed": per_seed_talents},
    }  # fmt: skip
    return StudyConfig(steps=SMALL["steps"], episodes=SMALL["episodes"]), results


def test_regret_is_zero_at_the_oracle_and_the_headroom_at_the_best_5km_point(landscape, tmp_path):
    out, summary = landscape
    oracle, best = summary["oracle"], summary["best_5km"]
    cfg, results = _study_like(tmp_path / "a", summary, out, oracle["name"], [oracle["talents"]] * 2)
    at_oracle = codesign_against_landscape(out, cfg, results)
    lo, hi = at_oracle["regret"]["ci95"]
    assert at_oracle["regret"]["difference"] == 0.0 and lo < 0.0 < hi  # no episode differs: rule of three
    assert at_oracle["distance_to_oracle"]["mean"] == pytest.approx(0.0, abs=1e-4)
    assert at_oracle["same_decoder"] and np.asarray(at_oracle["trajectory"]).shape == (2, 2)
    cfg, results = _study_like(tmp_path / "b", summary, out, best["name"], [best["talents"]] * 2)
    at_best = codesign_against_landscape(out, cfg, results)
    assert at_best["regret"]["difference"] == pytest.approx(summary["headroom"]["difference"])
    assert at_best["codesign_minus_best_5km"]["difference"] == 0.0
    # A study of other test episodes is refused, by name.
    with pytest.raises(SwarmjaxError, match="episodes"):
        codesign_against_landscape(out, StudyConfig(steps=SMALL["steps"], episodes=9), results)


def test_cli_bad_input_is_one_error_line(tmp_path, capsys):
    for argv in (["--grid", "1"], ["--mission", "nowhere"], ["--seeds", "0"], ["--set", "mode=fixed"]):
        assert main(["landscape", "--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ")
    assert not (tmp_path / "x").exists()
