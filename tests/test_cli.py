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
    proc = subprocess.run([sys.executable, "-m", "swarmjax.cli", "frobnicate"], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
