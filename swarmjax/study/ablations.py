"""Ablations of the talent-infused policy, and how the trained policy transfers.

Each variant changes one thing of the full co-design model and is trained with the same preset,
budget and seeds, then tested on the map's 40-scenario test bank (deterministic actions and
talents, 95 % intervals over training seeds, test scenarios and episodes):

* ``codesign``: the full model (talent head, GCAPCN encoders, three path classes, derived
  building features);
* ``fixed_talents``: talent head off; the fixed design's talents (the Pareto point with the
  preset's ``fixed_range_m``) — what learning the talents buys;
* ``mlp_encoder``: per-node MLPs instead of GCAPCN — what the graph convolution buys;
* ``shortest_routes``: one path class (every order takes the shortest route) — what choosing
  the route buys;
* ``paper_features``: the building encoder sees only the paper's five features, not the ones
  :mod:`swarmjax.policy.features` derives — what those buy;
* ``fixed_victims``: training keeps each bank scenario's one victim instead of drawing it afresh
  among the suspects every episode (the paper's 30 fixed scenarios) — what the fresh draw buys.
* ``paper_bank``: training draws from the paper's 30 scenarios instead of the quick preset's
  1,000 of the same distribution (the first 30 are those) — what the larger bank buys (at the
  ``paper`` preset, which trains on 30, it is the ``codesign`` variant again).

Variants are data: :func:`variant` (or ``experiments/ablations.py --variant NAME:field=value,...``)
defines one more by the ``TrainConfig`` fields it changes, e.g. ``variant("low_lr", lr=5e-4)``,
and :class:`AblationConfig` runs it beside the built-in ones.

Transfer: the ``codesign`` policy, trained on one map with the training team sizes, is also tested
on scenarios with teams larger than any in training, on a procedural city and on a second real
map (``kotka``), without retraining. Every variant is a resumable stage
(:mod:`swarmjax.study.stages`), so an interrupted ablation study picks up where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np

from swarmjax.errors import SwarmjaxError
from swarmjax.io import write_json
from swarmjax.study.stages import Stage, run_stages

#: Variant name -> ``TrainConfig`` fields it changes.
VARIANTS: dict[str, dict[str, Any]] = {
    "codesign": {},
    "fixed_talents": {"mode": "fixed"},
    "mlp_encoder": {"encoder": "mlp"},
    "shortest_routes": {"path_classes": 1},
    "paper_features": {"derived_features": False},
    "fixed_victims": {"fresh_victims": False},
    "paper_bank": {"train_scenarios": 30},
}

#: Transfer test name -> what it tests the ``codesign`` policy on.
TRANSFERS = ("large_teams", "procedural_city", "kotka")

#: A variant defined as data: its name and the ``TrainConfig`` fields it changes, as pairs.
Variant = tuple[str, tuple[tuple[str, Any], ...]]


def variant(name: str, **fields: Any) -> Variant:
    """A variant of the full model that changes ``fields`` of its ``TrainConfig``, for
    :attr:`AblationConfig.custom`: ``variant("low_lr", lr=5e-4)``."""
    return name, tuple(fields.items())


def parse_variant(text: str) -> Variant:
    """``NAME:field=value,field=value`` (``--variant``) as a :data:`Variant`, each value read as
    its field's type."""
    from swarmjax.train.config import parse_overrides

    name, sep, assignments = text.partition(":")
    if not sep or not name or not assignments:
        raise SwarmjaxError(f"--variant wants NAME:FIELD=VALUE[,FIELD=VALUE...], got {text!r}")
    return name, parse_overrides(assignments.split(","), {"total_steps": "use --steps"}, flag="--variant")


@dataclasses.dataclass(frozen=True)
class AblationConfig:
    """What an ablation study runs.

    Attributes:
        preset: training preset of every variant.
        variants: which of :data:`VARIANTS` (``codesign`` is needed for the transfer tests).
        custom: further variants defined as data (:func:`variant`), run after ``variants``.
        transfers: which of :data:`TRANSFERS`.
        map_path: training map (``None``: the embedded default map, downtown Buffalo).
        seeds: training seeds per variant.
        episodes: test episodes per seed.
        steps: training decisions per seed (``None``: the preset's).
        overrides: further ``TrainConfig`` fields for every variant (e.g. a tiny network in tests).
        seed: base PRNG seed.
        devices: devices each training splits its environment batch over.
    """

    preset: str = "quick"
    variants: tuple[str, ...] = tuple(VARIANTS)
    custom: tuple[Variant, ...] = ()
    transfers: tuple[str, ...] = TRANSFERS
    map_path: str | None = None
    seeds: int = 3
    episodes: int = 250
    steps: int | None = None
    overrides: tuple[tuple[str, Any], ...] = ()
    seed: int = 0
    devices: int = 1

    def __post_init__(self) -> None:
        unknown = [v for v in self.variants if v not in VARIANTS] + [t for t in self.transfers if t not in TRANSFERS]
        if unknown:
            raise SwarmjaxError(
                f"unknown ablation(s) {', '.join(unknown)}; variants: {', '.join(VARIANTS)}; "
                f"transfers: {', '.join(TRANSFERS)}"
            )
        from swarmjax.train.config import TrainConfig

        fields = {f.name for f in dataclasses.fields(TrainConfig)}
        for name, changes in self.custom:
            if name in VARIANTS or name == "transfer" or name == "report" or self.names.count(name) > 1:
                raise SwarmjaxError(f"variant name {name!r} is taken; give the custom variant another name")
            wrong = [field for field, _ in changes if field not in fields]
            if wrong or not changes:
                raise SwarmjaxError(f"variant {name!r} must change TrainConfig fields; {wrong or 'none'} are not any")
        if self.transfers and "codesign" not in self.variants:
            raise SwarmjaxError("the transfer tests use the codesign variant; include it or pass no transfers")
        if self.seeds < 1 or self.episodes < 1:
            raise SwarmjaxError(f"need at least one seed and one episode, got {self.seeds} and {self.episodes}")

    @property
    def names(self) -> list[str]:
        """Every variant this study trains: the built-in ones, then the custom ones."""
        return [*self.variants, *(name for name, _ in self.custom)]

    def train_config(self, variant: str):
        from swarmjax.train.config import preset

        changes = dict(self.custom).get(variant)
        fields = dict(self.overrides, **(VARIANTS[variant] if changes is None else dict(changes)))
        if self.steps is not None:
            fields["total_steps"] = self.steps
        return preset(self.preset, **fields)


def _transfer_target(name: str, train_map: str | None):
    """The environment of a transfer test, its generator the test bank."""
    from swarmjax.env.make import make
    from swarmjax.env import EnvConfig, SwarmEnv
    from swarmjax.maps import open_map
    from swarmjax.maps.procedural import procedural_city
    from swarmjax.scenario.banks import SPLITS, sample_bank
    from swarmjax.scenario.generator import HARD, BankGenerator

    if name == "large_teams":
        city, _ = open_map(train_map)
        # Training draws 1-3 platoons of 2-4 robots per type; these teams fill every slot.
        ranges = dataclasses.replace(HARD, uav_platoons=(4, 4), ugv_platoons=(4, 4), robots=(5, 6))
        size, seed = SPLITS["test"]
        return SwarmEnv(city, EnvConfig(), BankGenerator(sample_bank(city, EnvConfig(), ranges, size, seed)))
    return make(procedural_city(11)[0] if name == "procedural_city" else "kotka", "test")[0]


def _train_and_test(cfg: AblationConfig, variant: str) -> Callable[[Path, dict], dict]:
    def run(folder: Path, results: dict) -> dict:
        from swarmjax.env.make import make
        from swarmjax.study.trained import evaluate_run
        from swarmjax.train.run import train_run

        resume = (folder / "checkpoints").exists() and any((folder / "checkpoints").iterdir())
        train_run(
            folder, cfg.train_config(variant), map_path=cfg.map_path, seeds=cfg.seeds, devices=cfg.devices,
            seed=cfg.seed, resume=resume,
        )
        env, _ = make(cfg.map_path, "test")
        result = evaluate_run(folder, env, env.generator, episodes=cfg.episodes, key=jax.random.PRNGKey(cfg.seed + 7))
        write_json(folder / "test.json", result)
        return {"run": str(folder), "test": result}

    return run


def _stage_transfer(cfg: AblationConfig) -> Callable[[Path, dict], dict]:
    def run(folder: Path, results: dict) -> dict:
        from swarmjax.study.trained import evaluate_run

        out = {}
        for name in cfg.transfers:
            env = _transfer_target(name, cfg.map_path)
            out[name] = evaluate_run(
                results["codesign"]["run"], env, env.generator,
                episodes=cfg.episodes, key=jax.random.PRNGKey(cfg.seed + 11),
            )
        return out

    return run


def plot_ablations(rows: dict[str, dict], *, ax=None):
    """Bar chart of test success rate per variant / transfer test with the 95 % intervals."""
    from swarmjax.figures import panels
    from swarmjax.study.report import interval_errors

    names = list(rows)
    rates = np.array([rows[n]["success_rate"] for n in names])
    fig, ax = panels(ax, figsize=(1.3 * len(names) + 2, 3.6))
    errors = interval_errors([rows[n] for n in names])
    ax.bar(range(len(names)), rates, yerr=errors, capsize=4, color="tab:blue", alpha=0.8)
    ax.set_xticks(range(len(names)), [n.replace("_", "\n") for n in names], fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("test success rate")
    ax.set_title("ablations (test bank) and transfer of the co-design policy")
    return fig


def _stage_report(cfg: AblationConfig) -> Callable[[Path, dict], dict]:
    def run(folder: Path, results: dict) -> dict:
        root = folder.parent
        rows = {v: results[v]["test"] for v in cfg.names}
        rows.update({f"transfer: {t}": results["transfer"][t] for t in cfg.transfers})
        kept = ("success_rate", "reward_mean", "survival_rate", "completion_time_s", "ci95", "talents")
        table = {name: {k: r[k] for k in kept} for name, r in rows.items()}
        write_json(root / "ablations.json", table)
        lines = [
            f"# Ablations ({cfg.preset} preset, {cfg.seeds} seeds, {cfg.episodes} test episodes per seed)",
            "",
            *([f"Every variant also sets {', '.join(f'{k}={v}' for k, v in cfg.overrides)}.", ""]
              if cfg.overrides else []),
            *[f"Variant {name} sets {', '.join(f'{k}={v}' for k, v in changes)}." for name, changes in cfg.custom],
            *([""] if cfg.custom else []),
            "| variant | success rate [95 % CI over seeds, scenarios, episodes] | reward | survival |",
            "|---|---|---|---|",
        ]
        for name, r in rows.items():
            lo, hi = r["ci95"]["success_rate"]
            ci = "" if lo is None else f" [{lo:.3f}, {hi:.3f}]"
            lines.append(
                f"| {name} | {r['success_rate']:.3f}{ci} | {r['reward_mean']:.3f} | {r['survival_rate']:.3f} |"
            )
        (root / "ablations.md").write_text("\n".join(lines) + "\n")
        from swarmjax.figures import save_png

        figure = save_png(plot_ablations(rows), root / "fig_ablations.png", dpi=120)
        return {"figure": figure, "table": "ablations.md"}

    return run


def ablation_stages(cfg: AblationConfig) -> list[Stage]:
    stages = [Stage(v, f"train and test {v}", _train_and_test(cfg, v)) for v in cfg.names]
    if cfg.transfers:
        stages.append(Stage("transfer", "test the codesign policy on unseen teams and maps", _stage_transfer(cfg)))
    stages.append(Stage("report", "ablation table and figure", _stage_report(cfg)))
    return stages


def run_ablations(out: str | Path, cfg: AblationConfig, *, log=print) -> dict:
    """Run (or resume) the ablation study in ``out``; returns ``ablations.json``'s content."""
    for name in cfg.names:
        cfg.train_config(name)  # an impossible budget fails before any training
    run_stages(out, ablation_stages(cfg), dataclasses.asdict(cfg), log=log)
    return json.loads((Path(out) / "ablations.json").read_text())
