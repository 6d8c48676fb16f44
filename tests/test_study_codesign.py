"""The co-design study end to end at a tiny scale: every stage runs, the report has the SPEC keys."""

import contextlib
import json
import logging
import random

import numpy as np
import pytest

from swarmjax import io
from swarmjax.errors import SwarmjaxError
from swarmjax.train.checkpoint import TMP_SUFFIX, CheckpointStore
from swarmjax.study.codesign import StudyConfig, run_codesign
from swarmjax.study.intervals import StratifiedBootstrap, read_outcomes
from swarmjax.study.report import DECIDING_GAP, interval_errors, interval_percent, paper_comparison, scenario_split

TIMING_KEYS = {"pareto", "sensitivity", "train_codesign", "train_fixed", "finalize", "evaluate", "total"}
EVAL_KEYS = {"episodes", "success_rate", "reward_mean", "survival_rate", "completion_time_s", "ci95"}


class AbslWarnings(logging.Handler):
    """Collects the warnings logged through ``absl`` (orbax's logger), which print as ``WARNING:absl:``."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@pytest.fixture(scope="module")
def absl_warnings():
    handler, absl_logger = AbslWarnings(), logging.getLogger("absl")
    absl_logger.addHandler(handler)
    yield handler.messages
    absl_logger.removeHandler(handler)


@pytest.fixture(scope="module")
def study(tmp_path_factory, absl_warnings):
    out = tmp_path_factory.mktemp("study")
    cfg = StudyConfig(
        preset="quick", seeds=1, episodes=8, steps=4096, pareto_runs=2, pareto_pop=24, pareto_gens=6,
        mdpso_pop=16, mdpso_iters=6, sensitivity_episodes=4, sensitivity_points=2,
    )
    return out, cfg, run_codesign(out, cfg, log=lambda s: None)


def test_report_has_the_spec_keys_and_figures(study):
    out, _, report = study
    assert EVAL_KEYS <= set(report["codesign"]) and EVAL_KEYS <= set(report["fixed"])
    assert set(report["talents"]) == {"search_speed", "cruise_speed_mps", "range_m"}
    assert TIMING_KEYS <= set(report["timings_s"])
    # Every stage's compile time is counted, and is a part of its time; training compiles.
    compiling = report["compile_s"]
    assert set(compiling) == set(report["timings_s"]) and compiling["train_codesign"] > 0
    assert all(0 <= compiling[k] <= report["timings_s"][k] for k in compiling)
    assert set(report["morphology"]) >= {"arm_length_m", "propeller_diameter_in", "payload_kg"}
    for name in report["figures"].values():
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert "## Cost" in (out / "report.md").read_text()
    assert json.loads((out / "report.json").read_text()) == report


def test_the_report_names_the_sensitivity_the_fixed_designs_choice_and_the_paired_comparison(study):
    out, cfg, report = study
    sens = report["sensitivity"]
    assert {"range_15km_minus_5km", "ci95", "along_5km_curve", "along_5km_spread_ci95"} <= set(sens)
    assert len(sens["along_5km_curve"]) == cfg.sensitivity_points and sens["episodes"] == cfg.sensitivity_episodes
    selection = report["fixed"]["selection"]
    assert len(selection["candidates"]) == len(selection["scores"]) == cfg.sensitivity_points
    assert selection["scores"][selection["chosen"]] == max(selection["scores"])
    assert len(selection["rewards"]) == cfg.sensitivity_points
    # The fixed training flew the chosen candidate, a 5 km point of the study's own Pareto model.
    chosen = selection["candidates"][selection["chosen"]]
    assert report["fixed_talents"] == pytest.approx(chosen, rel=1e-6)
    assert abs(chosen["range_m"] - cfg.fixed_range_m) <= 0.005 * cfg.fixed_range_m
    per_seed = [c["success_rate"] - f["success_rate"]
                for c, f in zip(report["codesign"]["per_seed"], report["fixed"]["per_seed"])]
    assert report["comparison"]["codesign_minus_fixed"] == pytest.approx(np.mean(per_seed))
    assert set(report["decisions_per_episode"]) == {"codesign", "fixed"}
    assert all(v > 1 for v in report["decisions_per_episode"].values())
    assert (out / report["figures"]["sensitivity"]).is_file()


def test_the_study_restores_its_checkpoints_without_absl_warnings(study, absl_warnings):
    assert absl_warnings == []


def test_rerun_reuses_every_stage(study):
    out, cfg, report = study
    lines = []
    assert run_codesign(out, cfg, log=lines.append) == report
    assert all("reused" in line for line in lines) and len(lines) == 7


class Killed(BaseException):
    """A kill: not an ``Exception``, so no handler on the way up turns it into an error."""


def _without_timings(report: dict) -> dict:
    timed = ("training time", "whole study")
    rows = [row for row in report["against_paper"] if not row["quantity"].startswith(timed)]
    return {k: v for k, v in report.items() if k not in ("timings_s", "compile_s")} | {"against_paper": rows}


def test_a_study_killed_at_random_points_and_rerun_writes_the_same_report(study, tmp_path, monkeypatch):
    """Kill the study at a random write (a JSON or text file, or a checkpoint save, which then
    leaves orbax's temporary folder behind, as a kill in the middle of it does) three times,
    re-running it after each kill: it ends with the uninterrupted study's report."""
    _, cfg, report = study
    real_atomic, real_save = io.atomic_path, CheckpointStore.save
    events = {"n": 0, "at": 0}

    def tick() -> None:
        events["n"] += 1
        if events["n"] == events["at"]:
            raise Killed

    @contextlib.contextmanager
    def atomic(path, suffix=None):
        tick()
        with real_atomic(path, suffix) as tmp:
            yield tmp

    def save(self, step, state):
        if events["n"] + 1 == events["at"]:
            (self.directory / f"{step}{TMP_SUFFIX}-1700000000" / "default").mkdir(parents=True)
        tick()
        real_save(self, step, state)

    monkeypatch.setattr(io, "atomic_path", atomic)
    monkeypatch.setattr(CheckpointStore, "save", save)
    rng, out, killed_in = random.Random(32), tmp_path / "study", []
    while len(killed_in) < 3:
        events.update(n=0, at=rng.randint(1, 20))
        try:
            run_codesign(out, cfg, log=lambda s: None)
        except Killed:
            started = (p.parent for p in out.glob("*/attempt.json"))
            killed_in.append([f.name for f in started if not (f / "done.json").exists()])
        else:
            break
    events.update(n=0, at=0)
    again = run_codesign(out, cfg, log=lambda s: None)
    assert _without_timings(again) == _without_timings(report), killed_in
    assert not list(out.rglob(f"*{TMP_SUFFIX}*"))


def test_one_training_seed_gets_the_tests_interval_and_none_over_seeds(study):
    _, _, report = study
    assert report["codesign"]["ci95_seeds"]["success_rate"] == [None, None]
    low, high = report["codesign"]["ci95"]["success_rate"]
    assert 0.0 <= low <= report["codesign"]["success_rate"] <= high <= 1.0
    assert report["comparison"]["seeds"] == 1 and report["comparison"]["ci95_seeds"] == [None, None]
    assert None not in report["comparison"]["ci95"]
    assert "one training seed: the interval holds the test's noise, not training's" in report["effect"]
    assert "do not overlap" not in report["effect"]


def test_the_kept_outcomes_give_back_the_intervals(study):
    """Both stages that test keep their per-episode outcomes; the report's intervals come from them."""
    out, cfg, report = study
    tested = read_outcomes(out / "evaluate" / "outcomes.npz")
    assert set(tested) == {"codesign", "fixed", "random", "greedy"}
    codesign, fixed = tested["codesign"], tested["fixed"]
    assert codesign["success"].shape == (cfg.seeds * cfg.episodes,)
    np.testing.assert_array_equal(codesign["scenario"], fixed["scenario"])
    bootstrap = StratifiedBootstrap(codesign["scenario"], codesign["seed"])
    difference = bootstrap.difference_interval(codesign["success"], fixed["success"], bounds=(-1.0, 1.0))
    assert report["comparison"]["ci95"] == difference
    assert report["codesign"]["ci95"]["success_rate"] == bootstrap.interval(codesign["success"], bounds=(0.0, 1.0))
    assert report["codesign"]["success_rate"] == codesign["success"].mean()
    curve = read_outcomes(out / "sensitivity" / "outcomes.npz")["along_5km_curve"]
    assert curve["success"].shape == (cfg.sensitivity_points, cfg.sensitivity_episodes)
    spread = StratifiedBootstrap(curve["scenario"], curve["seed"]).spread_interval(curve["success"], bounds=(0.0, 1.0))
    assert report["sensitivity"]["along_5km_spread_ci95"] == spread


def test_the_report_sets_the_study_beside_the_papers_numbers(study):
    out, cfg, report = study
    assert report["training"]["codesign"]["decisions"] == cfg.steps * cfg.seeds
    assert report["training"]["codesign"]["episodes"] > 0
    rows = {row["quantity"]: row for row in report["against_paper"]}
    assert rows["co-design success rate (test bank)"] == {
        "quantity": "co-design success rate (test bank)", "paper": "82 %",
        "swarmjax": f"{100 * report['codesign']['success_rate']:.1f} %",
    }
    further = report["talents"]["range_m"] > report["fixed_talents"]["range_m"]
    assert ("range +" in rows["learned talents against the fixed design"]["swarmjax"]) == further
    assert report["paper_network"] is False  # the quick preset's network
    markdown = (out / "report.md").read_text()
    assert "## Against the paper" in markdown
    for row in report["against_paper"]:  # report.md holds the table the CLI prints
        assert f"| {row['quantity']} | {row['paper']} | {row['swarmjax']} |" in markdown
    smaller = rows["training time per decision, this study's smaller network"]["swarmjax"]
    assert "speed and a smaller network together" in smaller


def test_the_report_says_which_test_scenarios_decide_the_comparison(study):
    out, _, report = study
    assert report["figures"]["test_scenarios"] == "fig_test_scenarios.png"
    assert len(report["codesign"]["per_scenario_success"]) == report["scenarios"]["scenarios"] == 40
    assert "decide the comparison" in (out / "report.md").read_text()
    outside = report["scenarios"]["outside_training_ranges"]
    assert outside and outside == sorted(set(outside)) and all(0 <= i < 40 for i in outside)
    assert "marked * in the figure" in (out / "report.md").read_text()


def test_the_report_shows_the_critical_path_of_the_trained_policies_and_the_greedy_commander(study):
    out, cfg, report = study
    assert report["figures"]["critical_path"] == "fig_critical_path.png"
    for name in ("codesign", "fixed"):
        path = report[name]["critical_path"]
        assert path["successful"]["episodes"] + path["failed"]["episodes"] == cfg.seeds * cfg.episodes
    text = (out / "report.md").read_text()
    assert "## The critical path" in text and "| greedy, " in text and "![critical path](fig_critical_path.png)" in text


def test_scenario_split_counts_shared_outcomes_and_the_scenarios_either_design_wins():
    rates = {
        # Scenario 4's gap is exactly DECIDING_GAP (0.25, exact in binary): not more than it.
        "codesign": {"per_scenario_success": [1.0, 0.0, 0.9, 0.5, 0.5 + DECIDING_GAP]},
        "fixed": {"per_scenario_success": [0.95, 0.05, 0.2, 0.5 + DECIDING_GAP + 0.01, 0.5]},
        "random": {"per_scenario_success": [0.0] * 5},  # the baselines do not enter the split
    }
    split = {"scenarios": 5, "solved_by_both": 1, "failed_by_both": 1, "codesign_ahead": [2], "fixed_ahead": [3]}
    assert scenario_split(rates) == split
    assert scenario_split(rates, [1, 4]) == split | {"outside_training_ranges": [1, 4]}


def _summary(success, talents):
    return {"success_rate": success, "talents": dict(zip(("search_speed", "cruise_speed_mps", "range_m"), talents))}


def _against_paper(codesign_talents=(0.3, 24.0, 12_000.0), paper_network=False) -> dict[str, str]:
    """:func:`paper_comparison`'s ``swarmjax`` cells of a made-up study: 9,000 co-design decisions in 9 s."""
    c, f = _summary(0.7, codesign_talents), _summary(0.6, (0.6, 30.0, 5_000.0))
    report = {
        "codesign": c, "fixed": f, "talents": c["talents"], "fixed_talents": f["talents"],
        "training": {"codesign": {"episodes": 1_000, "decisions": 9_000}},
        "timings_s": {"train_codesign": 9.0, "total": 36.0}, "paper_network": paper_network,
    }
    return {row["quantity"]: row["swarmjax"] for row in paper_comparison(report)}


@pytest.mark.parametrize("codesign_talents, verdicts", [
    ((0.3, 24.0, 12_000.0), ("as the paper",) * 3),  # the paper's design: further, slower, a lighter sensor
    ((0.9, 31.0, 4_000.0), ("unlike the paper",) * 3),
])
def test_the_talent_row_says_which_way_each_talent_moved_from_the_fixed_design(codesign_talents, verdicts):
    rows = _against_paper(codesign_talents)
    moves = rows["learned talents against the fixed design"].split(", ")
    assert [m.split("(")[1].rstrip(")") for m in moves] == list(verdicts)
    assert rows["co-design minus fixed"] == "+10.0 points"
    assert rows["training time per episode"] == "9.00 ms"


def test_a_smaller_network_gets_no_like_for_like_rate_and_its_ratios_say_what_they_mix():
    rows = _against_paper(paper_network=False)
    assert rows["training time per decision, the paper's network"].startswith(
        "not measured by this study (a smaller network); `swarmjax bench train --preset paper` measures it"
    )
    assert rows["training time per decision, this study's smaller network"] == (
        "1.00 ms (192x less time: speed and a smaller network together)"
    )
    assert rows["whole study"] == (
        "36.0 s (16010x less time, for 9,000 co-design decisions of a smaller network against the paper's 3,000,000)"
    )


def test_the_papers_network_gets_the_like_for_like_rate():
    rows = _against_paper(paper_network=True)
    assert rows["training time per decision, the paper's network"] == (
        "1.00 ms (192x faster: the same network, like for like)"
    )
    assert "training time per decision, this study's smaller network" not in rows
    assert "of the paper's network against the paper's 3,000,000)" in rows["whole study"]


def test_overrides_reach_both_trainings_but_not_what_the_study_sets(tmp_path):
    cfg = StudyConfig(overrides=(("greedy_prior", 6.0),), steps=8192)
    for mode in ("codesign", "fixed"):
        train = cfg.train_config(mode)
        assert (train.mode, train.total_steps, train.fixed_range_m) == (mode, 8192, 5000.0)
        assert train.network.greedy_prior == 6.0
    assert cfg.record()["overrides"] == (("greedy_prior", 6.0),) and "overrides" not in StudyConfig().record()
    for field in ("mode", "fixed_range_m", "total_steps"):
        with pytest.raises(SwarmjaxError, match=f"the study sets {field} itself"):
            run_codesign(tmp_path / field, StudyConfig(overrides=((field, 1),)), log=lambda s: None)
        assert not (tmp_path / field).exists()


def test_interval_helpers_clip_rates_and_give_a_missing_interval_no_bar():
    wide = {"success_rate": 0.9, "ci95": {"success_rate": [0.85, 1.04]}}
    missing = {"success_rate": 0.5, "ci95": {"success_rate": [None, None]}}
    assert interval_percent(wide) == "[85.0, 100.0] %"
    assert interval_percent(missing) == "[n/a, n/a] %"
    np.testing.assert_allclose(interval_errors([wide, missing]), [[0.05, 0.0], [0.14, 0.0]])
