"""The map of missions: its rules, its figure, and one member measured through the command line."""

import json

import pytest

from swarmjax.cli import main
from swarmjax.study.intervals import read_outcomes
from swarmjax.study.mission_map import body_matters, most_body_sensitive, outcomes_file, plot_mission_map


def row(name, spread, spread_ci, gain=0.0, gain_ci=(0.0, 0.0)):
    return {"mission": name, "spread": spread, "spread_ci95": list(spread_ci), "range_gain": gain,
            "range_gain_ci95": list(gain_ci)}  # fmt: skip


def test_the_body_matters_only_where_a_number_reaches_005_with_its_interval_above_zero():
    assert body_matters(row("a", 0.06, (0.01, 0.1)))
    assert not body_matters(row("b", 0.06, (-0.01, 0.1)))  # large, but its interval holds 0
    assert not body_matters(row("c", 0.04, (0.02, 0.06)))  # sure, but small
    assert body_matters(row("d", 0.0, (0.0, 0.0), gain=0.05, gain_ci=(0.001, 0.09)))
    rows = [row("a", 0.06, (0.01, 0.1)), row("b", 0.08, (-0.01, 0.1)), row("c", 0.08, (0.0, 0.2), gain=0.01)]
    assert most_body_sensitive(rows) == "c"  # the largest spread, then the larger range gain
    fig = plot_mission_map({"missions": rows})
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["a", "b", "c"]


def test_one_member_through_the_command_line(tmp_path, capsys):
    out = tmp_path / "m"
    args = ["missions", "--out", str(out), "--episodes", "4", "--points", "2", "--grid", "1", "--json"]
    assert main([*args, "--mission", "sourced/t300"]) == 0
    result = json.loads(capsys.readouterr().out)
    [measured] = result["missions"]
    assert measured["mission"] == "sourced/t300" and measured["axis"] == "T_max"
    assert result["most_sensitive"] == "sourced/t300"
    assert json.loads((out / "missions.json").read_text()) == result
    assert (out / "fig_missions.png").stat().st_size > 0
    kept = read_outcomes(out / outcomes_file("sourced/t300"))
    assert kept["along_5km_curve"]["success"].shape == (2, 4)


@pytest.mark.parametrize("bad", [["--mission", "rebuilt"], ["--episodes", "1"]])
def test_bad_input_is_one_error_line(tmp_path, capsys, bad):
    assert main(["missions", "--out", str(tmp_path / "x"), *bad]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
    assert not (tmp_path / "x" / "missions.json").exists()
