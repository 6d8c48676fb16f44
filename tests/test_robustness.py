"""Runs that cannot be corrupted (issue 32): one writer per folder, checkpoints that a kill or a
damaged file cannot make unusable, the map a run was trained on, no NaN anywhere, and every
refusal before the first write.

The training runs are the tiny ones of ``test_cli_train.py`` (same config and seeds, so the same
compiled programs). The loop of real ``SIGKILL``s runs ``SWARMJAX_KILLS`` kills (default 3; the
issue's 20 with ``SWARMJAX_KILLS=20``).
"""

import json
import logging
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest
from test_cli_train import SEEDS, TINY

from swarmjax._compile import compile_seconds
from swarmjax.cli import main
from swarmjax.errors import SwarmjaxError
from swarmjax.io import dumps, io_errors
from swarmjax.maps import load_map, save_map
from swarmjax.maps.citymap import to_numpy
from swarmjax.runlock import LOCK_NAME, locked
from swarmjax.train import config as train_config
from swarmjax.train import run as train_run_module
from swarmjax.train.checkpoint import DIGESTS, TMP_SUFFIX, CheckpointStore
from swarmjax.train.run import MAX_CHUNK_UPDATES, default_chunk, file_sha256

TRAIN = ["train", "--mode", "codesign", "--seeds", str(SEEDS), "--checkpoint-every", "0", "--no-progress"]
#: The same run as TINY, spelled on the command line (for subprocesses, which cannot monkeypatch).
TINY_FLAGS = [
    "--preset", "quick", "--steps", str(TINY.total_steps), "--train-scenarios", str(TINY.train_scenarios),
    *(a for k in ("num_envs", "num_steps", "update_epochs", "num_minibatches", "width", "moments", "hops",
                  "heads", "lr") for a in ("--set", f"{k}={TINY.to_dict()[k]}")),
]  # fmt: skip
HELSINKI = Path(train_config.__file__).parents[1] / "maps" / "data" / "helsinki.npz"


@pytest.fixture(scope="module")
def tiny():
    mp = pytest.MonkeyPatch()
    mp.setitem(train_config.PRESETS, "quick", TINY)
    yield
    mp.undo()


@pytest.fixture(scope="module")
def whole(tiny, tmp_path_factory):
    """An uninterrupted tiny run (checkpoints at updates 3 and 4)."""
    out = tmp_path_factory.mktemp("whole") / "run"
    assert main([*TRAIN, "--out", str(out)]) == 0
    assert CheckpointStore(out / "checkpoints", writable=False).steps() == [3, 4]
    return out


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` and its bytes (folders as ``None``)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


def same_run(a: Path, b: Path) -> None:
    for name in ("metrics.jsonl", "metrics.csv", "talents.json"):
        assert (a / name).read_text() == (b / name).read_text(), name
    pa = CheckpointStore(a / "checkpoints", writable=False).restore_params()
    pb = CheckpointStore(b / "checkpoints", writable=False).restore_params()
    for x, y in zip(*(train_run_module.jax.tree.leaves(p) for p in (pa, pb))):
        np.testing.assert_array_equal(x, y)


def errors(capsys) -> list[str]:
    """The ``error:`` lines written to stderr since the last call."""
    return [line for line in capsys.readouterr().err.splitlines() if line.startswith("error: ")]


def test_saving_and_restoring_a_checkpoint_compiles_nothing(tmp_path):
    # Shapes and dtypes no other test uses, so no program of theirs could be reused here.
    state = {"w": jax.device_put(np.ones((3, 7), np.float32)), "n": jax.device_put(np.arange(5, dtype=np.int32))}
    store, like = CheckpointStore(tmp_path / "checkpoints"), jax.eval_shape(lambda: state)
    before = compile_seconds()
    store.save(1, state)
    restored = store.restore(like)
    assert compile_seconds() == before
    assert not any(x.committed for x in jax.tree.leaves(restored))  # as fresh arrays: no second compile
    np.testing.assert_array_equal(restored["w"], state["w"])
    store.close()


# 1. One writer per output folder.


def test_a_reader_opens_checkpoints_without_orbax_warnings_and_other_absl_warnings_still_show(tmp_path, caplog):
    writer = CheckpointStore(tmp_path / "checkpoints")
    writer.save(1, {"params": {"w": np.ones(3, np.float32)}})
    writer.close()
    caplog.clear()
    reader = CheckpointStore(tmp_path / "checkpoints", writable=False)
    assert reader.restore_params()["w"].shape == (3,)
    logging.getLogger("absl").warning("a real warning")
    reader.close()
    assert [(r.name, r.getMessage()) for r in caplog.records if r.levelno >= logging.WARNING] == [
        ("absl", "a real warning")
    ]


def test_a_second_writer_is_refused_while_another_process_holds_the_folder(tiny, tmp_path, capsys):
    out = tmp_path / "shared"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from swarmjax.runlock import locked\n"
         f"with locked({str(out)!r}):\n    print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        before = snapshot(out)
        assert main([*TRAIN, "--out", str(out)]) == 2
        assert main(["codesign", "--devices", "1", "--out", str(out)]) == 2
        assert errors(capsys) == [f"error: {str(out)!r} is in use by process {holder.pid}; wait for it to finish "
                                  "or choose another --out"] * 2  # fmt: skip
        assert snapshot(out) == before
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    # A lock left by a killed holder is not stale: the next writer takes it, and removes it after.
    assert (out / LOCK_NAME).exists()
    with locked(out):
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
        with pytest.raises(SwarmjaxError, match=f"in use by process {os.getpid()}"):
            with locked(out):
                pass
    assert not (out / LOCK_NAME).exists()


# 2. A kill during a checkpoint save.


def test_a_save_killed_before_its_first_checkpoint_leaves_a_run_that_resumes(whole, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"

    def killed(self, rows):
        raise KeyboardInterrupt  # before the first save: config.json and rows, no checkpoint

    monkeypatch.setattr(train_run_module.ProgressBar, "update", killed)
    assert main([*TRAIN, "--out", str(out)]) == 130
    monkeypatch.undo()
    leftover = out / "checkpoints" / f"1{TMP_SUFFIX}-1700000000"  # what orbax leaves when killed mid-save
    (leftover / "default").mkdir(parents=True)
    (leftover / "default" / "_METADATA").write_text("{")
    capsys.readouterr()
    assert main([*TRAIN, "--out", str(out), "--resume"]) == 0
    assert "starting it from the beginning (nothing was lost)" in capsys.readouterr().err
    assert not leftover.exists()
    same_run(out, whole)


@pytest.mark.slow
def test_killed_saves_in_a_loop_of_real_sigkills_resume_to_the_uninterrupted_run(whole, tmp_path):
    """Kill ``swarmjax train`` at random times, ``SWARMJAX_KILLS`` times, re-running it after
    each kill as a user would (with --resume once config.json exists); every run ends as ``whole``."""
    kills = int(os.environ.get("SWARMJAX_KILLS", "3"))
    rng = random.Random(32)
    out, hit, runs = tmp_path / "run0", 0, 0
    command = [sys.executable, "-m", "swarmjax.cli", *TRAIN, *TINY_FLAGS]

    def start(folder: Path) -> subprocess.Popen:
        resume = ["--resume"] if (folder / "config.json").exists() else []
        return subprocess.Popen([*command, "--out", str(folder), *resume], stderr=subprocess.PIPE, text=True)

    while hit < kills:
        began = time.time()
        proc = start(out)
        # Half the kills fall in the start (loading, compiling, the first chunk and save), from
        # when this attempt writes config.json; half in the training loop (the next chunks and
        # saves, the run's last files), from when this attempt has saved a checkpoint.
        training = rng.random() < 0.5
        marker, window = (out / "checkpoints" / DIGESTS, 2.0) if training else (out / "config.json", 6.0)
        while proc.poll() is None and time.time() - began < 300:
            if marker.exists() and marker.stat().st_mtime > began:
                break
            time.sleep(0.01)
        deadline = time.monotonic() + rng.uniform(0.0, window)
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            hit += 1
            folder = out / "checkpoints"
            print(f"kill {hit}: {sorted(os.listdir(folder)) if folder.is_dir() else 'no checkpoints/'}")
        proc.wait()
        stderr = proc.stderr.read()
        assert proc.returncode in (0, -signal.SIGKILL), stderr
        if proc.returncode == 0:
            same_run(out, whole)
            runs += 1
            out = tmp_path / f"run{runs}"
    proc = start(out)
    assert proc.wait() == 0, proc.stderr.read()
    same_run(out, whole)
    print(f"{hit} kills, {runs + 1} runs ended as the uninterrupted one")


# 3. A damaged newest checkpoint.


def _truncate_data(step: Path) -> None:
    data = max((step / "default" / "ocdbt.process_0" / "d").iterdir(), key=lambda p: p.stat().st_size)
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])


def _drop_metadata(step: Path) -> None:
    (step / "default" / "_METADATA").unlink()


def _flip_a_byte(step: Path) -> None:
    data = max((step / "default" / "ocdbt.process_0" / "d").iterdir(), key=lambda p: p.stat().st_size)
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))


@pytest.mark.parametrize("damage", [_truncate_data, _drop_metadata, _flip_a_byte])
def test_a_damaged_newest_checkpoint_is_named_and_resume_falls_back_to_the_older(damage, whole, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(whole, run)
    damage(run / "checkpoints" / "4")
    capsys.readouterr()
    assert main(["evaluate", str(run), "--episodes", "1", "--json"]) == 2
    [error] = errors(capsys)
    assert error.startswith(f"error: checkpoint 4 in {run / 'checkpoints'} is damaged (") and "--resume" in error
    assert main([*TRAIN, "--out", str(run), "--resume"]) == 0
    notes = capsys.readouterr().err
    assert "note: skipped checkpoint 4 (" in notes and f"note: resuming {run} from checkpoint 3" in notes
    assert (run / "checkpoints" / "4.damaged").is_dir()
    same_run(run, whole)


# 4. The map a run was trained on.


def _run_on_a_map_file(whole: Path, tmp_path: Path) -> tuple[Path, Path]:
    """A copy of ``whole`` as if trained on ``mine.npz``, a copy of the Helsinki bundle."""
    run, mine = tmp_path / "run", tmp_path / "mine.npz"
    shutil.copytree(whole, run)
    shutil.copy(HELSINKI, mine)
    meta = json.loads((run / "config.json").read_text())
    assert meta["map"] is None and "map_sha256" not in meta  # the embedded default, by name
    meta.update(map=str(mine), map_sha256=file_sha256(mine))
    (run / "config.json").write_text(json.dumps(meta))
    return run, mine


def test_evaluate_tests_a_run_on_its_own_map_and_another_only_as_a_transfer(whole, tmp_path, capsys):
    run, mine = _run_on_a_map_file(whole, tmp_path)
    args = ["evaluate", str(run), "--episodes", "2", "--json"]
    capsys.readouterr()
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["map"], result["transfer"]) == (str(mine), False)
    # The same content under its embedded name is no transfer.
    assert train_run_module.evaluation_map(run, "helsinki", False) == ("helsinki", False)

    assert main([*args, "--map", "kotka"]) == 2
    assert errors(capsys) == [f"error: {str(run)!r} was trained on {mine}, not kotka; add --transfer to test it "
                              "on another map"]  # fmt: skip
    other = tmp_path / "other.npz"  # Helsinki's streets under another name: another map file
    city, info = load_map(HELSINKI)
    save_map(other, city, info.__class__(**{**info.__dict__, "name": "not Helsinki"}))
    assert main([*args, "--map", str(other)]) == 2
    assert main([*args, "--map", str(other), "--transfer"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["map"], result["transfer"]) == (str(other), True)

    shutil.copy(other, mine)  # the run's own map file has changed since it was trained
    assert main(args) == 2
    assert "which is missing or has changed since" in errors(capsys)[-1]


def test_a_run_records_its_map_file_with_a_content_hash(tmp_path):
    mine = tmp_path / "mine.npz"
    shutil.copy(HELSINKI, mine)
    assert train_run_module.map_record(str(mine)) == {"map": str(mine), "map_sha256": file_sha256(HELSINKI)}
    assert train_run_module.map_record("kotka") == {"map": "kotka"}


# 5. Non-finite numbers.


@pytest.mark.parametrize("setting", ["lr=inf", "ent_coef=nan", "talent_lr=-inf", "fixed_range_m=nan"])
def test_non_finite_settings_are_refused_before_anything_is_written(setting, tiny, tmp_path, capsys):
    assert main([*TRAIN, "--set", setting, "--out", str(tmp_path / "r")]) == 2
    [error] = errors(capsys)
    assert f"TrainConfig.{setting.split('=')[0]} must be a finite number" in error
    assert not (tmp_path / "r").exists()
    assert main([*TRAIN, "--checkpoint-every", "nan", "--out", str(tmp_path / "r")]) == 2
    assert not (tmp_path / "r").exists()


def test_training_stops_at_the_first_non_finite_update_and_writes_no_nan(tiny, tmp_path, monkeypatch, capsys):
    real = train_run_module.metric_rows

    def diverging(metrics, first_update, steps):
        rows = real(metrics, first_update, steps)
        for row in rows:
            if row["update"] == 3:
                row["policy_loss"] = float("nan")
        return rows

    monkeypatch.setattr(train_run_module, "metric_rows", diverging)
    out = tmp_path / "run"
    assert main([*TRAIN, "--out", str(out)]) == 2
    [error] = errors(capsys)
    assert error.startswith("error: training diverged at update 3 (seed 0): policy_loss not finite")
    assert "checkpoint 2 is kept" in error
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert max(r["update"] for r in rows) == 2 and not (out / "talents.json").exists()
    assert dumps({"x": [float("nan"), float("inf"), 1.5]}) == '{"x": [null, null, 1.5]}'


def test_a_run_with_non_finite_talents_is_refused_by_evaluate(whole, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(whole, run)
    talents = json.loads((run / "talents.json").read_text())
    talents["per_seed"][0]["range_m"] = float("nan")
    (run / "talents.json").write_text(json.dumps(talents))
    capsys.readouterr()
    assert main(["evaluate", str(run), "--episodes", "1", "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "holds non-finite talents; the training run diverged" in captured.err


# 6. Output errors.


def test_output_paths_that_cannot_be_written_are_one_error_line(whole, tiny, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("mine")
    run_with_a_folder = tmp_path / "run"
    (run_with_a_folder / "talents.json").mkdir(parents=True)
    a_folder_named_png = tmp_path / "replay.png"
    a_folder_named_png.mkdir()
    cases = [
        ([*TRAIN, "--out", str(a_file)], "is a file, not a folder"),
        ([*TRAIN, "--out", str(a_file / "run")], "is a file, not a folder"),
        ([*TRAIN, "--out", str(run_with_a_folder)], "is a folder where swarmjax writes a file"),
        (["codesign", "--devices", "1", "--out", str(a_file)], "is a file, not a folder"),
        (["evaluate", str(whole), "--replay", str(a_folder_named_png)], "it is a folder"),
        (["evaluate", str(whole), "--replay", str(a_file / "replay.png")], "is a file, not a folder"),
    ]
    for args, reason in cases:
        before = snapshot(tmp_path)
        assert main(args) == 2, args
        [error] = errors(capsys)
        assert reason in error, (args, error)
        assert snapshot(tmp_path) == before


def test_a_folder_that_cannot_be_created_is_one_error_line(tiny, capsys):
    assert main([*TRAIN, "--out", "/proc/swarmjax-run"]) == 2  # /proc takes no new folders, even from root
    assert errors(capsys)[0].startswith("error: cannot create the folder '/proc/swarmjax-run': ")
    # An I/O error later on (a full disk, say) is a user error naming the path, not a traceback.
    with pytest.raises(SwarmjaxError, match="^cannot use '/proc/swarmjax-file': "):
        with io_errors():
            open("/proc/swarmjax-file", "w")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_folder_is_one_error_line(tiny, tmp_path, capsys):
    locked_away = tmp_path / "ro"
    locked_away.mkdir(mode=0o500)
    assert main([*TRAIN, "--out", str(locked_away / "run")]) == 2
    assert "no permission to write into" in errors(capsys)[0]


# 7. Validation before the first write.


def test_a_refused_command_leaves_the_folder_byte_identical(tiny, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "config.json").write_text('{"my": "own config"}\n')
    (mine / "notes.txt").write_text("keep me\n")
    not_a_map = tmp_path / "map.npz"
    not_a_map.write_bytes(b"\x89PNG\r\n\x1a\n")
    refused = [
        ["--devices", "3"],  # 3 devices do not split num_envs = 32
        ["--map", str(not_a_map)],
        ["--set", "lr=inf"],
        ["--steps", str(10**16)],
        ["--pareto", str(tmp_path / "none.npz")],
        ["--resume"],  # what is there is not a run of these settings
    ]
    before = snapshot(mine)
    for extra in refused:
        assert main([*TRAIN, *extra, "--out", str(mine)]) == 2, extra
        assert snapshot(mine) == before, extra
    assert len(errors(capsys)) == len(refused)


# 8. Huge --steps.


def test_huge_step_counts_are_refused_at_once_and_long_runs_keep_short_chunks(tmp_path, capsys):
    def too_slow(signum, frame):
        raise AssertionError("--steps 10^16 hung")

    previous = signal.signal(signal.SIGALRM, too_slow)
    signal.alarm(60)
    try:
        assert main(["train", "--mode", "codesign", "--steps", str(10**16), "--out", str(tmp_path / "r")]) == 2
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    [error] = errors(capsys)
    assert "is more than a run may train: at most 10,000,000,000 decisions per seed" in error
    assert not (tmp_path / "r").exists()
    updates = train_config.QUICK.replace(total_steps=10**9).num_updates  # 244,140 updates
    assert 1 < default_chunk(updates) <= MAX_CHUNK_UPDATES and updates % default_chunk(updates) == 0
    assert default_chunk(train_config.QUICK.num_updates) == 1 and default_chunk(183) == 3  # as before


# 9. Map files with bad metadata, folders and other files as --map.


def _bundle_with_meta(path: Path, meta_text: str) -> Path:
    city, _ = load_map(HELSINKI)
    np.savez(path, meta=np.array(meta_text), **to_numpy(city))
    return path


def test_map_files_with_bad_metadata_or_of_another_kind_say_what_is_wrong(tmp_path, capsys):
    good = json.loads(str(np.load(HELSINKI)["meta"]))
    png = tmp_path / "map.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    cases = {
        _bundle_with_meta(tmp_path / "text.npz", "not JSON {"): "bad map metadata: not JSON",
        _bundle_with_meta(tmp_path / "list.npz", "[1, 2]"): "bad map metadata: a JSON list, not an object",
        _bundle_with_meta(tmp_path / "extra.npz", json.dumps({**good, "colour": "red"})): "unknown field(s) colour",
        _bundle_with_meta(tmp_path / "name.npz", json.dumps({**good, "name": 7})): "name must be a string, got 7",
        _bundle_with_meta(tmp_path / "origin.npz", json.dumps({**good, "origin": [1]})): "origin must be a list of two",
        tmp_path: "is a folder, not a map file",
        png: "not a zip archive",
    }
    for path, reason in cases.items():
        with pytest.raises(SwarmjaxError, match=None) as err:
            load_map(path)
        assert reason in str(err.value), (path, err.value)
        assert main(["evaluate", "--policy", "greedy", "--map", str(path), "--episodes", "1"]) == 2
        assert reason in errors(capsys)[0]
