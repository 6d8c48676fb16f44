"""The map of missions: where the body can matter, measured before any training.

For every mission of :func:`~swarmjax.scenario.missions.mission_family` (the ``sourced`` mission
and one axis changed at a time) the greedy commander flies the sensitivity stage's talent points
(:func:`~swarmjax.study.sensitivity.talent_sensitivity`) on that mission's training scenarios.
Two numbers per mission say whether co-design has anything to find:

* ``spread``: best minus worst greedy success along the fixed design's (5 km) Pareto curve, the
  room the choice of body leaves at the paper's baseline range;
* ``range_gain``: success at 15 km minus 5 km, search and cruise held.

Each comes with the stratified bootstrap interval of the sensitivity stage (over the paired
episodes and the training scenarios), and each mission with its critical-path split pooled along
the 5 km curve. The rule
that names the mission where the body matters most (:func:`most_body_sensitive`) is fixed here,
before any training on it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from swarmjax.scenario.missions import Mission, mission_family
from swarmjax.study.sensitivity import SensitivityConfig, map_sensitivity

#: What :func:`mission_map` records of each mission (beyond name, axis and summary).
NUMBERS = ("spread", "range_gain")


def _row(mission: Mission, sensitivity: dict[str, Any]) -> dict[str, Any]:
    curve = sensitivity["along_5km_curve"]
    return {
        "mission": mission.name,
        "axis": mission.axis or "reference",
        "summary": mission.summary,
        "greedy_success_5km": float(np.mean([p["success"] for p in curve])),
        "spread": sensitivity["along_5km_spread"],
        "spread_ci95": sensitivity["along_5km_spread_ci95"],
        "range_gain": sensitivity["range_15km_minus_5km"],
        "range_gain_ci95": sensitivity["ci95"],
        "critical_path": sensitivity["critical_path_5km"],
    }


def most_body_sensitive(rows: Sequence[dict[str, Any]]) -> str:
    """The mission where the body matters most: the largest greedy spread along the 5 km curve
    (the room a co-designer has against the paper's baseline), then the larger range gain."""
    return max(rows, key=lambda r: (r["spread"], r["range_gain"]))["mission"]


def body_matters(row: dict[str, Any], threshold: float = 0.05) -> bool:
    """The spread or the range gain is at least ``threshold`` with its interval above 0."""
    return any(row[n] >= threshold and row[f"{n}_ci95"][0] is not None and row[f"{n}_ci95"][0] > 0 for n in NUMBERS)


def mission_map(
    map_spec=None,
    cfg: SensitivityConfig = SensitivityConfig(),
    missions: Sequence[Mission] | None = None,
    model_path=None,
    progress=None,
) -> tuple[dict[str, Any], dict[str, dict]]:
    """The map of missions: ``(result, outcomes)``.

    ``result`` (JSON): ``missions`` (one row each: ``spread``, ``range_gain``, their ``*_ci95``,
    ``greedy_success_5km``, ``critical_path``), ``most_sensitive`` and ``where_the_body_matters``
    (the missions with a spread or range gain of at least 0.05 whose interval lies above 0).
    ``outcomes``: per mission name, its sensitivity stage's per-episode outcomes (the intervals'
    source, :func:`~swarmjax.study.sensitivity.talent_sensitivity`).

    Args:
        progress: called with each finished row (a progress bar's update).
    """
    rows, outcomes = [], {}
    for mission in mission_family() if missions is None else missions:
        summary, outcomes[mission.name] = map_sensitivity(map_spec, cfg, model_path, mission=mission)
        rows.append(_row(mission, summary))
        if progress is not None:
            progress(rows[-1])
    return {
        "episodes": cfg.episodes,
        "curve_points": cfg.curve_points,
        "grid": cfg.grid,
        "range_m": cfg.range_m,
        "long_range_m": cfg.long_range_m,
        "missions": rows,
        "most_sensitive": most_body_sensitive(rows),
        "where_the_body_matters": [r["mission"] for r in rows if body_matters(r)],
    }, outcomes


def plot_mission_map(result: dict[str, Any], ax=None):
    """Spread along the 5 km curve and range gain per mission, with their 95 % intervals, the
    0.05 line drawn; returns the Figure."""
    from swarmjax.figures import panels

    rows = result["missions"]
    fig, ax = panels(ax, figsize=(7.5, 0.45 * len(rows) + 1.6))
    y = np.arange(len(rows))
    series = ((-0.18, "spread", "spread along the 5 km curve"), (0.18, "range_gain", "15 km minus 5 km"))
    for offset, name, label in series:
        value = np.array([r[name] for r in rows])
        band = np.array([[np.nan if b is None else b for b in r[f"{name}_ci95"]] for r in rows]).T
        err = np.abs(np.nan_to_num(band - value, nan=0.0))
        ax.errorbar(value, y + offset, xerr=err, fmt="o", capsize=3, label=label)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axvline(0.05, color="tab:red", lw=0.8, ls="--", label="0.05")
    ax.set_yticks(y, [r["mission"] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("greedy success difference (training scenarios, paired episodes)")
    ax.set_title("where the body can matter", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    return fig


def outcomes_file(mission: str) -> str:
    """Where in a map's folder a mission's per-episode outcomes go (``sourced/uav1`` ->
    ``outcomes/sourced__uav1.npz``)."""
    return f"outcomes/{mission.replace('/', '__')}.npz"


def write_mission_map(folder, result: dict[str, Any], outcomes: dict[str, dict]) -> dict[str, str]:
    """``missions.json``, each mission's ``outcomes/*.npz`` (:func:`outcomes_file`, as the
    sensitivity stage writes its own) and ``fig_missions.png`` in ``folder``; returns their paths."""
    from swarmjax.figures import save_png
    from swarmjax.io import write_json
    from swarmjax.study.intervals import write_outcomes

    folder = Path(folder)
    (folder / "outcomes").mkdir(parents=True, exist_ok=True)
    for name, kept in outcomes.items():
        write_outcomes(folder / outcomes_file(name), kept)
    write_json(folder / "missions.json", result)
    save_png(plot_mission_map(result), folder / "fig_missions.png", dpi=120)
    return {"json": str(folder / "missions.json"), "figure": str(folder / "fig_missions.png")}
