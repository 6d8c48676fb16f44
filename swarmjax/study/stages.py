"""Resumable multi-stage studies: each stage writes into its own folder and is skipped once done.

A stage is done when ``DIR/<stage>/done.json`` exists; it holds the stage's summary (anything
JSON-serialisable, such as paths of what it wrote and measured timings). Re-running a study with the
same ``DIR`` and the same configuration reuses finished stages; a different configuration is an
error rather than a silent mix of two studies. A stage that fails is named in the error, and
what earlier stages wrote stays where it is.

A stage's ``seconds`` count every attempt at it, so a study killed and re-run reports what its
results cost, not only the last attempt: each attempt notes its start in ``<stage>/attempt.json``,
and a later attempt credits the earlier one with the time up to the last file it wrote (the work
it kept; what it did after its last write is redone and counted once). ``compile_seconds`` is the
part of the last attempt spent tracing and compiling (:func:`swarmjax._compile.compile_seconds`);
the rest of ``seconds`` is running.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from swarmjax._compile import compile_seconds
from swarmjax.errors import SwarmjaxError
from swarmjax.io import write_json

ATTEMPT = "attempt.json"

#: What :func:`run_stages` adds to every stage's summary: its cost, not its results.
BOOKKEEPING = ("seconds", "compile_seconds", "earlier_attempts_s")


@dataclasses.dataclass(frozen=True)
class Stage:
    """One step of a study: ``run(folder, results)`` returns the stage summary.

    ``results`` maps the names of earlier stages to their summaries.
    """

    name: str
    title: str
    run: Callable[[Path, dict[str, Any]], dict[str, Any]]


def run_stages(
    out: str | Path,
    stages: Sequence[Stage],
    config: dict[str, Any],
    *,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run ``stages`` in order under ``out``; returns ``{stage: summary}`` with ``seconds`` and
    ``compile_seconds`` each.

    Raises:
        SwarmjaxError: ``out`` holds a study with another configuration, or a stage met bad input.
        Exception: whatever else a stage raised, with a note naming the stage.
    """
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    config_path = root / "study.json"
    if config_path.exists():
        previous = json.loads(config_path.read_text())
        if previous != json.loads(json.dumps(config)):
            raise SwarmjaxError(
                f"{str(root)!r} holds a study with another configuration ({config_path}); use a new --out"
            )
    else:
        write_json(config_path, config)

    results: dict[str, Any] = {}
    for k, stage in enumerate(stages, 1):
        folder = root / stage.name
        done = folder / "done.json"
        prefix = f"[{k}/{len(stages)}] {stage.title}"
        if done.exists():
            results[stage.name] = json.loads(done.read_text())
            log(f"{prefix}: done earlier ({results[stage.name].get('seconds', 0):.1f} s), reused")
            continue
        log(f"{prefix} ...")
        folder.mkdir(parents=True, exist_ok=True)
        earlier = _start_attempt(folder)
        t0, compiled0 = time.perf_counter(), compile_seconds()
        try:
            summary = stage.run(folder, results)
        except SwarmjaxError as err:
            raise SwarmjaxError(f"stage {stage.name!r} failed: {err} (earlier stages are kept in {root})") from None
        except Exception as err:
            # A bug, not bad input: it keeps its type and traceback, and says which stage broke.
            err.add_note(f"in stage {stage.name!r} of the study in {root} (earlier stages are kept)")
            raise
        summary = dict(
            summary, seconds=time.perf_counter() - t0 + sum(earlier), compile_seconds=compile_seconds() - compiled0
        )
        if earlier:
            summary["earlier_attempts_s"] = earlier
        write_json(done, summary)
        results[stage.name] = summary
        attempts = f" over {len(earlier) + 1} attempts" if earlier else ""
        log(f"{prefix}: {summary['seconds']:.1f} s{attempts}")
    return results


def _start_attempt(folder: Path) -> list[float]:
    """Record a new attempt at the stage in ``folder``; returns the seconds of the earlier ones."""
    note = folder / ATTEMPT
    earlier: list[float] = []
    if note.exists():
        previous = json.loads(note.read_text())
        kept = [f.stat().st_mtime for f in folder.rglob("*") if f.is_file() and f != note]
        earlier = list(previous["earlier_s"]) + [max(0.0, max(kept, default=previous["started"]) - previous["started"])]
    write_json(note, {"started": time.time(), "earlier_s": earlier})
    return earlier
