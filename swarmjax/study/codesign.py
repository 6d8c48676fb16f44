"""The co-design case study of the paper (section 5) as one resumable run.

Stages, each in its own folder under ``DIR`` (see :mod:`swarmjax.study.stages`):

1. ``pareto``: the talent Pareto front (NSGA-II on f_M, 6 x 120 x 40) and its model (step b);
2. ``sensitivity``: greedy success over talents on the training scenarios, before any training
   (:mod:`swarmjax.study.sensitivity`), and from it the fixed design: the best of several points
   along the 5 km curve of the Pareto model (the paper's "optimal Pareto value" at 5 km, 5.D),
   scored without the test bank;
3. ``train_codesign``: talent-infused PPO, talents learned inside the Pareto bounds (step c);
4. ``train_fixed``: the same PPO with the talent head off, flying the chosen fixed design, same
   budget, the same seeds (so the two are paired seed by seed) and the same compiled program;
5. ``finalize``: MDPSO morphologies for the learned and the fixed talents (step d);
6. ``evaluate``: both policies, every training seed, on the 40-scenario test bank, plus the random
   and greedy baselines; their per-episode outcomes are kept (``evaluate/outcomes.npz``) for the
   paired intervals;
7. ``report``: ``report.json``, ``report.md`` and the figures.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np

from swarmjax.env.types import TALENT_NAMES
from swarmjax.errors import SwarmjaxError
from swarmjax.io import check_output_dir, write_json
from swarmjax.runlock import locked
from swarmjax.scenario.missions import DEFAULT_MISSION
from swarmjax.study.stages import Stage, run_stages

# TrainConfig fields the study owns, with how to change them instead of through ``overrides``.
STUDY_SETS = {
    "mode": "it trains both modes",
    "fixed_range_m": "the fixed design is StudyConfig.fixed_range_m",
    "total_steps": "use --steps",
    "mission": "use --mission",
}


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What a co-design study runs.

    Attributes:
        preset: training preset (``quick`` or ``paper``), used for both policies.
        map_path: compiled map, ``None`` for the embedded default map, downtown Buffalo.
        seeds: independent training seeds per policy (vmapped); the intervals resample these, the
            test scenarios and their episodes.
        episodes: test episodes per seed and policy (the paper: 250).
        pareto_runs, pareto_pop, pareto_gens: NSGA-II protocol (the paper: 6 x 120 x 40).
        mdpso_pop, mdpso_iters: MDPSO budget (the paper: 150 x 80).
        fixed_range_m: the fixed design's range (the paper: 5 km).
        sensitivity_episodes: greedy episodes per talent point of the sensitivity stage.
        sensitivity_points: points along the fixed range's curve, the fixed design's candidates.
        steps: training decisions per seed (``None``: the preset's).
        seed: base PRNG seed.
        devices: devices each training splits its environment batch over.
        mission: the named mission every stage runs (:mod:`swarmjax.scenario.missions`).
        overrides: further ``TrainConfig`` fields for both trainings, as ``(field, value)`` pairs
            (``swarmjax codesign --set``); the study itself sets ``mode``, ``fixed_range_m`` and,
            through ``steps``, ``total_steps``.
    """

    preset: str = "quick"
    map_path: str | None = None
    seeds: int = 3
    episodes: int = 250
    pareto_runs: int = 6
    pareto_pop: int = 120
    pareto_gens: int = 40
    mdpso_pop: int = 150
    mdpso_iters: int = 80
    fixed_range_m: float = 5000.0
    sensitivity_episodes: int = 500
    sensitivity_points: int = 5
    steps: int | None = None
    seed: int = 0
    devices: int = 1
    mission: str = DEFAULT_MISSION
    overrides: tuple[tuple[str, Any], ...] = ()

    def train_config(self, mode: str):
        from swarmjax.train.config import preset

        clash = sorted(set(dict(self.overrides)) & set(STUDY_SETS))
        if clash:
            raise SwarmjaxError(f"the study sets {', '.join(clash)} itself; {STUDY_SETS[clash[0]]}")
        overrides: dict[str, Any] = {
            **dict(self.overrides), "mode": mode, "fixed_range_m": self.fixed_range_m, "mission": self.mission
        }
        if self.steps is not None:
            overrides["total_steps"] = self.steps
        return preset(self.preset, **overrides)

    def record(self) -> dict[str, Any]:
        """What ``study.json`` holds; a study without overrides, or on the default mission, records
        none, so a folder written without the field matches and stays reusable."""
        record = dataclasses.asdict(self)
        if not self.overrides:
            del record["overrides"]
        if self.mission == DEFAULT_MISSION:
            del record["mission"]
        return record


def _stage_pareto(cfg: StudyConfig, folder: Path, results: dict) -> dict:
    from swarmjax.design import pareto

    t0 = time.perf_counter()
    protocol = pareto.run_protocol(
        jax.random.PRNGKey(cfg.seed), runs=cfg.pareto_runs, pop=cfg.pareto_pop, gens=cfg.pareto_gens
    )
    compute_s = time.perf_counter() - t0
    facts = pareto.protocol_facts(
        protocol, seed=cfg.seed, runs=cfg.pareto_runs, pop=cfg.pareto_pop, gens=cfg.pareto_gens
    )
    pareto.save_pareto(folder / "pareto.npz", protocol.model, extra=facts)
    np.savetxt(folder / "front.csv", protocol.talents, delimiter=",", header=",".join(TALENT_NAMES), comments="")
    lo, hi = (np.asarray(a) for a in pareto.talent_bounds(protocol.model))
    return {
        "model": str(folder / "pareto.npz"),
        "front_points": int(len(protocol.talents)),
        "front_talents": protocol.talents.tolist(),
        "bounds": {"low": lo.tolist(), "high": hi.tolist()},
        "diagnostics": pareto.diagnostics(protocol.model, protocol.talents),
        "compute_s": compute_s,
    }


def _stage_sensitivity(cfg: StudyConfig, folder: Path, results: dict) -> dict:
    from swarmjax.study.sensitivity import SensitivityConfig, map_sensitivity, select_fixed_design, write_sensitivity

    sens_cfg = SensitivityConfig(
        episodes=cfg.sensitivity_episodes, curve_points=cfg.sensitivity_points, range_m=cfg.fixed_range_m, seed=cfg.seed
    )
    sensitivity, outcomes = map_sensitivity(cfg.map_path, sens_cfg, results["pareto"]["model"], mission=cfg.mission)
    written = write_sensitivity(folder, sensitivity, outcomes)
    return {
        **sensitivity,
        "selection": select_fixed_design(sensitivity),
        "figure": written["figure"],
        "outcomes": written["outcomes"],
    }


def _train(cfg: StudyConfig, mode: str, folder: Path, results: dict) -> dict:
    import jax.numpy as jnp

    from swarmjax.train.run import talent_space, train_run

    config = cfg.train_config(mode)
    # Both trainings get the same decoder object and the fixed design, so they share one program.
    talents = talent_space(config, results["pareto"]["model"])
    chosen = results["sensitivity"]["selection"]["talents"]
    talents["fixed_talents"] = jnp.asarray([chosen[k] for k in TALENT_NAMES], jnp.float32)
    # A killed attempt is resumed from its newest checkpoint that verifies, or started afresh.
    resume = (folder / "config.json").exists()
    learned = train_run(
        folder,
        config,
        map_path=cfg.map_path,
        seeds=cfg.seeds,
        devices=cfg.devices,
        seed=cfg.seed,
        resume=resume,
        talents=talents,
    )
    return {"run": str(folder), "talents": {k: learned[k] for k in TALENT_NAMES}, "per_seed": learned["per_seed"]}


def _stage_finalize(cfg: StudyConfig, folder: Path, results: dict) -> dict:
    from swarmjax.design.mdpso import finalize

    out = {}
    for name in ("codesign", "fixed"):
        target = [results[f"train_{name}"]["talents"][k] for k in TALENT_NAMES]
        t0 = time.perf_counter()
        found = finalize(target, key=jax.random.PRNGKey(cfg.seed), pop_size=cfg.mdpso_pop, n_iter=cfg.mdpso_iters)
        out[name] = {
            "design": {k: float(v) for k, v in found.design.items()},
            "target": dict(zip(TALENT_NAMES, map(float, found.target))),
            "achieved": dict(zip(TALENT_NAMES, map(float, found.talents))),
            "error": float(found.error),
            "reached": bool(found.reached),
            "history": [float(h) for h in found.history],
            "seconds": time.perf_counter() - t0,
        }
        write_json(folder / f"morphology_{name}.json", out[name])
    return out


def _stage_evaluate(cfg: StudyConfig, folder: Path, results: dict) -> dict:
    from swarmjax.env import SwarmEnv
    from swarmjax.env.baselines import greedy_policy, random_policy
    from swarmjax.env.render import plot_replay
    from swarmjax.figures import save_png
    from swarmjax.maps import open_map
    from swarmjax.scenario.banks import outside_ranges
    from swarmjax.scenario.missions import get_mission, mission_bank
    from swarmjax.study.evaluate import Entrant, evaluate_entrants
    from swarmjax.study.intervals import write_outcomes
    from swarmjax.study.trained import run_entrant, run_result

    city, bank = mission_bank(open_map(cfg.map_path)[0], cfg.mission, "test")
    env_config = get_mission(cfg.mission).config
    env = SwarmEnv(city, env_config, generator=bank.generator())
    runs = {name: run_entrant(results[f"train_{name}"]["run"]) for name in ("codesign", "fixed")}
    entrants = {name: entrant for name, (entrant, _) in runs.items()}
    for name, policy in (("random", random_policy), ("greedy", greedy_policy)):
        entrants[name] = Entrant(lambda _p, k, obs, f=policy: f(k, obs), seeds=cfg.seeds)
    # The replay: each trained policy's (chosen seed's) episode on the test scenario with the most
    # adversaries among those played (episode i plays scenario i).
    played = min(cfg.episodes, len(bank.descriptions))
    hardest = int(np.argmax((np.asarray(bank.scenarios.adv_type[:played]) > 0).sum(axis=-1)))
    replay = {name: (chosen["seed"], hardest) for name, (_, chosen) in runs.items()}
    # All four as one batch: one program for the policies, replays included; the simulator's
    # programs are the sensitivity stage's.
    out = evaluate_entrants(
        env, entrants, scenarios=bank, episodes=cfg.episodes, key=jax.random.PRNGKey(cfg.seed + 7), replay=replay,
        keep_outcomes=True,
    )
    write_outcomes(folder / "outcomes.npz", {name: out[name].pop("outcomes") for name in entrants})
    written = {"scenario": hardest, "description": bank.descriptions[hardest]}
    for name, (entrant, chosen) in runs.items():
        trajectory = out[name].pop("replay")
        path = folder.parent / f"fig_replay_{name}.png"
        outcome = "rescued" if trajectory.success else "failed"
        title = f"{name}: test scenario {hardest} ({outcome}, {trajectory.time_s:.0f} s)"
        save_png(plot_replay(city, trajectory, title=title), path)
        written[name] = path.name
        out[name] = run_result(out[name], entrant, chosen)
    for name in entrants:
        write_json(folder / f"{name}.json", out[name])
    out["replays"] = written
    out["outcomes"] = str(folder / "outcomes.npz")
    # Both trainings draw from the HARD ranges; these test scenarios lie outside them.
    outside = outside_ranges(bank, env_config, get_mission(cfg.mission).ranges)
    out["outside_training_ranges"] = [i for i, found in enumerate(outside) if found]
    return out


def _stage_report(cfg: StudyConfig, folder: Path, results: dict) -> dict:
    from swarmjax.study.report import write_report

    return write_report(folder.parent, cfg, results)


def codesign_stages(cfg: StudyConfig) -> list[Stage]:
    bind = lambda fn: functools.partial(fn, cfg)  # noqa: E731
    return [
        Stage("pareto", "talent Pareto front (NSGA-II on the quadcopter model) and Pareto model", bind(_stage_pareto)),
        Stage("sensitivity", "talent sensitivity (greedy, training scenarios) and the fixed design's choice",
              bind(_stage_sensitivity)),
        Stage("train_codesign", "co-design training (talent-infused PPO)", lambda f, r: _train(cfg, "codesign", f, r)),
        Stage("train_fixed", f"fixed-design training (the best {cfg.fixed_range_m / 1000:g} km Pareto point)",
              lambda f, r: _train(cfg, "fixed", f, r)),
        Stage("finalize", "morphology finalisation (MDPSO)", bind(_stage_finalize)),
        Stage("evaluate", "evaluation on the test bank", bind(_stage_evaluate)),
        Stage("report", "report and figures", bind(_stage_report)),
    ]


def run_codesign(out: str | Path, cfg: StudyConfig, *, log=print, landscape: str | Path | None = None) -> dict:
    """Run (or resume) the study in ``out``; returns ``report.json``'s content.

    ``landscape``: a finished ``swarmjax landscape`` folder of the study's mission and settings;
    the report is then written again with the study against it (``regret`` and the rest, see
    :func:`~swarmjax.study.report.write_report`), also for a study that finished earlier."""
    if cfg.seeds < 1 or cfg.episodes < 1:
        raise SwarmjaxError(f"need at least one seed and one episode, got {cfg.seeds} and {cfg.episodes}")
    from swarmjax.study.sensitivity import SensitivityConfig

    SensitivityConfig(episodes=cfg.sensitivity_episodes, curve_points=cfg.sensitivity_points, range_m=cfg.fixed_range_m)
    if cfg.map_path is not None:
        from swarmjax.maps import open_map

        open_map(cfg.map_path)  # a bad map fails here, before any stage starts
    cfg.train_config("codesign")  # and so does an impossible training budget
    if landscape is not None:
        from swarmjax.study.landscape import read_landscape

        read_landscape(landscape)  # a missing landscape fails here, before any stage starts
    check_output_dir(out, ("study.json", "report.json", "report.md"))
    with locked(out):
        results = run_stages(out, codesign_stages(cfg), cfg.record(), log=log)
        if landscape is not None:
            from swarmjax.study.report import write_report

            write_report(Path(out), cfg, results, landscape=landscape)
            log(f"against the landscape in {landscape}: report.json `regret`, fig_landscape.png")
        return json.loads((Path(out) / "report.json").read_text())
