"""Resumable studies: finished stages are reused, a failure names its stage and keeps earlier work."""

import json
import os

import pytest

from swarmjax.errors import SwarmjaxError
from swarmjax.study.stages import ATTEMPT, Stage, run_stages


def _stages(calls, fail_at=None):
    def make(name):
        def run(folder, results):
            calls.append(name)
            if name == fail_at:
                raise RuntimeError("boom")
            (folder / "out.txt").write_text(name)
            return {"seen": sorted(results)}

        return Stage(name, name.upper(), run)

    return [make(n) for n in ("a", "b", "c")]


def test_stages_run_once_and_are_reused(tmp_path):
    calls = []
    res = run_stages(tmp_path, _stages(calls), {"preset": "x"}, log=lambda s: None)
    assert calls == ["a", "b", "c"] and res["c"]["seen"] == ["a", "b"]
    res2 = run_stages(tmp_path, _stages(calls), {"preset": "x"}, log=lambda s: None)
    assert calls == ["a", "b", "c"] and res2 == res


def test_failure_names_stage_and_keeps_earlier(tmp_path):
    calls = []
    # A bug stays a bug (its own type and traceback, not bad input), with a note naming the stage.
    with pytest.raises(RuntimeError, match="boom") as err:
        run_stages(tmp_path, _stages(calls, fail_at="b"), {}, log=lambda s: None)
    assert any("in stage 'b'" in note for note in err.value.__notes__)
    assert (tmp_path / "a" / "done.json").exists() and not (tmp_path / "b" / "done.json").exists()
    calls.clear()
    run_stages(tmp_path, _stages(calls), {}, log=lambda s: None)
    assert calls == ["b", "c"]  # a is reused


def test_bad_input_in_a_stage_stays_bad_input_and_names_the_stage(tmp_path):
    def refuse(folder, results):
        raise SwarmjaxError("no such map")

    with pytest.raises(SwarmjaxError, match="stage 'x' failed: no such map"):
        run_stages(tmp_path, [Stage("x", "X", refuse)], {}, log=lambda s: None)


def test_other_configuration_is_refused(tmp_path):
    run_stages(tmp_path, [], {"preset": "quick"}, log=lambda s: None)
    with pytest.raises(SwarmjaxError, match="another configuration"):
        run_stages(tmp_path, [], {"preset": "paper"}, log=lambda s: None)
    assert json.loads((tmp_path / "study.json").read_text()) == {"preset": "quick"}


def test_a_killed_stage_counts_the_time_up_to_its_last_write(tmp_path):
    """A stage killed after 40 s of kept work and then re-run reports those 40 s in its time."""

    def killed(folder, results):
        started = json.loads((folder / ATTEMPT).read_text())["started"]
        (folder / "checkpoint").write_text("kept work")
        os.utime(folder / "checkpoint", (started + 40.0, started + 40.0))
        raise KeyboardInterrupt  # not an Exception: a kill, which run_stages does not catch

    with pytest.raises(KeyboardInterrupt):
        run_stages(tmp_path, [Stage("t", "T", killed)], {}, log=lambda s: None)
    lines = []
    res = run_stages(tmp_path, [Stage("t", "T", lambda folder, results: {})], {}, log=lines.append)
    (earlier,) = res["t"]["earlier_attempts_s"]
    assert earlier == pytest.approx(40.0, abs=0.5)
    assert 40.0 <= res["t"]["seconds"] < 45.0 and "over 2 attempts" in lines[-1]
    assert json.loads((tmp_path / "t" / "done.json").read_text()) == res["t"]


def test_a_stage_splits_its_time_into_compiling_and_running(tmp_path):
    import jax
    import jax.numpy as jnp

    def compiles(folder, results):
        # A program of a shape nothing else in the process compiles, so it is traced and compiled here.
        jax.jit(lambda x: jnp.tanh(x) @ x.T)(jnp.ones((7, 13))).block_until_ready()
        return {}

    def runs_only(folder, results):
        sum(range(10**6))
        return {}

    res = run_stages(
        tmp_path, [Stage("compiles", "C", compiles), Stage("runs", "R", runs_only)], {}, log=lambda s: None
    )
    assert 0 < res["compiles"]["compile_seconds"] <= res["compiles"]["seconds"]
    assert res["runs"]["compile_seconds"] == 0 and res["runs"]["seconds"] > 0
