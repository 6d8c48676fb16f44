"""Talent sensitivity before any training: can the body matter on this mission at all?

The greedy commander (:func:`swarmjax.env.baselines.greedy_policy`) flies a set of talent points
on the *training* scenarios, every point on the same episodes (same scenario, victim thresholds and
adversary draws: one key for all), so differences between points are paired. Three sets:

* ``along_5km_curve``: points of the Pareto model with the fixed design's range (the paper's 5 km),
  from slow search and fast cruise to the reverse (:func:`iso_range_points`). The best of them is the
  paper's baseline, "the optimal Pareto value" at 5 km (:func:`select_fixed_design`);
* the same points with the long range (15 km) and search and cruise held: the effect of range alone,
  ``range_15km_minus_5km`` (paired over episodes, pooled along the curve);
* ``surface``: a grid of the decoder's square, decoded onto the Pareto surface.

If range gains nothing here with a commander that uses it, co-design has no range to learn; if the
5 km points all score alike, the choice of baseline cannot decide the comparison.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax._compile import cpu_tuned_jit
from swarmjax.env.baselines import greedy_policy
from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import TALENT_NAMES, TALENT_RANGE
from swarmjax.errors import SwarmjaxError
from swarmjax.scenario.generator import BankGenerator
from swarmjax.study.critical_path import critical_path_summary
from swarmjax.study.evaluate import Entrant, interval95, play


@dataclasses.dataclass(frozen=True)
class SensitivityConfig:
    """What the sensitivity map flies.

    Attributes:
        episodes: greedy episodes per talent point (episode ``i`` plays training scenario ``i mod S``).
        curve_points: points along the iso-range curve of ``range_m``.
        grid: the surface grid is ``grid x grid`` points of the decoder's square.
        range_m: the fixed design's range (the paper: 5 km).
        long_range_m: the range the curve's points are also flown with, search and cruise held.
        seed: PRNG seed of the episodes.
    """

    episodes: int = 500
    curve_points: int = 5
    grid: int = 3
    range_m: float = 5_000.0
    long_range_m: float = 15_000.0
    seed: int = 0

    def __post_init__(self):
        if self.episodes < 2 or self.curve_points < 1 or self.grid < 1:
            raise SwarmjaxError(
                f"the sensitivity map needs at least 2 episodes, 1 curve point and a 1 x 1 grid, got "
                f"{self.episodes}, {self.curve_points} and {self.grid}"
            )
        if not (0 < self.range_m < self.long_range_m and np.isfinite(self.long_range_m)):
            raise SwarmjaxError(f"need 0 < range_m < long_range_m, got {self.range_m} and {self.long_range_m}")


def iso_range_points(model, range_m: float, points: int, grid: int = 201) -> tuple[np.ndarray, np.ndarray]:
    """``points`` decodable talents ``f32[points, 3]`` (and their decoder inputs ``f32[points, 2]``)
    with a range within 0.5 % of ``range_m``, spread evenly in search speed along the curve, slow
    search first.

    Raises:
        SwarmjaxError: no decodable point has that range.
    """
    from swarmjax.design.pareto import decodable_grid

    y, talents = decodable_grid(model, grid)
    close = np.flatnonzero(np.abs(talents[:, TALENT_RANGE] - range_m) <= 0.005 * range_m)
    if close.size == 0:
        raise SwarmjaxError(
            f"no decodable point of the Pareto model has a range of {range_m:.0f} m; the decoder reaches "
            f"{talents[:, TALENT_RANGE].min():.0f} to {talents[:, TALENT_RANGE].max():.0f} m"
        )
    search = talents[close, 0]
    wanted = np.linspace(search.min(), search.max(), points)
    picked = close[[int(np.argmin(np.abs(search - w))) for w in wanted]]
    return talents[picked], y[picked]


def greedy_outcomes(
    env: SwarmEnv, bank: BankGenerator, talents, key: jax.Array, episodes: int
) -> dict[str, np.ndarray]:
    """The greedy commander flying each of the ``M`` talent points, all on the same ``episodes``
    episodes (paired), in one program: ``success bool[M, episodes]``, ``reward f32[M, episodes]`` and
    the rest of :func:`~swarmjax.study.evaluate.play`'s per-episode arrays (the critical path's too)."""
    talents = jnp.asarray(talents, jnp.float32)
    same_episodes = jnp.broadcast_to(key, (talents.shape[0],) + key.shape)

    @cpu_tuned_jit
    def run(talents, keys):  # the talents are an argument, not constants folded into the program
        entrant = Entrant(lambda _pp, k, obs: greedy_policy(k, obs), seeds=talents.shape[0], talents=talents)
        return play(env, bank, [entrant], [keys], episodes)

    (out,), _ = run(talents, same_episodes)
    out = {name: np.asarray(v) for name, v in out.items()}
    return {**out, "success": out["success"].astype(bool), "reward": out["reward"].astype(np.float64)}


def _point(talents: np.ndarray, success: np.ndarray, reward: np.ndarray) -> dict[str, Any]:
    rate = success.astype(np.float64)
    return {
        "talents": dict(zip(TALENT_NAMES, map(float, talents))),
        "success": float(rate.mean()),
        "ci95": _bernoulli_interval(rate),
        "reward": float(reward.mean()),
    }


def _bernoulli_interval(rate: np.ndarray) -> list[float]:
    """95 % Wilson interval of a success rate over independent episodes."""
    n, p, z = rate.size, float(rate.mean()), 1.959964
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [float(centre - half), float(centre + half)]


def talent_sensitivity(env: SwarmEnv, bank: BankGenerator, model, cfg: SensitivityConfig) -> dict[str, Any]:
    """The sensitivity map (module doc) as a JSON-able dict: ``range_15km_minus_5km`` with its
    ``ci95`` (paired over episodes, pooled along the curve), ``along_5km_curve`` and
    ``at_long_range`` (per point: talents, success, Wilson ``ci95``), ``surface``, and the spread
    of success along the curve; every point also carries its ``critical_path``
    (:func:`~swarmjax.study.critical_path.critical_path_summary`)."""
    from swarmjax.design.pareto import decode

    curve, _ = iso_range_points(model, cfg.range_m, cfg.curve_points)
    far = curve.copy()
    far[:, TALENT_RANGE] = cfg.long_range_m
    axis = np.linspace(0.0, 1.0, cfg.grid, dtype=np.float32)
    square = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    surface = np.asarray(jax.jit(decode)(model, square))
    points = np.concatenate([curve, far, surface])
    out = greedy_outcomes(env, bank, points, jax.random.key(cfg.seed), cfg.episodes)
    success, reward = out["success"], out["reward"]
    n = len(curve)
    gain = (success[n : 2 * n].astype(np.float64) - success[:n].astype(np.float64)).reshape(-1)
    along = [_point(*row) for row in zip(curve, success[:n], reward[:n])]
    rates = [p["success"] for p in along]
    sensitivity = {
        "range_m": cfg.range_m,
        "long_range_m": cfg.long_range_m,
        "episodes": cfg.episodes,
        "range_15km_minus_5km": float(gain.mean()),
        "ci95": interval95(list(gain)),
        "along_5km_curve": along,
        "along_5km_spread": float(max(rates) - min(rates)),
        "at_long_range": [_point(*row) for row in zip(far, success[n : 2 * n], reward[n : 2 * n])],
        "surface": [
            {**_point(*row), "y": list(map(float, y))}
            for row, y in zip(zip(surface, success[2 * n :], reward[2 * n :]), square)
        ],
    }
    flown = [p for group in ("along_5km_curve", "at_long_range", "surface") for p in sensitivity[group]]
    for m, p in enumerate(flown):  # the groups hold the points in the order they were flown
        p["critical_path"] = critical_path_summary({name: v[m] for name, v in out.items()}, env.config)
    return sensitivity


def select_fixed_design(sensitivity: dict[str, Any]) -> dict[str, Any]:
    """The paper's baseline from a sensitivity map: of the points along the fixed range's curve,
    the one the greedy commander rescues most with on the training scenarios; among equal rates,
    the one with the highest mean reward (the paper's Eq. 12: faster rescues, more robots back).
    Returns ``{"candidates": [talents...], "scores": [...], "rewards": [...], "chosen": i, "talents": {...}}``."""
    along = sensitivity["along_5km_curve"]
    scores = [p["success"] for p in along]
    rewards = [p["reward"] for p in along]
    chosen = max(range(len(along)), key=lambda i: (scores[i], rewards[i]))
    return {
        "candidates": [p["talents"] for p in along],
        "scores": scores,
        "rewards": rewards,
        "chosen": chosen,
        "talents": along[chosen]["talents"],
        "scored_on": "training scenarios, greedy commander",
    }


def plot_sensitivity(sensitivity: dict[str, Any], ax=None):
    """Greedy success along the fixed range's curve and at the long range (search and cruise held),
    with 95 % intervals; returns the Figure."""
    from swarmjax.figures import panels

    fig, ax = panels(ax, figsize=(6.4, 4.0))
    km = sensitivity["range_m"] / 1000, sensitivity["long_range_m"] / 1000
    for rows, label, marker in (
        (sensitivity["along_5km_curve"], f"{km[0]:g} km (Pareto points)", "o"),
        (sensitivity["at_long_range"], f"{km[1]:g} km, search and cruise held", "s"),
    ):
        search = [r["talents"]["search_speed"] for r in rows]
        rate = np.array([r["success"] for r in rows])
        band = np.array([r["ci95"] for r in rows]).T
        ax.errorbar(search, rate, yerr=np.abs(band - rate), marker=marker, capsize=3, label=label)
    ax.set_xlabel("search-speed talent along the curve (cruise falls as search rises)")
    ax.set_ylabel("greedy success, training scenarios")
    gain, (lo, hi) = sensitivity["range_15km_minus_5km"], sensitivity["ci95"]
    ax.set_title(f"range {km[1]:g} km minus {km[0]:g} km: {gain:+.3f} [{lo:+.3f}, {hi:+.3f}]", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def map_sensitivity(map_spec, cfg: SensitivityConfig, model_path=None) -> dict[str, Any]:
    """:func:`talent_sensitivity` on a map's training scenarios (``map_spec`` as ``--map`` names
    it) with a saved Pareto model (default: the shipped one)."""
    from swarmjax.design.pareto import DEFAULT_PATH, load_pareto
    from swarmjax.config import EnvConfig
    from swarmjax.maps import open_map
    from swarmjax.scenario.banks import scenario_bank

    city, _ = open_map(map_spec)
    config = EnvConfig()
    bank = scenario_bank(city, config, "train").generator()
    model = load_pareto(DEFAULT_PATH if model_path is None else model_path)
    return talent_sensitivity(SwarmEnv(city, config, bank), bank, model, cfg)


def write_sensitivity(folder, sensitivity: dict[str, Any]) -> dict[str, str]:
    """``sensitivity.json`` and ``fig_sensitivity.png`` in ``folder``; returns their paths."""
    from pathlib import Path

    from swarmjax.figures import save_png
    from swarmjax.io import write_json

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_json(folder / "sensitivity.json", sensitivity)
    save_png(plot_sensitivity(sensitivity), folder / "fig_sensitivity.png", dpi=120)
    return {"json": str(folder / "sensitivity.json"), "figure": str(folder / "fig_sensitivity.png")}
