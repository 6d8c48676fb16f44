"""Live progress and metric files of a training run.

Each PPO update of each seed becomes one row (a flat ``dict`` of numbers), appended to
``metrics.jsonl`` and ``metrics.csv``. JSONL is the record; on resume both files are rewritten
(atomically) from the rows the checkpoint covers, so rows of updates that the resumed run redoes
are not duplicated, and a line half-written by a kill is dropped.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from tqdm.auto import tqdm

from swarmjax.env.types import TALENT_NAMES
from swarmjax.io import dumps, write_text

#: Scalar metrics copied as they are.
SCALARS = (
    "return", "success", "survival", "time_s", "episodes",
    "policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac",
)  # fmt: skip

#: Scalars only some runs have (the loss towards the greedy commander, when kickstarting).
OPTIONAL_SCALARS = ("teacher_ce",)


def metric_rows(metrics: dict[str, np.ndarray], first_update: int, steps_per_update: int) -> list[dict[str, Any]]:
    """Flatten a chunk of metrics to rows.

    Args:
        metrics: arrays shaped ``[S, U, ...]`` (seeds, updates) as the vmapped chunk returns them.
        first_update: update index (from 0) of the chunk's first update.
        steps_per_update: environment decisions per update and seed.

    Returns:
        ``S * U`` rows with ``update`` (1-based count of updates done), ``seed``, ``env_steps``,
        the scalars, the deterministic talents (``search_speed`` ...), the mean talents of the
        episodes that ended (``episode_search_speed`` ...) and the talent head's std.
    """
    m = {k: np.asarray(v) for k, v in metrics.items()}
    n_seeds, n_updates = m["return"].shape[:2]
    rows = []
    for u in range(n_updates):
        for s in range(n_seeds):
            update = first_update + u + 1
            row: dict[str, Any] = {"update": update, "seed": s, "env_steps": update * steps_per_update}
            row.update({k: float(m[k][s, u]) for k in (*SCALARS, *OPTIONAL_SCALARS) if k in m})
            for i, name in enumerate(TALENT_NAMES):
                row[name] = float(m["talents"][s, u, i])
                row[f"episode_{name}"] = float(m["episode_talents"][s, u, i])
            row.update({f"talent_std_{i}": float(v) for i, v in enumerate(m["talent_std"][s, u])})
            rows.append(row)
    return rows


def read_rows(path: str | os.PathLike, up_to_update: int | None = None) -> list[dict[str, Any]]:
    """Complete rows of a ``metrics.jsonl`` (with ``update <= up_to_update`` if given)."""
    p = Path(path)
    if not p.is_file():
        return []
    rows = []
    for line in p.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut short by a kill
        if up_to_update is None or row["update"] <= up_to_update:
            rows.append(row)
    return rows


class MetricsLog:
    """``metrics.jsonl`` and ``metrics.csv`` of a run directory.

    Args:
        run_dir: the run directory.
        keep_up_to: on resume, the checkpoint's update count: rows after it are dropped. ``None``
            starts fresh files.
    """

    def __init__(self, run_dir: str | os.PathLike, keep_up_to: int | None = None):
        self.jsonl = Path(run_dir) / "metrics.jsonl"
        self.csv = Path(run_dir) / "metrics.csv"
        rows = read_rows(self.jsonl, keep_up_to) if keep_up_to is not None else []
        self._columns: list[str] | None = list(rows[0]) if rows else None
        write_text(self.jsonl, "".join(dumps(r) + "\n" for r in rows))
        write_text(self.csv, self._csv_text(rows, header=True) if rows else "")

    def _csv_text(self, rows: Iterable[dict[str, Any]], header: bool) -> str:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self._columns, lineterminator="\n")
        if header:
            writer.writeheader()
        writer.writerows(rows)
        return buf.getvalue()

    def append(self, rows: list[dict[str, Any]]) -> None:
        """Append rows to both files."""
        if not rows:
            return
        header = self._columns is None
        if header:
            self._columns = list(rows[0])
        with open(self.jsonl, "a") as f:
            f.write("".join(dumps(r) + "\n" for r in rows))
        with open(self.csv, "a") as f:
            f.write(self._csv_text(rows, header))


class ProgressBar:
    """A tqdm bar over updates showing the latest return, success rate and talents (seed means)."""

    def __init__(self, total_updates: int, done: int = 0, codesign: bool = True, disable: bool | None = None):
        self.codesign = codesign
        self._bar = tqdm(total=total_updates, initial=done, unit="upd", dynamic_ncols=True, disable=disable)

    def update(self, rows: list[dict[str, Any]]) -> None:
        """Advance by the updates in ``rows`` and show the newest update's seed means."""
        if not rows:
            return
        newest = max(r["update"] for r in rows)
        latest = [r for r in rows if r["update"] == newest]
        mean = lambda key: float(np.mean([r[key] for r in latest]))  # noqa: E731
        postfix = {"return": f"{mean('return'):+.3f}", "success": f"{mean('success'):.2f}"}
        if self.codesign:
            postfix.update(
                search=f"{mean('search_speed'):.2f}",
                cruise=f"{mean('cruise_speed_mps'):.1f}",
                range=f"{mean('range_m'):.0f}",
            )
        self._bar.set_postfix(postfix, refresh=False)
        self._bar.update(newest - self._bar.n)

    def close(self) -> None:
        self._bar.close()
