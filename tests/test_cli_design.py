"""``swarmjax pareto`` and ``swarmjax finalize`` end to end (in-process, sharing compiled functions
with the library tests), including their one-line errors."""

import json

import numpy as np
import pytest

from swarmjax.cli import main
from swarmjax.design import pareto

SMALL = ["--runs", "2", "--pop", "40", "--gens", "10"]  # as in tests/test_design_pareto.py


def test_pareto_writes_the_model_front_and_figures(tmp_path, capsys):
    assert main(["pareto", "--out", str(tmp_path), "--seed", "1", *SMALL]) == 0
    out = capsys.readouterr().out
    assert "non-dominated talent triples" in out and "covers" in out
    model = pareto.load_pareto(tmp_path / "pareto.npz")
    front = np.loadtxt(tmp_path / "front.csv", delimiter=",", skiprows=1)
    assert front.shape[1] == 3 + 7
    np.testing.assert_allclose(np.asarray(model.lo), front[:, :3].min(axis=0), rtol=1e-4)
    for name in ("pareto.png", "talent_space.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    facts = pareto.load_extra(tmp_path / "pareto.npz")
    assert facts["protocol"]["runs"] == 2 and facts["timings_s"]["protocol"] > 0


def test_finalize_from_a_run_directory(tmp_path, capsys):
    talents = {"search_speed": 0.4737, "cruise_speed_mps": 23.44, "range_m": 9368.0}
    (tmp_path / "talents.json").write_text(json.dumps(talents))
    assert main(["finalize", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "design:" in out and "NOT reachable" not in out
    record = json.loads((tmp_path / "morphology.json").read_text())
    assert record["reached"] and record["error"] < 0.01
    assert set(record["design"]) >= {"arm_length_m", "cells", "propeller_diameter_in"}
    for key, want in talents.items():
        assert record["talents"][key] == pytest.approx(want, rel=0.01)


def test_finalize_json_says_when_a_target_is_unreachable(tmp_path, capsys):
    assert main(["finalize", "--talents", "1,40,40000", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["reached"] is False and record["error"] > record["tolerance"]
    assert main(["finalize", "--talents", "1,40,40000", "--out", str(tmp_path / "m.json")]) == 0
    assert "NOT reachable" in capsys.readouterr().out
    assert json.loads((tmp_path / "m.json").read_text())["reached"] is False


@pytest.mark.parametrize(
    "argv, message",
    [
        (["finalize", "--talents", "0.5,nan,3000"], "finite"),
        (["finalize", "--talents", "0.5,20"], "three"),
        (["finalize", "MISSING"], "does not exist"),
        (["pareto", "--out", "X", "--pop", "2"], "--pop"),
    ],
)
def test_bad_input_is_one_error_line(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]


def test_finalize_rejects_nan_talents_in_a_run(tmp_path, capsys):
    (tmp_path / "talents.json").write_text('{"search_speed": NaN, "cruise_speed_mps": 20, "range_m": 5000}')
    assert main(["finalize", str(tmp_path)]) == 2
    assert "non-finite" in capsys.readouterr().err
    assert not (tmp_path / "morphology.json").exists()
