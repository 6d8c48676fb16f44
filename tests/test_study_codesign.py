"""The co-design study end to end at a tiny scale: every stage runs, the report has the SPEC keys."""

import json

import pytest

from swarmjax.study.codesign import StudyConfig, run_codesign

TIMING_KEYS = {"pareto", "train_codesign", "train_fixed", "finalize", "evaluate", "total"}
EVAL_KEYS = {"episodes", "success_rate", "reward_mean", "survival_rate", "completion_time_s", "ci95"}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    cfg = StudyConfig(
        preset="quick", seeds=1, episodes=8, steps=4096, pareto_runs=2, pareto_pop=24, pareto_gens=6,
        mdpso_pop=16, mdpso_iters=6,
    )
    return out, cfg, run_codesign(out, cfg, log=lambda s: None)


def test_report_has_the_spec_keys_and_figures(study):
    out, _, report = study
    assert EVAL_KEYS <= set(report["codesign"]) and EVAL_KEYS <= set(report["fixed"])
    assert set(report["talents"]) == {"search_speed", "cruise_speed_mps", "range_m"}
    assert TIMING_KEYS <= set(report["timings_s"])
    assert set(report["morphology"]) >= {"arm_length_m", "propeller_diameter_in", "payload_kg"}
    for name in report["figures"].values():
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert "## Cost" in (out / "report.md").read_text()
    assert json.loads((out / "report.json").read_text()) == report


def test_rerun_reuses_every_stage(study):
    out, cfg, report = study
    lines = []
    assert run_codesign(out, cfg, log=lines.append) == report
    assert all("reused" in line for line in lines) and len(lines) == 6


def test_one_training_seed_gets_no_interval_and_no_claim_of_one(study):
    _, _, report = study
    assert report["codesign"]["ci95"]["success_rate"] == [None, None]
    assert "one training seed each (no interval over seeds)" in report["effect"]
    assert "do not overlap" not in report["effect"]
