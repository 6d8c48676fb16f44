"""95 % intervals that hold a test's own noise: a stratified bootstrap over seeds, test scenarios
and episodes (after the stratified bootstrap of Agarwal et al., 2021, "Deep RL at the edge of the
statistical precipice", which resamples the runs of each task; here the strata are scenarios).

A test lays its ``N`` episodes out by seed and scenario: seed ``k`` (a training seed of a policy,
or one key of a baseline) plays episode ``i`` on bank scenario ``i mod S``, so every seed meets
every scenario, ``m`` times or so. One resample draws, independently:

1. the scenarios: as many as the test played, uniformly with replacement from those it played;
2. the seeds: as many as the test had, uniformly with replacement (seeds are crossed with scenarios,
   one seed plays them all, so one draw of seeds serves every drawn scenario);
3. for each drawn (scenario, seed) pair, that cell's episodes: as many as the cell holds, uniformly
   with replacement from its own episodes.

A statistic is then the same statistic of the drawn episodes (a mean counts each drawn copy once).
:data:`RESAMPLES` resamples from the fixed numpy seed :data:`RESAMPLE_SEED` (the same outcomes always
give the same interval), and the 95 % interval is the 2.5 % and 97.5 % quantiles of the statistic
over the resamples (percentile interval).

Why all three levels: a bank's scenarios differ far more than a scenario's episodes do (most are won
or lost every time), so resampling episodes alone would be far too narrow, and seeds that agree (a
deterministic policy, or trained seeds rescuing the same episodes) say nothing about the scenarios
at all: a Student-t interval over seed means then has width 0. Resampling at every level counts an
episode's own noise at each level: the number of times one episode is drawn has a variance of
``(2 - 1/K)(2 - 1/S) - 1/m`` (``K`` seeds, ``S`` scenarios, ``m`` episodes per cell) where a bootstrap
of episodes alone has 1, so the interval errs wide rather than narrow. A mean's interval has width 0
exactly where every outcome it reads is the same (``tests/test_intervals.py`` checks both ways on
random small tests): a deterministic policy on a bank whose scenarios it wins and loses gets a
non-zero interval, and so do seeds that rescue the same episodes.

Paired statistics (two policies on the same episodes, two talent points on the same episodes) read
one set of resamples for both sides: a drawn episode counts for both, so the pairing holds.

The per-episode outcomes a test's intervals come from are kept beside its JSON as an ``.npz``
(:func:`write_outcomes`), so any of them can be recomputed.
"""

from __future__ import annotations

import os
from typing import Mapping, Sequence

import numpy as np

from swarmjax.errors import SwarmjaxError
from swarmjax.io import atomic_path

#: Resamples per interval.
RESAMPLES = 2000
#: Seed of the numpy generator that draws the resamples.
RESAMPLE_SEED = 0
#: Entries of the index arrays drawn at once (bounds the memory of a large test).
_DRAW_BLOCK = 1 << 22


def episode_layout(episodes_per_seed: Sequence[int], num_scenarios: int | None) -> tuple[np.ndarray, np.ndarray]:
    """``(scenario i64[N], seed i64[N])`` of seeds' episodes laid end to end, seed by seed, where
    episode ``i`` of every seed played scenario ``i mod num_scenarios`` (with ``None``: each episode
    index is its own scenario, right where a bank has at least as many scenarios as episodes)."""
    scenario = [np.arange(n) if num_scenarios is None else np.arange(n) % num_scenarios for n in episodes_per_seed]
    seed = [np.full(n, k) for k, n in enumerate(episodes_per_seed)]
    return np.concatenate(scenario), np.concatenate(seed)


def percentile_interval(samples: np.ndarray) -> list[float | None]:
    """The 2.5 % and 97.5 % quantiles of a statistic's resamples ``f[R]``; resamples where it is
    undefined (``NaN``: a mean over no drawn episode) are left out, and ``[None, None]`` if all are."""
    defined = np.asarray(samples, np.float64)
    defined = defined[~np.isnan(defined)]
    if defined.size == 0:
        return [None, None]
    low, high = np.quantile(defined, [0.025, 0.975])
    return [float(low), float(high)]


class StratifiedBootstrap:
    """The resamples of one test's episodes (module doc), drawn once and read by every statistic of
    the test, so statistics of the same episodes stay paired.

    Args:
        scenario: ``int[N]`` the scenario each episode played.
        seed: ``int[N]`` the seed that played it (``None``: one seed).
        resamples: how many resamples.

    Attributes:
        episodes: ``N``.
        counts: ``f64[resamples, N]`` how many times each episode is drawn in each resample.
    """

    def __init__(self, scenario, seed=None, *, resamples: int = RESAMPLES):
        scenario = np.asarray(scenario).reshape(-1)
        seed = np.zeros_like(scenario) if seed is None else np.asarray(seed).reshape(-1)
        if scenario.size == 0 or seed.shape != scenario.shape or resamples < 1:
            raise SwarmjaxError(
                f"a bootstrap needs episodes with one scenario and one seed each and at least one resample, "
                f"got {scenario.size} scenario ids, {seed.size} seed ids and {resamples} resamples"
            )
        self.episodes = scenario.size
        _, scenario_id = np.unique(scenario, return_inverse=True)
        _, seed_id = np.unique(seed, return_inverse=True)
        self._scenarios, self._seeds = int(scenario_id.max()) + 1, int(seed_id.max()) + 1
        cell = seed_id * self._scenarios + scenario_id
        self._by_cell = np.argsort(cell, kind="stable")  # episode indices, cell after cell
        self._cell_size = np.bincount(cell, minlength=self._seeds * self._scenarios)
        self._cell_start = np.cumsum(self._cell_size) - self._cell_size  # where a cell begins in _by_cell
        rng = np.random.default_rng(RESAMPLE_SEED)
        block = max(1, _DRAW_BLOCK // (self._scenarios * self._seeds * int(self._cell_size.max())))
        self.counts = np.concatenate(
            [self._draw(rng, min(block, resamples - start)) for start in range(0, resamples, block)]
        ).astype(np.float64)

    def _draw(self, rng: np.random.Generator, resamples: int) -> np.ndarray:
        """``i64[resamples, N]`` draw counts of ``resamples`` resamples."""
        scenarios = rng.integers(0, self._scenarios, (resamples, self._scenarios))
        seeds = rng.integers(0, self._seeds, (resamples, self._seeds))
        cell = seeds[:, None, :] * self._scenarios + scenarios[:, :, None]  # [resamples, S, K]: drawn cells
        size = self._cell_size[cell]
        widest = int(self._cell_size.max())
        slot = rng.integers(0, np.maximum(size, 1)[..., None], (*cell.shape, widest), dtype=np.int32)
        taken = np.arange(widest) < size[..., None]  # a cell of m episodes draws m of them
        # Counted by position in the cell-sorted order (``_by_cell``), then put back in episode order.
        offset = (np.arange(resamples) * self.episodes)[:, None, None, None]  # resample r counts in row r
        position = self._cell_start[cell][..., None] + slot + offset
        sorted_counts = np.bincount(position[taken], minlength=resamples * self.episodes)
        counts = np.empty((resamples, self.episodes), np.int64)
        counts[:, self._by_cell] = sorted_counts.reshape(resamples, self.episodes)
        return counts

    def means(self, values, where=None) -> np.ndarray:
        """``f64[resamples, ...]``: the mean of ``values`` ``f[..., N]`` over each resample's drawn
        episodes, each row of the leading axes on its own; with ``where`` ``bool[..., N]`` only over the
        drawn episodes where it holds (``NaN`` where a resample drew none of them)."""
        values = np.asarray(values, np.float64)
        if values.shape[-1:] != (self.episodes,):
            raise SwarmjaxError(f"outcomes of {values.shape[-1:]} episodes for a bootstrap of {self.episodes}")
        weight = np.broadcast_to(1.0 if where is None else np.asarray(where, np.float64), values.shape)
        rows, w = values.reshape(-1, self.episodes), weight.reshape(-1, self.episodes)
        read = w > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            means = (self.counts @ (np.where(read, rows, 0.0) * w).T) / (self.counts @ w.T)
        # A mean lies between the least and the largest outcome it reads; clipped there, rounding can
        # neither move it out (a rate below 0) nor give outcomes that are all the same another mean.
        low = np.where(read, rows, np.inf).min(axis=1)
        high = np.where(read, rows, -np.inf).max(axis=1)
        means = np.clip(means, low, high)
        return means.reshape(-1, *values.shape[:-1])

    def interval(self, values, where=None, bounds=None) -> list[float | None]:
        """95 % interval of the mean of ``values`` ``f[N]`` (over the episodes where ``where`` holds);
        ``bounds``, the range an outcome can take, widens it where every outcome is the same
        (:func:`rule_of_three`)."""
        if np.ndim(values) != 1:
            raise SwarmjaxError(f"the interval of a mean wants one outcome per episode, got shape {np.shape(values)}")
        found = percentile_interval(self.means(values, where))
        read = np.asarray(values, np.float64)[slice(None) if where is None else np.asarray(where, bool)]
        return rule_of_three(found, read, bounds)

    def difference_interval(self, a, b, bounds=None) -> list[float | None]:
        """95 % interval of the mean of ``a - b`` over all their outcomes, ``a`` and ``b`` ``f[..., N]``
        paired on the same episodes (co-design and the fixed design on the same seeds' episodes;
        talent points at two ranges, row by row), both sides read from the same resamples; ``bounds``
        as in :meth:`interval`, for the difference."""
        difference = np.asarray(a, np.float64) - np.asarray(b, np.float64)
        rows = self.means(difference).reshape(self.counts.shape[0], -1)
        found = percentile_interval(rows.mean(axis=1))  # every row holds N outcomes: their mean is the pooled one
        return rule_of_three(found, difference, bounds, episodes=self.episodes)

    def spread_interval(self, points, bounds=None) -> list[float | None]:
        """95 % interval of the largest minus the smallest mean among ``points`` ``f[P, N]`` (talent
        points on the same episodes), the whole max-min taken in each resample; ``bounds``, the range
        one outcome can take, widens it where the points agree on every episode (no resample can
        then show a spread, and the points' rates may still differ by the rule of three's margin)."""
        points = np.asarray(points, np.float64)
        means = self.means(points)
        found = percentile_interval(means.max(axis=1) - means.min(axis=1))
        if bounds is None or found[0] != found[1] or np.ptp(points, axis=0).any():
            return found
        agree = np.zeros(self.episodes)  # the paired differences between any two points: all 0
        return [0.0, rule_of_three([0.0, 0.0], agree, (0.0, bounds[1] - bounds[0]))[1]]


def rule_of_three(found: list[float | None], outcomes, bounds, episodes: int | None = None) -> list[float | None]:
    """``found`` widened where it has width 0 because every outcome it read is the same value ``v``.

    A resampling interval can then say nothing of how often another value would come up; the rule
    of three (Hanley and Lippman-Hand, 1983) bounds that share by ``3 / n`` at 95 % after ``n``
    episodes without one, so the mean lies within ``3 / n`` of the way from ``v`` to either of
    ``bounds`` (the range one outcome can take). ``n`` is ``episodes`` (outcomes of several talent
    points on the same episodes are not independent), by default the number of outcomes. Without
    ``bounds``, or with outcomes that differ, ``found`` is returned as it is.
    """
    outcomes = np.asarray(outcomes, np.float64).reshape(-1)
    if bounds is None or found[0] is None or found[0] != found[1] or outcomes.size == 0:
        return found
    value = outcomes[0]
    if np.any(outcomes != value):
        return found
    low, high = bounds
    margin = min(1.0, 3.0 / (outcomes.size if episodes is None else episodes))
    return [float(value - margin * (value - low)), float(value + margin * (high - value))]


def write_outcomes(path: str | os.PathLike, groups: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    """Per-episode outcomes ``{group: {field: array}}`` (a group: one policy or a set of talent
    points; its arrays end in the episode axis) as one ``.npz`` of arrays named ``group/field``,
    written atomically: a reader finds the whole file or none."""
    arrays = {f"{group}/{field}": np.asarray(a) for group, fields in groups.items() for field, a in fields.items()}
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)


def read_outcomes(path: str | os.PathLike) -> dict[str, dict[str, np.ndarray]]:
    """What :func:`write_outcomes` wrote: ``{group: {field: array}}``."""
    groups: dict[str, dict[str, np.ndarray]] = {}
    with np.load(path) as file:
        for name in file.files:
            group, field = name.split("/", 1)
            groups.setdefault(group, {})[field] = file[name]
    return groups
