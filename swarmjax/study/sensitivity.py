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

Every 95 % interval is the stratified bootstrap over the training scenarios and their episodes
(:mod:`swarmjax.study.intervals`), one set of resamples for all points, so differences between
points stay paired; the spread along the curve (best minus worst point) is resampled as a whole.

If range gains nothing here with a commander that uses it, co-design has no range to learn; if the
5 km points all score alike, the choice of baseline cannot decide the comparison.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax._compile import device_array
from swarmjax.env.baselines import greedy_policy
from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import TALENT_NAMES, TALENT_RANGE
from swarmjax.errors import SwarmjaxError
from swarmjax.scenario.generator import BankGenerator
from swarmjax.study.critical_path import critical_path_summary
from swarmjax.study.evaluate import Entrant, play_in_blocks
from swarmjax.study.intervals import StratifiedBootstrap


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


def design_points(model, *, grid: int, curve_points: int, range_m: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The talent points ``(talents f32[P, 3], y f32[P, 2])`` of the design space that the
    sensitivity map flies greedily and the trained landscape (:mod:`swarmjax.study.landscape`)
    trains: ``along_5km_curve`` (:func:`iso_range_points` of ``range_m``) and ``surface`` (a
    ``grid x grid`` lattice of the decoder's square, corners included, decoded onto the Pareto
    surface; :func:`~swarmjax.design.pareto.decodable_grid`)."""
    from swarmjax.design.pareto import decodable_grid

    square, surface = decodable_grid(model, grid)
    return {"along_5km_curve": iso_range_points(model, range_m, curve_points), "surface": (surface, square)}


def greedy_outcomes(
    env: SwarmEnv, bank: BankGenerator, talents, key: jax.Array, episodes: int
) -> dict[str, np.ndarray]:
    """The greedy commander flying each of the ``M`` talent points, all on the same ``episodes``
    episodes (paired), as one batch: ``success bool[M, episodes]``, ``reward f32[M, episodes]`` and
    the rest of :func:`~swarmjax.study.evaluate.play`'s per-episode arrays (the critical path's too)."""
    talents = device_array(talents, np.float32)
    same_episodes = jnp.broadcast_to(key, (talents.shape[0],) + key.shape)

    entrant = Entrant(lambda _pp, k, obs: greedy_policy(k, obs), seeds=talents.shape[0], talents=talents)
    (out,), _ = play_in_blocks(env, bank, [entrant], [same_episodes], episodes)
    out = {name: np.asarray(v) for name, v in out.items()}
    return {**out, "success": out["success"].astype(bool), "reward": out["reward"].astype(np.float64)}


def _point(talents: np.ndarray, success: np.ndarray, reward: np.ndarray, bootstrap: StratifiedBootstrap) -> dict:
    return {
        "talents": dict(zip(TALENT_NAMES, map(float, talents))),
        "success": float(success.mean()),
        "ci95": bootstrap.interval(success, bounds=(0.0, 1.0)),
        "reward": float(reward.mean()),
    }


def talent_sensitivity(
    env: SwarmEnv, bank: BankGenerator, model, cfg: SensitivityConfig
) -> tuple[dict[str, Any], dict[str, dict[str, np.ndarray]]]:
    """The sensitivity map (module doc): ``(summary, outcomes)``.

    ``summary`` (JSON): ``range_15km_minus_5km`` with its ``ci95`` (paired over episodes, pooled
    along the curve), ``along_5km_curve`` and ``at_long_range`` (per point: talents, success with its
    ``ci95``, reward), ``surface``, and ``along_5km_spread``, the largest minus the smallest success
    along the curve, with ``along_5km_spread_ci95``.

    ``outcomes``, per set of points (``along_5km_curve``, ``at_long_range``, ``surface``, ``P``
    points each): ``talents f32[P, 3]``, ``success bool[P, E]``, ``reward f64[P, E]``, and the
    ``scenario`` and ``seed`` of each episode ``i64[E]`` (one key for all: seed 0); the surface's
    decoder inputs ``y f32[P, 2]`` too. The summary's intervals come from these alone. Every point
    of the summary also carries its ``critical_path``, and ``critical_path_5km`` pools the 5 km
    curve's points (:func:`~swarmjax.study.critical_path.critical_path_summary`).
    """
    points = design_points(model, grid=cfg.grid, curve_points=cfg.curve_points, range_m=cfg.range_m)
    (curve, _), (surface, square) = points["along_5km_curve"], points["surface"]
    far = curve.copy()
    far[:, TALENT_RANGE] = cfg.long_range_m
    sets = {"along_5km_curve": curve, "at_long_range": far, "surface": surface}
    out = greedy_outcomes(env, bank, np.concatenate(list(sets.values())), jax.random.key(cfg.seed), cfg.episodes)
    cuts = np.cumsum([len(talents) for talents in sets.values()])[:-1]
    success, reward = np.split(out["success"], cuts), np.split(out["reward"], cuts)
    scenario = np.arange(cfg.episodes) % bank.num_scenarios
    outcomes = {
        name: {"talents": talents, "success": success[i], "reward": reward[i], "scenario": scenario,
               "seed": np.zeros_like(scenario)}
        for i, (name, talents) in enumerate(sets.items())
    }  # fmt: skip
    outcomes["surface"]["y"] = square
    bootstrap = StratifiedBootstrap(scenario)
    points = {
        name: [_point(*row, bootstrap) for row in zip(o["talents"], o["success"], o["reward"])]
        for name, o in outcomes.items()
    }
    near, distant = outcomes["along_5km_curve"]["success"], outcomes["at_long_range"]["success"]
    rates = near.mean(axis=1)
    summary = {
        "range_m": cfg.range_m,
        "long_range_m": cfg.long_range_m,
        "episodes": cfg.episodes,
        "range_15km_minus_5km": float(distant.mean() - near.mean()),
        "ci95": bootstrap.difference_interval(distant, near, bounds=(-1.0, 1.0)),
        "along_5km_curve": points["along_5km_curve"],
        "along_5km_spread": float(rates.max() - rates.min()),
        "along_5km_spread_ci95": bootstrap.spread_interval(near, bounds=(0.0, 1.0)),
        "at_long_range": points["at_long_range"],
        "surface": [{**point, "y": list(map(float, y))} for point, y in zip(points["surface"], square)],
    }
    flown = [p for group in sets for p in summary[group]]
    for m, p in enumerate(flown):  # the groups hold the points in the order they were flown
        p["critical_path"] = critical_path_summary({name: v[m] for name, v in out.items()}, env.config)
    summary["critical_path_5km"] = critical_path_summary({name: v[: len(curve)] for name, v in out.items()}, env.config)
    return summary, outcomes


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
    with 95 % intervals over the training scenarios and their episodes; returns the Figure."""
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
    spread, (s_lo, s_hi) = sensitivity["along_5km_spread"], sensitivity["along_5km_spread_ci95"]
    ax.set_title(
        f"range {km[1]:g} km minus {km[0]:g} km: {gain:+.3f} [{lo:+.3f}, {hi:+.3f}]\n"
        f"spread along the {km[0]:g} km curve: {spread:.3f} [{s_lo:.3f}, {s_hi:.3f}]",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def map_sensitivity(
    map_spec, cfg: SensitivityConfig, model_path=None, mission=None
) -> tuple[dict[str, Any], dict]:
    """:func:`talent_sensitivity` (``(summary, outcomes)``) on a map's training scenarios
    (``map_spec`` as ``--map`` names it) of a named mission (default the default mission) with a
    saved Pareto model (default: the shipped one)."""
    from swarmjax.design.pareto import DEFAULT_PATH, load_pareto
    from swarmjax.maps import open_map
    from swarmjax.scenario.missions import get_mission, mission_bank

    chosen = get_mission(mission)
    city, bank = mission_bank(open_map(map_spec)[0], chosen, "train")
    bank = bank.generator()
    model = load_pareto(DEFAULT_PATH if model_path is None else model_path)
    summary, outcomes = talent_sensitivity(SwarmEnv(city, chosen.config, bank), bank, model, cfg)
    return {"mission": chosen.name, **summary}, outcomes


def write_sensitivity(folder, sensitivity: dict[str, Any], outcomes: dict[str, dict]) -> dict[str, str]:
    """``sensitivity.json``, its per-episode ``outcomes.npz`` and ``fig_sensitivity.png`` in
    ``folder``, each written whole; returns their paths."""
    from pathlib import Path

    from swarmjax.figures import save_png
    from swarmjax.io import write_json
    from swarmjax.study.intervals import write_outcomes

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_outcomes(folder / "outcomes.npz", outcomes)
    write_json(folder / "sensitivity.json", sensitivity)
    save_png(plot_sensitivity(sensitivity), folder / "fig_sensitivity.png", dpi=120)
    return {
        "json": str(folder / "sensitivity.json"),
        "outcomes": str(folder / "outcomes.npz"),
        "figure": str(folder / "fig_sensitivity.png"),
    }
