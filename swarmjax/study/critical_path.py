"""The critical path over many episodes: how the mission time splits, successes and failures apart,
whose work bound it, and why the failures failed (per episode: :mod:`swarmjax.env.timeline`).

:func:`critical_path_summary` is an evaluation's ``critical_path`` (and each sensitivity point's);
:func:`plot_critical_path` and :func:`critical_path_markdown` show several policies' side by side.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from swarmjax.config import EnvConfig
from swarmjax.env.types import FAILURE_CAUSES, LOSS_NAMES, NO_FAILURE, NOT_LOST, SPLIT_NAMES

SPLIT_COLORS = {"uav_flight": "#9ecae1", "uav_sweep": "#3182bd", "ugv_drive": "#fdae6b", "ugv_search": "#e6550d",
                "waiting": "0.8"}
CAUSE_COLORS = {"ugvs_lost_bomb": "crimson", "ugvs_lost_patrol": "darkorange", "ugvs_lost_range": "tab:purple",
                "time_limit": "0.45", "stuck": "0.7"}


def _kinds(slots: np.ndarray, n_uav: int) -> dict[str, float]:
    """Fractions of ``slots`` that are UAV platoons, UGV platoons and none (-1)."""
    return {
        "uav": float(np.mean((slots >= 0) & (slots < n_uav))),
        "ugv": float(np.mean(slots >= n_uav)),
        "none": float(np.mean(slots < 0)),
    }


def _group(out: Mapping[str, np.ndarray], mask: np.ndarray, n_uav: int) -> dict[str, Any]:
    """The mean critical path of the episodes under ``mask`` (``None`` for means over no episode)."""
    n = int(mask.sum())
    if n == 0:
        return {"episodes": 0, "time_s": None, "split_s": None, "detection_s": None, "detected_by": None,
                "critical_platoon": None, "ugv_platoons_lost": None}
    detection = out["detection_s"][mask]
    lost = out["lost_to"][mask][:, n_uav:]
    return {
        "episodes": n,
        "time_s": float(out["time_s"][mask].mean()),
        "split_s": dict(zip(SPLIT_NAMES, map(float, out["split_s"][mask].mean(axis=0)))),
        "detection_s": float(detection[detection >= 0].mean()) if (detection >= 0).any() else None,
        "detected_by": _kinds(out["detector"][mask], n_uav),
        "critical_platoon": _kinds(out["critical_platoon"][mask], n_uav),
        "ugv_platoons_lost": {
            name: float((lost == code).sum(axis=-1).mean()) for code, name in enumerate(LOSS_NAMES) if code != NOT_LOST
        },
    }


def critical_path_summary(out: Mapping[str, Any], config: EnvConfig) -> dict[str, Any]:
    """Per-episode arrays of :func:`~swarmjax.study.evaluate.play` (any leading shape) summed up.

    Returns:
        ``split_order`` (:data:`~swarmjax.env.types.SPLIT_NAMES`); ``successful`` and ``failed``,
        each with its ``episodes``, mean ``time_s``, mean ``split_s`` per part, mean ``detection_s``
        (over the episodes where the victim was located), the fractions of episodes ``detected_by``
        a UAV, a UGV or none and whose ``critical_platoon`` was a UAV, a UGV or none, and the mean
        ``ugv_platoons_lost`` per episode by cause; and ``failure_causes``: per cause the ``count``
        and the ``fraction`` of the failed episodes.
    """
    n_platoons = config.n_platoons
    flat = {name: np.asarray(out[name]) for name in ("time_s", "detection_s", "detector", "critical_platoon")}
    flat = {name: v.reshape(-1) for name, v in flat.items()}
    flat["split_s"] = np.asarray(out["split_s"]).reshape(-1, len(SPLIT_NAMES))
    flat["lost_to"] = np.asarray(out["lost_to"]).reshape(-1, n_platoons)
    ok = np.asarray(out["success"], bool).reshape(-1)
    cause = np.asarray(out["failure_cause"]).reshape(-1)[~ok]
    share = lambda code: float((cause == code).mean()) if cause.size else None  # noqa: E731
    return {
        "split_order": list(SPLIT_NAMES),
        "successful": _group(flat, ok, config.n_uav),
        "failed": _group(flat, ~ok, config.n_uav),
        "failure_causes": {
            name: {"count": int((cause == code).sum()), "fraction": share(code)}
            for code, name in enumerate(FAILURE_CAUSES) if code != NO_FAILURE
        },
    }


def plot_critical_path(summaries: Mapping[str, Mapping[str, Any]], *, ax=None):
    """The mean critical-path split of each policy's successful and failed episodes as stacked
    horizontal bars, and beside it each policy's failures by cause (as shares of all its episodes,
    so a bar's length is the failure rate). ``summaries``: ``{policy: critical_path_summary}``;
    ``ax``: two axes. Returns the Figure."""
    from swarmjax.figures import panels

    rows = [(f"{name}: {label} ({s[group]['episodes']})", s[group]["split_s"])
            for name, s in summaries.items() for group, label in (("successful", "rescued"), ("failed", "failed"))
            if s[group]["episodes"]]
    fig, (left, right) = panels(ax, 1, 2, figsize=(12, 0.45 * len(rows) + 1.8), gridspec_kw={"width_ratios": [3, 2]})
    y = np.arange(len(rows))[::-1]
    start = np.zeros(len(rows))
    for part in SPLIT_NAMES:
        width = np.array([split[part] for _, split in rows])
        left.barh(y, width, left=start, color=SPLIT_COLORS[part], label=part.replace("_", " "))
        start += width
    left.set_yticks(y, [label for label, _ in rows], fontsize=8)
    left.set_xlabel("mean mission time on the critical path [s]")
    left.legend(fontsize=7, ncols=len(SPLIT_NAMES), loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)

    names = list(summaries)
    y = np.arange(len(names))[::-1]
    start = np.zeros(len(names))
    for cause in FAILURE_CAUSES[1:]:
        share = []
        for s in summaries.values():
            episodes = s["successful"]["episodes"] + s["failed"]["episodes"]
            share.append(s["failure_causes"][cause]["count"] / max(episodes, 1))
        right.barh(y, share, left=start, color=CAUSE_COLORS[cause], label=cause.replace("_", " "))
        start += np.asarray(share)
    right.set_yticks(y, names, fontsize=8)
    right.set_xlim(0.0, max(0.05, float(start.max()) * 1.1))
    right.set_xlabel("failed episodes, by cause (share of all episodes)")
    right.legend(fontsize=7, ncols=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    return fig


def critical_path_markdown(summaries: Mapping[str, Mapping[str, Any]], figure: str) -> list[str]:
    """A report section: the split table, the failure causes table and the ``figure`` (a file name)."""
    lines = [
        "## The critical path",
        "",
        "The detecting platoon's timeline up to the moment the victim's building is known, then the "
        "rescuing UGV platoon's (for a failure, the UGV platoon that held out longest) to the end, split "
        "by status (`docs/simulator.md`). Mean seconds per episode:",
        "",
        "| policy | episodes | " + " | ".join(p.replace("_", " ") for p in SPLIT_NAMES)
        + " | detected by a UAV | critical platoon a UGV |",
        "|---|---|" + "---|" * (len(SPLIT_NAMES) + 2),
    ]
    for name, s in summaries.items():
        for group, label in (("successful", "rescued"), ("failed", "failed")):
            g = s[group]
            if g["episodes"]:
                parts = " | ".join(f"{g['split_s'][p]:.1f}" for p in SPLIT_NAMES)
                lines.append(f"| {name}, {label} | {g['episodes']} | {parts} | {100 * g['detected_by']['uav']:.0f} % "
                             f"| {100 * g['critical_platoon']['ugv']:.0f} % |")
    causes = FAILURE_CAUSES[1:]
    lines += [
        "",
        "| policy | failed | " + " | ".join(c.replace("_", " ") for c in causes) + " |",
        "|---|---|" + "---|" * len(causes),
    ]
    for name, s in summaries.items():
        counts = " | ".join(str(s["failure_causes"][c]["count"]) for c in causes)
        lines.append(f"| {name} | {s['failed']['episodes']} | {counts} |")
    return [*lines, "", f"![critical path]({figure})", ""]
