"""A trained design landscape: a controller trained for every design of a grid, and its oracle.

The greedy sensitivity map (:mod:`swarmjax.study.sensitivity`) asks whether the body can matter
to a fixed commander. The landscape asks what a *trained* controller makes of each body: every
talent point of the sensitivity map's two sets (:func:`~swarmjax.study.sensitivity.design_points`:
a ``G x G`` lattice of the decoder's square and the points along the 5 km curve) is trained as a
fixed design with the preset's budget, ``K`` seeds each, all ``P x K`` of them as lanes of one
training run (one program, one checkpoint; lane ``p * K + k`` is point ``p`` trained from seed
``k``'s key, so seed ``k`` of a point is seed ``k`` of the co-design study's fixed-design training
of that design). Then:

1. ``select``: every point's policies on the *training* scenarios (greedy actions). These episodes
   pick the ``oracle`` (the best point) and the best 5 km point, so that the maximum over some 30
   noisy points is not also what scores them: on the test's own episodes the largest of many
   estimates is biased upward, and headroom and regret with it.
2. ``evaluate``: every point on the 40-scenario test bank with the co-design study's evaluation key
   (``PRNGKey(seed + 7)``), so seed ``k`` of every point meets the episodes that seed ``k`` of the
   study's policies meets, and differences are paired.
3. ``report``: ``landscape.json`` (per point: decoder input, talents, test success with its 95 %
   interval, reward, training-scenario success; ``oracle``, ``best_5km`` and ``headroom``, the
   oracle's test success minus the best 5 km point's, paired) and ``fig_landscape.png``.

Stages live in folders under ``DIR`` (:mod:`swarmjax.study.stages`); the training stage keeps
checkpoints as it goes, so a killed landscape resumes mid-training.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.env.types import TALENT_NAMES
from swarmjax.errors import SwarmjaxError
from swarmjax.io import check_output_dir, write_json
from swarmjax.runlock import locked
from swarmjax.scenario.missions import DEFAULT_MISSION
from swarmjax.study.stages import Stage, run_stages

#: The point sets, in lane order: the decoder lattice, then the 5 km curve.
SETS = ("surface", "along_5km_curve")
#: Offsets of the evaluation keys from the base seed: the co-design study's test key, and the
#: selection episodes' key on the training scenarios.
TEST_KEY_OFFSET, SELECTION_KEY_OFFSET = 7, 11


@dataclasses.dataclass(frozen=True)
class LandscapeConfig:
    """What a landscape trains and tests.

    Attributes:
        preset: training preset (network, PPO settings and budget of every point).
        map_path: compiled map or embedded map name (``None``: the embedded default map).
        mission: named mission (:mod:`swarmjax.scenario.missions`).
        grid: the decoder lattice is ``grid x grid`` points.
        curve_points: points along the fixed range's curve (the co-design study's candidates).
        seeds: training seeds per point.
        episodes: test episodes per seed and point (the study's: 250).
        selection_episodes: training-scenario episodes per seed and point that pick the oracle.
        range_m: the fixed design's range (the paper: 5 km).
        steps: training decisions per seed and point (``None``: the preset's).
        seed: base PRNG seed (the co-design study's, for paired comparisons).
        devices: devices each update splits its environments over.
        pareto_model: saved Pareto model whose decoder square the points lie on (``None``: the
            shipped one); a co-design study compared with the landscape should decode with it.
        overrides: further ``TrainConfig`` fields, as a co-design study's ``overrides``.
    """

    preset: str = "quick"
    map_path: str | None = None
    mission: str = DEFAULT_MISSION
    grid: int = 4
    curve_points: int = 5
    seeds: int = 2
    episodes: int = 250
    selection_episodes: int = 250
    range_m: float = 5000.0
    steps: int | None = None
    seed: int = 0
    devices: int = 1
    pareto_model: str | None = None
    overrides: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        for name in ("grid", "curve_points", "seeds", "episodes", "selection_episodes", "devices"):
            if getattr(self, name) < 1:
                raise SwarmjaxError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.grid < 2:
            raise SwarmjaxError(f"the decoder lattice needs at least 2 x 2 points (--grid 2), got {self.grid}")

    @property
    def points(self) -> int:
        return self.grid * self.grid + self.curve_points

    @property
    def lanes(self) -> int:
        return self.points * self.seeds

    def train_config(self):
        """Every point's training: the fixed-design training of a co-design study with these
        settings (:class:`~swarmjax.study.codesign.StudyConfig`), so the two run one program."""
        from swarmjax.study.codesign import StudyConfig

        study = StudyConfig(
            preset=self.preset, map_path=self.map_path, fixed_range_m=self.range_m, steps=self.steps,
            mission=self.mission, overrides=tuple(map(tuple, self.overrides)),
        )  # fmt: skip
        return study.train_config("fixed")

    def record(self) -> dict[str, Any]:
        """What ``study.json`` holds (a landscape without overrides records none)."""
        record = dataclasses.asdict(self)
        if not self.overrides:
            del record["overrides"]
        return record


def landscape_points(cfg: LandscapeConfig) -> list[dict[str, Any]]:
    """The points in lane order: ``name``, ``set``, decoder input ``y`` and ``talents`` (``f32[3]``)."""
    from swarmjax.design.pareto import DEFAULT_PATH, load_pareto
    from swarmjax.study.sensitivity import design_points

    model = load_pareto(DEFAULT_PATH if cfg.pareto_model is None else cfg.pareto_model)
    sets = design_points(model, grid=cfg.grid, curve_points=cfg.curve_points, range_m=cfg.range_m)
    points = []
    for name in SETS:
        talents, y = sets[name]
        for i, (t, yy) in enumerate(zip(talents, y)):
            label = f"grid {i // cfg.grid},{i % cfg.grid}" if name == "surface" else f"{cfg.range_m / 1000:g} km {i}"
            points.append({"name": label, "set": name, "y": np.asarray(yy, np.float32),
                           "talents": np.asarray(t, np.float32)})  # fmt: skip
    return points


def _stage_train(cfg: LandscapeConfig, folder: Path, results: dict, *, progress: bool) -> dict:
    from swarmjax.train.run import talent_space, train_run

    config = cfg.train_config()
    points = landscape_points(cfg)
    lanes = np.repeat(np.stack([p["talents"] for p in points]), cfg.seeds, axis=0)
    # The decoder rides along (as in the study) so the program is the study's fixed-design one.
    talents = {**talent_space(config, cfg.pareto_model), "fixed_talents": jnp.asarray(lanes)}
    seed_of_lane = np.tile(np.arange(cfg.seeds), cfg.points)
    train_run(
        folder, config, map_path=cfg.map_path, seeds=cfg.lanes, devices=cfg.devices, seed=cfg.seed,
        resume=(folder / "config.json").exists(), talents=talents, seed_of_lane=seed_of_lane, progress=progress,
    )  # fmt: skip
    return {
        "run": str(folder),
        "lanes": cfg.lanes,
        "decisions": cfg.lanes * config.num_updates * config.batch_size,
    }


def point_entrants(run_dir: str | Path, cfg: LandscapeConfig) -> dict[str, Any]:
    """The trained run's lanes as one :class:`~swarmjax.study.evaluate.Entrant` per point (its
    ``K`` seeds), all of one policy function, so they play as one batch."""
    from swarmjax.study.evaluate import Entrant
    from swarmjax.study.trained import run_entrant

    whole, _ = run_entrant(run_dir)
    k = cfg.seeds
    return {
        p["name"]: Entrant(
            whole.policy,
            seeds=k,
            policy_params=jax.tree.map(lambda x, i=i: x[i * k : (i + 1) * k], whole.policy_params),
            talents=whole.talents[i * k : (i + 1) * k],
        )
        for i, p in enumerate(landscape_points(cfg))
    }


def _play_points(cfg: LandscapeConfig, results: dict, folder: Path, split: str, episodes: int, offset: int) -> dict:
    from swarmjax.env import SwarmEnv
    from swarmjax.maps import open_map
    from swarmjax.scenario.missions import get_mission, mission_bank
    from swarmjax.study.evaluate import evaluate_entrants
    from swarmjax.study.intervals import write_outcomes

    city, bank = mission_bank(open_map(cfg.map_path)[0], cfg.mission, split)
    env = SwarmEnv(city, get_mission(cfg.mission).config, generator=bank.generator())
    entrants = point_entrants(results["train"]["run"], cfg)
    out = evaluate_entrants(
        env, entrants, scenarios=bank, episodes=episodes, key=jax.random.PRNGKey(cfg.seed + offset), keep_outcomes=True
    )
    write_outcomes(folder / "outcomes.npz", {name: out[name].pop("outcomes") for name in entrants})
    write_json(folder / "points.json", out)
    return {"points": str(folder / "points.json"), "outcomes": str(folder / "outcomes.npz")}


def _stage_report(cfg: LandscapeConfig, folder: Path, results: dict) -> dict:
    from swarmjax.figures import save_png

    summary = landscape_summary(cfg, results)
    root = folder.parent
    write_json(root / "landscape.json", summary)
    save_png(plot_landscape(summary), root / "fig_landscape.png", dpi=120)
    return {"landscape": str(root / "landscape.json"), "figure": str(root / "fig_landscape.png")}


def _pick(points: list[dict], among: Sequence[int]) -> int:
    """The point of ``among`` with the best training-scenario success (then reward)."""
    return max(among, key=lambda i: (points[i]["selection_success"], points[i]["selection_reward"]))


def landscape_summary(cfg: LandscapeConfig, results: dict) -> dict[str, Any]:
    """``landscape.json``'s content from the stages' results (module doc)."""
    from swarmjax.bench.common import device_info
    from swarmjax.study.evaluate import paired_difference
    from swarmjax.study.intervals import StratifiedBootstrap, read_outcomes

    tested = json.loads(Path(results["evaluate"]["points"]).read_text())
    selected = json.loads(Path(results["select"]["points"]).read_text())
    outcomes = read_outcomes(results["evaluate"]["outcomes"])
    points = []
    for p in landscape_points(cfg):
        t, s = tested[p["name"]], selected[p["name"]]
        points.append({
            "name": p["name"],
            "set": p["set"],
            "y": [float(v) for v in p["y"]],
            "talents": dict(zip(TALENT_NAMES, map(float, p["talents"]))),
            "success": t["success_rate"],
            "ci95": t["ci95"]["success_rate"],
            "reward": t["reward_mean"],
            "per_seed_success": [row["success_rate"] for row in t["per_seed"]],
            "selection_success": s["success_rate"],
            "selection_reward": s["reward_mean"],
        })  # fmt: skip
    curve = [i for i, p in enumerate(points) if p["set"] == "along_5km_curve"]
    oracle, best = _pick(points, range(len(points))), _pick(points, curve)
    a, b = outcomes[points[oracle]["name"]], outcomes[points[best]["name"]]
    bootstrap = StratifiedBootstrap(a["scenario"], a["seed"])
    headroom = paired_difference(points[oracle]["per_seed_success"], points[best]["per_seed_success"])
    headroom["ci95"] = bootstrap.difference_interval(a["success"], b["success"], bounds=(-1.0, 1.0))
    rates = np.array([p["success"] for p in points])
    return {
        "mission": cfg.mission,
        "map": cfg.map_path,
        "config": cfg.record(),
        "train_config": cfg.train_config().to_dict(),
        "points": points,
        "oracle": {"index": oracle, **points[oracle]},
        "best_5km": {"index": best, **points[best]},
        "headroom": headroom,
        # The optimistic cut the selection episodes guard against, beside it for reference.
        "headroom_in_sample": float(rates.max() - rates[curve].max()),
        "selected_on": "training scenarios, greedy actions, "
                       f"{cfg.selection_episodes} episodes per seed (key PRNGKey(seed + {SELECTION_KEY_OFFSET}))",
        "tested_on": f"test bank, {cfg.episodes} episodes per seed (key PRNGKey(seed + {TEST_KEY_OFFSET}))",
        "outcomes": results["evaluate"]["outcomes"],
        "timings_s": {k: float(results[k]["seconds"]) for k in ("train", "select", "evaluate")},
        "compile_s": {k: results[k].get("compile_seconds") for k in ("train", "select", "evaluate")},
        "device": device_info(),
    }  # fmt: skip


def read_landscape(folder: str | Path) -> dict[str, Any]:
    """A finished landscape's ``landscape.json``."""
    path = Path(folder) / "landscape.json"
    if not path.is_file():
        raise SwarmjaxError(
            f"{str(folder)!r} holds no finished landscape (no landscape.json); run `swarmjax landscape`"
        )
    return json.loads(path.read_text())


def codesign_trajectory(run_dir: str | Path, model, seed: int) -> np.ndarray:
    """Decoder inputs ``f32[U, 2]`` of a co-design run's deterministic talents after every update
    of one seed (its ``metrics.jsonl``; :func:`~swarmjax.design.pareto.encode` inverts the decoder)."""
    from swarmjax.design.pareto import encode
    from swarmjax.train.progress import read_rows

    rows = [r for r in read_rows(Path(run_dir) / "metrics.jsonl") if r["seed"] == seed]
    rows.sort(key=lambda r: r["update"])
    talents = np.asarray([[r[name] for name in TALENT_NAMES] for r in rows], np.float32).reshape(-1, 3)
    return np.asarray(encode(model, talents))


def lattice_success(summary: dict[str, Any], y) -> np.ndarray:
    """The landscape's test success at decoder inputs ``y`` ``f[..., 2]``, interpolated bilinearly
    between the lattice's points (a coarse lattice gives a coarse surface)."""
    grid = summary["config"]["grid"]
    rates = np.array([p["success"] for p in summary["points"] if p["set"] == "surface"]).reshape(grid, grid)
    u = np.clip(np.asarray(y, np.float64), 0.0, 1.0) * (grid - 1)
    i, j = (np.minimum(np.floor(u[..., k]).astype(int), grid - 2) for k in (0, 1))
    fi, fj = u[..., 0] - i, u[..., 1] - j
    return ((1 - fi) * (1 - fj) * rates[i, j] + fi * (1 - fj) * rates[i + 1, j]
            + (1 - fi) * fj * rates[i, j + 1] + fi * fj * rates[i + 1, j + 1])  # fmt: skip


def codesign_against_landscape(landscape_dir: str | Path, study_cfg, results: dict) -> dict[str, Any]:
    """A finished co-design study (its config and stage results) against a landscape of the same
    mission, map, training settings, base seed and test episodes.

    Returns (JSON): ``landscape`` (its folder, ``oracle``, ``best_5km``, ``headroom``),
    ``regret`` (oracle minus co-design test success, paired over the seeds both have, with the
    bootstrap ``ci95`` and the seeds' ``ci95_seeds``), ``codesign_minus_best_5km`` (the same
    against the landscape's best 5 km point), ``distance_to_oracle`` (the learned talents' distance
    from the oracle in decoder coordinates, per seed and for the run's chosen seed),
    ``same_decoder`` (whether both decode with one Pareto model file) and ``trajectory``, the
    chosen seed's decoder inputs over training. ``landscape_at_learned`` is the lattice's success at
    each seed's learned talents (:func:`lattice_success`): the oracle minus it is the part of the
    regret that the talents' choice explains, it minus co-design's own success the controller's part.

    Raises:
        SwarmjaxError: the landscape is of another mission, map, training or test.
    """
    from swarmjax.design.pareto import DEFAULT_PATH, encode, load_pareto
    from swarmjax.study.evaluate import paired_difference
    from swarmjax.study.intervals import StratifiedBootstrap, read_outcomes
    from swarmjax.train.run import file_sha256

    folder = Path(landscape_dir)
    land = read_landscape(folder)
    wanted = {
        "mission": study_cfg.mission,
        "map": study_cfg.map_path,
        "seed": study_cfg.seed,
        "episodes": study_cfg.episodes,
        "train_config": study_cfg.train_config("fixed").to_dict(),
    }
    found = {**{k: land["config"][k] for k in ("seed", "episodes")}, **{k: land[k] for k in ("mission", "map")},
             "train_config": land["train_config"]}  # fmt: skip
    differ = sorted(k for k in wanted if json.loads(json.dumps(wanted[k])) != found[k])
    if differ:
        raise SwarmjaxError(
            f"the landscape in {str(folder)!r} differs from the study in {', '.join(differ)}; "
            "train a landscape with the study's mission, map, preset, steps, seed and episodes"
        )
    oracle, best = land["oracle"], land["best_5km"]
    tested = read_outcomes(folder / "evaluate" / "outcomes.npz")
    codesign = read_outcomes(results["evaluate"]["outcomes"])["codesign"]
    per_seed = [row["success_rate"] for row in results["evaluate"]["codesign"]["per_seed"]]
    common = min(land["config"]["seeds"], len(per_seed))

    def common_seeds(outcomes: dict) -> dict[str, np.ndarray]:
        kept = outcomes["seed"] < common
        return {k: v[kept] for k, v in outcomes.items()}

    mine = common_seeds(codesign)
    cells = lambda o: (o["scenario"], o["seed"])  # noqa: E731

    def difference(first: tuple[dict, list], second: tuple[dict, list]) -> dict[str, Any]:
        """``first`` minus ``second`` (each: per-episode outcomes, per-seed success) over the common seeds."""
        (a, a_seeds), (b, b_seeds) = first, second
        if not all(np.array_equal(x, y) for x, y in zip(cells(a), cells(b))):
            raise SwarmjaxError(f"the landscape in {str(folder)!r} played other test episodes than the study")
        out = paired_difference(a_seeds[:common], b_seeds[:common])
        out["ci95"] = StratifiedBootstrap(*cells(a)).difference_interval(a["success"], b["success"], bounds=(-1.0, 1.0))
        return {**out, "seeds_compared": common}

    point = lambda p: (common_seeds(tested[p["name"]]), p["per_seed_success"])  # noqa: E731
    regret = difference(point(oracle), (mine, per_seed))
    over_best = difference((mine, per_seed), point(best))
    model = load_pareto(results["pareto"]["model"])
    land_model = land["config"]["pareto_model"] or DEFAULT_PATH
    learned = np.asarray([[t[name] for name in TALENT_NAMES] for t in results["train_codesign"]["per_seed"]])
    y = np.asarray(encode(model, jnp.asarray(learned, jnp.float32)))
    distance = np.linalg.norm(y - np.asarray(oracle["y"]), axis=1)
    run = Path(results["train_codesign"]["run"])
    chosen = json.loads((run / "talents.json").read_text())["seed"]
    trajectory = codesign_trajectory(run, model, chosen)
    keep = ("name", "set", "y", "talents", "success", "ci95", "selection_success")
    return {
        "landscape": {
            "folder": str(folder),
            "oracle": {k: oracle[k] for k in keep},
            "best_5km": {k: best[k] for k in keep},
            "headroom": land["headroom"],
        },
        "regret": regret,
        "codesign_minus_best_5km": over_best,
        "landscape_at_learned": {
            "per_seed": lattice_success(land, y).tolist(),
            "mean": float(lattice_success(land, y).mean()),
        },
        "distance_to_oracle": {
            "per_seed": distance.tolist(),
            "mean": float(distance.mean()),
            "chosen_seed": int(chosen),
            "chosen": float(distance[chosen]),
            "learned_y": y.tolist(),
        },
        "same_decoder": file_sha256(results["pareto"]["model"]) == file_sha256(land_model),
        "trajectory": trajectory.round(4).tolist(),
    }

def iso_range_line(model, range_m: float, grid: int = 201) -> np.ndarray:
    """Decoder inputs ``f32[N, 2]`` whose range lies within 0.5 % of ``range_m``, ordered by the
    first coordinate: the fixed range's curve drawn on the decoder square."""
    from swarmjax.design.pareto import decodable_grid

    y, talents = decodable_grid(model, grid)
    close = np.abs(talents[:, 2] - range_m) <= 0.005 * range_m
    line = y[close]
    # One point per column of the lattice: the curve is a function of y0 where the range is monotone in y1.
    columns = {}
    for row in line:
        columns.setdefault(float(row[0]), []).append(float(row[1]))
    return np.asarray([(c, float(np.mean(v))) for c, v in sorted(columns.items())], np.float32).reshape(-1, 2)


def plot_landscape(summary: dict[str, Any], trajectory: np.ndarray | None = None, ax=None):
    """Test success over the decoder square (the lattice as a heatmap), the fixed range's curve and
    its points, the oracle and the best 5 km point (both picked on training scenarios), and a
    co-design trajectory ``f32[T, 2]`` of decoder inputs if given; returns the Figure."""
    from swarmjax.design.pareto import DEFAULT_PATH, load_pareto
    from swarmjax.figures import panels

    cfg = summary["config"]
    grid = cfg["grid"]
    fig, ax = panels(ax, figsize=(6.4, 5.2))
    lattice = [p for p in summary["points"] if p["set"] == "surface"]
    rates = np.array([p["success"] for p in lattice]).reshape(grid, grid)  # [y0 index, y1 index]
    curve = [p for p in summary["points"] if p["set"] == "along_5km_curve"]
    values = np.array([p["success"] for p in summary["points"]])
    half = 0.5 / (grid - 1)
    image = ax.imshow(rates.T, origin="lower", extent=(-half, 1 + half, -half, 1 + half), cmap="viridis",
                      vmin=values.min(), vmax=max(values.max(), values.min() + 1e-3), aspect="auto")  # fmt: skip
    fig.colorbar(image, ax=ax, label="test success (trained, fixed design)")
    model = load_pareto(DEFAULT_PATH if cfg["pareto_model"] is None else cfg["pareto_model"])
    line = iso_range_line(model, cfg["range_m"])
    km = f"{cfg['range_m'] / 1000:g} km"
    if len(line):
        ax.plot(line[:, 0], line[:, 1], color="white", lw=1.5, label=f"{km} curve")
    ax.scatter([p["y"][0] for p in curve], [p["y"][1] for p in curve], c=[p["success"] for p in curve], cmap="viridis",
               vmin=image.norm.vmin, vmax=image.norm.vmax, edgecolors="white", s=70, zorder=3)  # fmt: skip
    for key, marker, label in (("oracle", "*", "oracle"), ("best_5km", "D", f"best {km} point")):
        p = summary[key]
        ax.scatter(*p["y"], marker=marker, s=220 if marker == "*" else 90, facecolors="none", edgecolors="red",
                   linewidths=2, zorder=4, label=f"{label}: {p['success']:.3f}")  # fmt: skip
    if trajectory is not None and len(trajectory):
        t = np.asarray(trajectory)
        ax.plot(t[:, 0], t[:, 1], color="orange", lw=1.2, zorder=5, label="co-design talents over training")
        ax.scatter(*t[-1], color="orange", s=40, zorder=6)
    h = summary["headroom"]
    lo, hi = h["ci95"]
    ax.set_title(f"{summary['mission']}: headroom {h['difference']:+.3f} [{lo:+.3f}, {hi:+.3f}]", fontsize=10)
    ax.set_xlabel("decoder input y0 (search-speed talent, slow to fast)")
    ax.set_ylabel("decoder input y1 (cruise speed within its band)")
    ax.set_xlim(-half, 1 + half)
    ax.set_ylim(-half, 1 + half)
    ax.legend(fontsize=7, loc="lower left", framealpha=0.8)
    return fig


def landscape_stages(cfg: LandscapeConfig, *, progress: bool) -> list[Stage]:
    per = f"{cfg.points} points x {cfg.seeds} seeds"
    return [
        Stage("train", f"training every point as a lane of one run ({per})",
              lambda f, r: _stage_train(cfg, f, r, progress=progress)),
        Stage("select", "every point on the training scenarios (picks the oracle)",
              lambda f, r: _play_points(cfg, r, f, "train", cfg.selection_episodes, SELECTION_KEY_OFFSET)),
        Stage("evaluate", "every point on the test bank",
              lambda f, r: _play_points(cfg, r, f, "test", cfg.episodes, TEST_KEY_OFFSET)),
        Stage("report", "landscape.json and its figure", functools.partial(_stage_report, cfg)),
    ]  # fmt: skip


def run_landscape(out: str | Path, cfg: LandscapeConfig, *, log=print, progress: bool = True) -> dict:
    """Run (or resume) the landscape in ``out``; returns ``landscape.json``'s content.

    Raises:
        SwarmjaxError: bad map, mission or model, impossible budget, or ``out`` holds something else.
    """
    from swarmjax.maps import open_map
    from swarmjax.scenario.missions import get_mission

    get_mission(cfg.mission)
    if cfg.map_path is not None:
        open_map(cfg.map_path)  # a bad map fails here, before any stage starts
    cfg.train_config()  # and so does an impossible training budget
    if cfg.pareto_model is not None and not Path(cfg.pareto_model).is_file():
        raise SwarmjaxError(f"Pareto model file {cfg.pareto_model} does not exist")
    landscape_points(cfg)  # and a model without a point of the fixed range
    check_output_dir(out, ("study.json", "landscape.json", "fig_landscape.png"))
    with locked(out):
        run_stages(out, landscape_stages(cfg, progress=progress), cfg.record(), log=log)
        return read_landscape(out)
