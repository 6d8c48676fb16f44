"""Figures that compose: every plotting function of swarmjax draws on axes it is given, or on a new
figure, and returns the :class:`matplotlib.figure.Figure`; saving is the caller's business.

New figures are built without ``pyplot``: no backend is chosen or switched (a notebook keeps its
own), nothing is registered globally, so nothing needs closing, and a script writing hundreds of
figures keeps none of them in memory. A returned figure displays in Jupyter like any other.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from swarmjax.errors import SwarmjaxError
from swarmjax.io import atomic_path


def root_figure(ax) -> Any:
    """The top-level :class:`~matplotlib.figure.Figure` that ``ax`` belongs to (through subfigures)."""
    from matplotlib.figure import Figure

    fig = ax.figure
    while not isinstance(fig, Figure):
        fig = fig.figure
    return fig


def new_figure(figsize: tuple[float, float], **kwargs) -> Any:
    """A figure outside ``pyplot`` whose layout is tightened when it is drawn."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="tight", **kwargs)


def panels(
    ax=None, nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], dpi: float | None = None, **subplots
) -> tuple[Any, Any]:
    """``(figure, axes)`` for a plot of ``nrows x ncols`` panels.

    Without ``ax``: a :func:`new_figure` (of ``figsize`` and ``dpi``) and its axes, shaped as
    ``Figure.subplots`` shapes them (one ``Axes`` for one panel, else an array; ``subplots`` are its
    keywords). With ``ax`` (one ``Axes``, or a sequence of ``nrows * ncols``): those axes, shaped
    the same way, and their figure.
    """
    if ax is None:
        fig = new_figure(figsize, dpi=dpi)
        return fig, fig.subplots(nrows, ncols, **subplots)
    given = np.asarray(ax, dtype=object).reshape(-1)
    if given.size != nrows * ncols:
        raise SwarmjaxError(f"this plot draws {nrows * ncols} panel(s); got {given.size} axes")
    axes = given.reshape(nrows, ncols)
    if subplots.get("squeeze", True):
        axes = axes.item() if axes.size == 1 else axes.squeeze()
    return root_figure(given[0]), axes


def save_png(fig, path: str | os.PathLike, *, dpi: float | None = None) -> str:
    """Write ``fig`` to ``path`` as a PNG atomically; returns the file name (for report links)."""
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi if dpi is not None else "figure", format="png")
    return Path(path).name
