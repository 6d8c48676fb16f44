"""End-to-end behaviour of the command line: help, and one-line errors with exit code 2."""

import subprocess
import sys

import pytest

from swarmjax.cli import COMMANDS, main


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_unknown_command_is_one_error_line():
    proc = subprocess.run([sys.executable, "-m", "swarmjax", "frobnicate"], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")


def test_an_internal_error_is_a_traceback_and_exit_1(monkeypatch, capsys):
    from swarmjax.commands import evaluate

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(evaluate, "run", broken)
    assert main(["evaluate", "--policy", "greedy"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError: a bug" in err
    assert "please report it" in err.strip().splitlines()[-1] and "error:" not in err


@pytest.mark.parametrize("command, runner", [("codesign", "codesign.run_codesign"), ("nested", "nested.run_nested")])
def test_study_json_is_one_document_on_stdout_and_progress_on_stderr(command, runner, monkeypatch, capsys, tmp_path):
    import importlib
    import json

    module, name = runner.split(".")

    def study(out, cfg, *, log=print, **kwargs):
        log("[1/6] a stage ...")
        return {"effect": "none", "out": str(out)}

    monkeypatch.setattr(importlib.import_module(f"swarmjax.study.{module}"), name, study)
    assert main([command, "--json", "--devices", "1", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {"effect": "none", "out": str(tmp_path)}
    assert "[1/6] a stage" in captured.err
