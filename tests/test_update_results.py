"""``scripts/update_results.py``: the results and benchmark tables rebuilt from a small fake run folder
and bench outputs, the optional report parts shown where present, and a foreign file refused."""

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "update_results.py"
spec = importlib.util.spec_from_file_location("update_results", SCRIPT)
update_results = importlib.util.module_from_spec(spec)
spec.loader.exec_module(update_results)

DEVICE = {"summary": "cpu: 2 x cpu on Fake CPU"}


def evaluation(rate, low, high):
    seeds = {"success_rate": [rate - 0.01, rate + 0.01]}
    return {"success_rate": rate, "ci95": {"success_rate": [low, high]}, "ci95_seeds": seeds, "reward_mean": 1.0}


def study(tmp_path, name="quick", **extra):
    folder = tmp_path / name
    folder.mkdir()
    report = {
        "codesign": evaluation(0.74, 0.691, 0.808),
        "fixed": evaluation(0.60, 0.55, 0.65),
        "baselines": {"greedy": evaluation(0.5, 0.45, 0.55), "random": evaluation(0.1, 0.05, 0.15)},
        "talents": {"search_speed": 0.25, "cruise_speed_mps": 21.0, "range_m": 9000.0},
        "timings_s": {"total": 600.0},
        "config": {"preset": "quick", "map_path": None, "seeds": 3, "episodes": 250, "steps": None, "seed": 0,
                   "devices": 1, "overrides": [["lr", 0.0005]]},
        "device": DEVICE,
        **extra,
    }  # fmt: skip
    (folder / "report.json").write_text(json.dumps(report))
    return folder


TRAIN_BENCH = {
    "preset": "quick", "rounds": 5, "swarmjax_steps_per_s": 41234.5, "codesign_steps_per_s": 40000.0,
    "codesign_2_devices_steps_per_s": 41234.5, "speedup_best_vs_best": 34.7,
    "speedup_best_vs_best_range": [30.1, 38.0], "speedup_vs_mlp": None, "device": DEVICE,
    "flops_per_step": 4.8e6, "fraction_of_peak": 0.14, "peak_flops": 3.1e11, "gradient_fraction_of_peak": 0.2,
}  # fmt: skip


def rebuild(tmp_path, *inputs):
    docs = tmp_path / "docs"
    assert update_results.main([*map(str, inputs), "--docs", str(docs)]) == 0
    return (docs / "results.md").read_text(), (docs / "benchmarks.md").read_text()


def table_rows(text):
    return [line for line in text.splitlines() if line.startswith("| ") and "---" not in line][1:]


def test_a_run_folder_and_a_bench_output_become_one_row_each(tmp_path):
    bench = tmp_path / "bench_train.json"
    bench.write_text(json.dumps(TRAIN_BENCH))
    results, benchmarks = rebuild(tmp_path, study(tmp_path), bench)
    [row] = table_rows(results)
    assert "74.0 % [69.1, 80.8] |" in row and "60.0 % [55.0, 65.0] |" in row and "+14.0 points" in row
    assert DEVICE["summary"] in row and "10.0 min" in row
    folder = tmp_path / "quick"
    command = f"swarmjax codesign --preset quick --seeds 3 --episodes 250 --set lr=0.0005 --out {folder}"
    assert f"`{command}`" in row
    [row] = table_rows(benchmarks)
    assert "41,234 training decisions/s, 4.8 MFLOP each: 14% of the 310 GFLOP/s matmul peak" in row
    assert "34.7x SB3 with the same encoders, each at its best (rounds 30.1-38.0x)" in row
    assert "SB3's MLP" not in row  # a contender that did not run is left out
    assert "`swarmjax bench train --json --preset quick --rounds 5 --devices 2`" in row
    assert f"Rebuilt by `python scripts/update_results.py {folder} {bench}`" in results


def test_the_optional_report_parts_are_shown_when_present(tmp_path):
    comparison = {"codesign_minus_fixed": 0.052, "ci95": [0.011, 0.093], "ci95_seeds": [0.03, 0.074], "seeds": 15}
    sensitivity = {"range_m": 5000.0, "long_range_m": 15000.0, "range_15km_minus_5km": 0.061, "ci95": [0.04, 0.08],
                   "along_5km_spread": 0.12, "along_5km_spread_ci95": [0.05, 0.2]}  # fmt: skip
    decisions = {"codesign": 16.24, "fixed": 15.9}
    folder = study(tmp_path, comparison=comparison, sensitivity=sensitivity, decisions_per_episode=decisions)
    report = json.loads((folder / "report.json").read_text())
    design = {"search_speed": 0.965, "cruise_speed_mps": 27.84, "range_m": 5003.0}
    report["fixed"]["selection"] = {"candidates": [design, design], "scores": [0.9, 0.932], "chosen": 1,
                                    "talents": design}  # fmt: skip
    (folder / "report.json").write_text(json.dumps(report))
    [row] = table_rows(rebuild(tmp_path, folder)[0])
    assert "+5.2 points [1.1, 9.3] (seeds alone [3.0, 7.4]), 15 seeds" in row
    assert "fixed design 0.96 / 27.8 m/s / 5.0 km, candidate 1 of 2 (greedy success 0.900, 0.932)" in row
    assert "greedy success 15 km minus 5 km +0.061 [+0.040, +0.080], spread along the curve 0.120 [0.050, 0.200]" in row
    assert "decisions per episode codesign 16.2 / fixed 15.9" in row


def test_a_report_with_only_intervals_over_seeds_has_them_marked(tmp_path):
    """A report whose ``ci95`` is the Student-t interval over training seeds (it holds no
    ``ci95_seeds`` beside it) shows that interval marked as such, never as the bootstrap's."""
    over_seeds = {"success_rate": 0.74, "ci95": {"success_rate": [0.691, 0.808]}}
    comparison = {"codesign_minus_fixed": 0.052, "ci95": [0.011, 0.093], "seeds": 15}
    sensitivity = {"range_m": 5000.0, "long_range_m": 15000.0, "range_15km_minus_5km": 0.0, "ci95": [0.0, 0.0],
                   "along_5km_spread": 0.0}  # fmt: skip
    folder = study(tmp_path, comparison=comparison, sensitivity=sensitivity)
    report = json.loads((folder / "report.json").read_text())
    report["codesign"] = over_seeds
    (folder / "report.json").write_text(json.dumps(report))
    [row] = table_rows(rebuild(tmp_path, folder)[0])
    assert "74.0 % [69.1, 80.8] (t over seeds) |" in row and "60.0 % [55.0, 65.0] |" in row
    assert "+5.2 points [1.1, 9.3] (t over seeds), 15 seeds" in row
    assert "spread along the curve 0.000 |" in row  # no interval where the report holds none


def test_no_input_leaves_the_tables_empty_and_a_foreign_file_is_refused(tmp_path, capsys):
    results, benchmarks = rebuild(tmp_path)
    assert table_rows(results) == table_rows(benchmarks) == []
    assert results.startswith("# Results") and update_results.RESULTS_HEADER in results
    foreign = tmp_path / "other.json"
    foreign.write_text(json.dumps({"something": 1}))
    assert update_results.main([str(foreign), "--docs", str(tmp_path / "d")]) == 2
    assert capsys.readouterr().err.strip() == "error: not the output of swarmjax bench --json"
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    "result, summary",
    [
        ({"best_batch": 1024, "speedup": 210.0, "map": "helsinki", "rows": [{"steps_per_s": 5e4}]},
         "50,000 decisions/s at batch 1024 on one device on `helsinki`, 210x the sequential Gymnasium loop"),
        ({"best_batch": 64, "speedup": 90.0, "map": "helsinki", "rows": [{"steps_per_s": 4e4, "devices": 2}]},
         "40,000 decisions/s at batch 64 over 2 devices on `helsinki`, 90x the sequential Gymnasium loop"),
        ({"problems": {"zdt1": {"speedup": 3.2, "speedup_compiled": 40.0, "hv_ratio": 1.001}}},
         "zdt1: 3.2x pymoo (40x compiled), hypervolume ratio 1.001"),
        ({"error_swarmjax_median": 0.01, "error_evosax_median": 0.02, "swarmjax_better_share": 0.8,
          "recovered_share": 1.0}, "median error 0.01 (evosax 0.02), better on 80.0 % of targets, recovered 100.0 %"),
    ],
)  # fmt: skip
def test_every_benchmark_has_its_summary(result, summary):
    assert update_results.bench_summary(result) == summary


def test_a_mission_map_is_a_second_table_and_the_bench_page_is_left_as_it_was(tmp_path):
    row = {"mission": "sourced/uav1", "axis": "UAV platoons", "summary": "1 UAV platoon for 10 suspects",
           "greedy_success_5km": 0.71, "spread": 0.083, "spread_ci95": [0.041, 0.12], "range_gain": 0.0,
           "range_gain_ci95": [0.0, 0.0],
           "critical_path": {"successful": {"split_s": {"uav_sweep": 41.0, "ugv_drive": 88.0}}}}
    folder = tmp_path / "missions"
    folder.mkdir()
    (folder / "missions.json").write_text(json.dumps({
        "episodes": 500, "missions": [row], "most_sensitive": "sourced/uav1",
        "where_the_body_matters": ["sourced/uav1"], "command": "swarmjax missions --out runs/missions"}))  # fmt: skip
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "benchmarks.md").write_text("kept\n")
    assert update_results.main([str(folder), "--docs", str(docs)]) == 0
    results = (docs / "results.md").read_text()
    assert "| `sourced/uav1` | UAV platoons | 1 UAV platoon for 10 suspects | 0.710 | 0.083 [0.041, 0.120] " in results
    assert "uav sweep 41 s, ugv drive 88 s" in results and "on: `sourced/uav1`" in results
    assert (docs / "benchmarks.md").read_text() == "kept\n"


def test_a_landscape_is_a_third_table_with_the_regret_of_the_study_compared_with_it(tmp_path):
    def point(name, y, rate):
        return {"name": name, "set": "surface", "y": y, "success": rate, "ci95": [rate - 0.1, rate + 0.05]}

    folder = tmp_path / "landscape_uav1"
    folder.mkdir()
    summary = {
        "mission": "sourced/uav1", "points": [point("grid 0,0", [0, 0], 0.65)] * 21,
        "oracle": point("5 km 3", [0.86, 1.0], 0.888), "best_5km": point("5 km 3", [0.86, 1.0], 0.888),
        "headroom": {"difference": 0.0, "ci95": [-0.006, 0.006], "seeds": 2},
        "config": {"preset": "quick", "map_path": None, "mission": "sourced/uav1", "grid": 4, "curve_points": 5,
                   "seeds": 2, "episodes": 250, "selection_episodes": 250, "steps": None, "seed": 0,
                   "pareto_model": None},
        "timings_s": {"train": 2340.0, "select": 37.0, "evaluate": 40.0}, "device": DEVICE,
    }  # fmt: skip
    (folder / "landscape.json").write_text(json.dumps(summary))
    compared = {"folder": str(folder)}
    regret = {"difference": 0.036, "ci95": [-0.061, 0.142], "seeds_compared": 2}
    over = {"difference": -0.036, "ci95": [-0.142, 0.061], "seeds_compared": 2}
    run = study(tmp_path, landscape=compared, regret=regret,
                codesign_minus_best_5km=over)  # fmt: skip
    results, _ = rebuild(tmp_path, run, folder)
    assert "| 0.650 to 0.650 | 5 km 3 (y 0.86, 1.00): 0.888 [0.788, 0.938]" in results
    assert "+0.036 [-0.061, +0.142] (2 seeds)" in results and "-0.036 [-0.142, +0.061] (2 seeds)" in results
    assert "`swarmjax landscape --preset quick --mission sourced/uav1 --out " in results and "40.3 min" in results
    assert f"--landscape {folder}" in results


def test_a_studys_stages_become_the_bench_pages_stage_table_and_leave_the_results_page_alone(tmp_path):
    folder = study(tmp_path, timings_s={"pareto": 5.0, "train_codesign": 90.0, "total": 95.0},
                   compile_s={"pareto": 4.5, "train_codesign": None, "total": None})  # fmt: skip
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text("kept")
    assert update_results.main(["--stages", str(folder), "--docs", str(docs)]) == 0
    benchmarks = (docs / "benchmarks.md").read_text()
    assert "| pareto | 5.0 | 4.5 |" in benchmarks and "| train_codesign | 90.0 | n/a |" in benchmarks
    assert f"SWARMJAX_CACHE_DIR=off swarmjax codesign --preset quick --out {folder}" in benchmarks
    assert f"--stages {folder}" in benchmarks and (docs / "results.md").read_text() == "kept"
