"""Training curves like the paper's Fig. 5: flight range, cruise speed, search speed and reward
over episodes, one line per seed, from a run's ``metrics.jsonl`` rows."""

from __future__ import annotations

from typing import Any

import numpy as np

PANELS = (
    ("episode_range_m", "range_m", "flight range (m)"),
    ("episode_cruise_speed_mps", "cruise_speed_mps", "cruise speed (m/s)"),
    ("episode_search_speed", "search_speed", "search speed"),
    ("return", None, "mission reward"),
)


def plot_curves(rows: list[dict[str, Any]], title: str = "", *, ax=None):
    """Draw the four panels on ``ax`` (four axes, row by row) if given, else on a new figure;
    returns the figure.

    Solid lines: the mean over the episodes that ended in each update (sampled talents, reward);
    dashed lines: the talent head's deterministic talents.
    """
    from swarmjax.figures import panels

    fig, axes = panels(ax, 2, 2, figsize=(10, 7), sharex=True)
    for seed in sorted({r["seed"] for r in rows}):
        seed_rows = sorted((r for r in rows if r["seed"] == seed), key=lambda r: r["update"])
        episodes = np.cumsum([r["episodes"] for r in seed_rows])
        for ax, (sampled, mode, label) in zip(axes.flat, PANELS):
            (line,) = ax.plot(episodes, [r[sampled] for r in seed_rows], lw=1.2, label=f"seed {seed}")
            if mode is not None:
                ax.plot(episodes, [r[mode] for r in seed_rows], ls="--", lw=1.0, color=line.get_color())
            ax.set_ylabel(label)
    for ax in axes[1]:
        ax.set_xlabel("episodes")
    axes.flat[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
