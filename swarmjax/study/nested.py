"""Nested co-optimisation, run for real: the baseline the paper could only estimate (section 5.E).

An outer optimiser searches the morphology space X_M directly. Every design it proposes is
mapped to its talents by f_M (:mod:`swarmjax.design.quadcopter`), a fixed-talent PPO policy is
trained for it from scratch, and the design's fitness is that policy's mission performance on the
30-scenario training bank. The paper estimated this at 2333 h (pop 120 x 40 generations x 20,000
episodes per design, all 120 trainings in parallel on a hypothetical 240-thread machine); here all
designs of a generation train as lanes of one ``vmap`` in one compiled program (each lane its own
talents, network parameters and environments), on the jitted simulator. With several devices
the lanes are split over them (``shard_map`` over a ``lanes`` mesh axis): the designs are
independent, so the shards never communicate.

Stages, each in its own folder under ``DIR`` (see :mod:`swarmjax.study.stages`):

1. ``search``: the outer loop (NSGA-II on (success rate, reward), or a single-objective GA on
   reward), resumable per generation, with a history of every generation;
2. ``final``: the best design of the last population trained again with fresh seeds (all lanes
   of the same program), written as an ordinary training run (``swarmjax evaluate DIR/final``);
3. ``evaluate``: that policy, every seed, on the 40-scenario test bank (95 % CI over seeds, scenarios and episodes);
4. ``throughput``: PPO updates of 1, 2, 4, ... designs in one ``vmap``, timed after compilation;
5. ``compare`` (with ``compare=True``): two co-design studies (``run_codesign``), one with the
   nested search's compute and one with the co-design preset's own budget.

``report.json``, ``report.md`` and the figures (:mod:`swarmjax.study.nested_report`) are rewritten
from the stage summaries on every run (cheap), so a ``compare`` added to a finished study shows up
in its report.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec, SingleDeviceSharding

from swarmjax.design import nsga2, quadcopter
from swarmjax.devices import divisor_at_most, use_devices
from swarmjax.env.types import TALENT_NAMES, EnvParams
from swarmjax.errors import SwarmjaxError
from swarmjax.io import atomic_path, write_json
from swarmjax.runlock import locked
from swarmjax.study.evaluate import rollout, summarize
from swarmjax.study.nested_report import write_report
from swarmjax.study.stages import Stage, run_stages
from swarmjax.train.config import TrainConfig, preset
from swarmjax.train.ppo import Trainer, TrainState, make_trainer
from swarmjax.train.run import best_seed, default_chunk, greedy_action, training_env

OPTIMIZERS = ("nsga2", "ga")
#: Objective values of a design that was not trained (infeasible): the worst a trained design can
#: score (success 0, reward -1), finite so that Deb's rules still order infeasible designs by violation.
_UNTRAINED = {"nsga2": (0.0, 1.0), "ga": (1.0,)}
#: Names of the constraint columns: f_M's three, and one for talents the simulator cannot fly.
CONSTRAINTS = (*quadcopter.CONSTRAINTS, "talents_flyable")


@dataclasses.dataclass(frozen=True)
class NestedConfig:
    """What a nested study runs (see :data:`NESTED_PRESETS` and :func:`nested_preset`).

    Attributes:
        preset: training preset whose network and PPO settings each design's training uses.
        map_path: compiled map file or embedded map name, ``None`` for the embedded default map, downtown Buffalo.
        optimizer: ``"nsga2"`` (objectives: training-bank success rate and reward) or ``"ga"``
            (NSGA-II's operators on one objective, the reward: an elitist (mu + lambda) GA).
        population: designs per generation ``P``, trained together as ``P`` lanes of one ``vmap``.
        generations: generations ``G``, the initial population counting as the first.
        steps: training decisions per design (rounded down to whole PPO updates).
        num_envs, num_steps: each design's environments and rollout length per update.
        fitness_episodes: greedy training-bank episodes that score each trained design.
        seeds: fresh training seeds of the best design in ``final`` (``None``: ``population``,
            which reuses the search's compiled program).
        episodes: test episodes per seed of the best design.
        throughput: population sizes timed in one ``vmap`` by the ``throughput`` stage.
        compare_seeds: training seeds of each co-design study of ``compare``.
        seed: base PRNG seed.
        devices: devices the lanes are split over (a population that it does not divide runs on
            one device); the co-design studies of ``compare`` split their environments over as
            many of them as divide their batch.
    """

    preset: str = "quick"
    map_path: str | None = None
    optimizer: str = "nsga2"
    population: int = 8
    generations: int = 3
    steps: int = 8_192
    num_envs: int = 32
    num_steps: int = 32
    fitness_episodes: int = 60
    seeds: int | None = None
    episodes: int = 250
    throughput: tuple[int, ...] = (1, 2, 4, 8)
    compare_seeds: int = 3
    seed: int = 0
    devices: int = 1

    def __post_init__(self) -> None:
        if self.optimizer not in OPTIMIZERS:
            raise SwarmjaxError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")
        if self.population < 2:
            raise SwarmjaxError(f"population must be at least 2 (NSGA-II recombines pairs), got {self.population}")
        for name in ("generations", "fitness_episodes", "episodes", "compare_seeds", "devices"):
            if getattr(self, name) < 1:
                raise SwarmjaxError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.seeds is not None and self.seeds < 1:
            raise SwarmjaxError(f"seeds must be at least 1, got {self.seeds}")
        if not self.throughput or min(self.throughput) < 1:
            raise SwarmjaxError(f"throughput population sizes must be positive, got {list(self.throughput)}")
        self.train_config()  # an impossible training budget fails here

    @property
    def final_seeds(self) -> int:
        return self.population if self.seeds is None else self.seeds

    def train_config(self) -> TrainConfig:
        """Each design's PPO: the preset's network and optimiser, fixed talents, this budget."""
        return preset(
            self.preset, mode="fixed", num_envs=self.num_envs, num_steps=self.num_steps, total_steps=self.steps
        )

    def replace(self, **changes: Any) -> "NestedConfig":
        return dataclasses.replace(self, **changes)


#: ``quick``: a few minutes on a 2-core CPU (8 designs x 3 generations, 8 PPO updates of 32 x 32
#: decisions per design); ``paper``: the paper's protocol (120 x 40, about 20,000 episodes of ~55
#: decisions per design, 20 environments per design as in the paper), the paper's network.
NESTED_PRESETS = {
    "quick": NestedConfig(),
    "paper": NestedConfig(
        preset="paper", population=120, generations=40, steps=1_100_800, num_envs=20, num_steps=64,
        throughput=(1, 8, 32, 120),
    ),
}  # fmt: skip


def nested_preset(name: str, **overrides: Any) -> NestedConfig:
    """A preset by name with some fields replaced (``None`` values keep the preset's)."""
    if name not in NESTED_PRESETS:
        raise SwarmjaxError(f"unknown preset {name!r}; choose one of {', '.join(NESTED_PRESETS)}")
    return NESTED_PRESETS[name].replace(**{k: v for k, v in overrides.items() if v is not None})


# --------------------------------------------------------------------------------------------------
# Training and scoring a population in one program
# --------------------------------------------------------------------------------------------------


#: The mesh axis that a population's lanes are split over.
LANE_AXIS = "lanes"


class PopulationPrograms:
    """The compiled programs that train and score ``P`` designs as ``P`` lanes of one ``vmap``.

    Each program is compiled ahead of time on its first call for a lane count, so compilation is
    timed apart from running (``compile_s``) and every later call of that shape runs at once.
    With ``devices > 1``, a lane count that the devices divide is split over them, each device
    running the ``vmap`` of its own lanes; other lane counts run on the first device.

    Args:
        config: each design's :class:`TrainConfig` (``fixed`` mode).
        env: the auto-resetting training environment (:func:`swarmjax.train.run.training_env`); its
            generator is the training bank, which also scores the designs.
        fitness_episodes: greedy episodes per design on that bank.
        devices: devices to split the lanes over.
    """

    def __init__(self, config: TrainConfig, env: Any, fitness_episodes: int, devices: int = 1):
        self.config = config
        self.env = env
        self.devices = devices
        self.trainer: Trainer = make_trainer(config, env)
        self.chunk = default_chunk(config.num_updates)
        self.compile_s: dict[str, float] = {}
        self._exe: dict[tuple[str, int], Any] = {}
        self._mesh = Mesh(np.asarray(use_devices(devices)), (LANE_AXIS,))
        network, bank = self.trainer.network, env.generator

        def score_one(params: Any, talents: jnp.ndarray, key: jax.Array) -> dict:
            policy = lambda _k, obs: greedy_action(network, params, obs)  # noqa: E731
            return rollout(env.env, policy, bank, key, fitness_episodes, lambda _k: EnvParams(talents=talents))

        self._lanes: dict[str, Callable] = {"init": jax.vmap(self.trainer.init), "score": jax.vmap(score_one)}

    def lane_devices(self, lanes: int) -> int:
        """Devices that ``lanes`` lanes run on."""
        return self.devices if lanes % self.devices == 0 else 1

    def timed(self, call: Callable[[], Any]) -> tuple[Any, float]:
        """``call()``'s result (ready) and its wall time less any compilation it triggered."""
        compiled = sum(self.compile_s.values())
        t0 = time.perf_counter()
        out = jax.block_until_ready(call())
        return out, time.perf_counter() - t0 - (sum(self.compile_s.values()) - compiled)

    def _run(self, name: str, *args: Any) -> Any:
        lanes = jax.tree.leaves(args)[0].shape[0]
        split = self.lane_devices(lanes) > 1
        lane = PartitionSpec(LANE_AXIS)
        # A compiled program takes its arguments only as it was compiled for them, and lanes cut
        # from a larger population (the throughput stage) arrive laid out for that one.
        where = NamedSharding(self._mesh, lane) if split else SingleDeviceSharding(self._mesh.devices.flat[0])
        args = jax.device_put(args, where)
        if (name, lanes) not in self._exe:
            fn = self._lanes[name]
            if split:
                # Every argument and result is stacked over lanes; the simulator's tick loop mixes
                # per-device keys with constants made inside the mapped function, which the
                # replication check rejects although each result is per device (as in training).
                fn = jax.shard_map(fn, mesh=self._mesh, in_specs=lane, out_specs=lane, check_vma=False)
            t0 = time.perf_counter()
            self._exe[name, lanes] = jax.jit(fn).lower(*args).compile()
            self.compile_s[f"{name}@{lanes}"] = time.perf_counter() - t0
        return self._exe[name, lanes](*args)

    def init(self, keys: jax.Array, talents: jnp.ndarray) -> TrainState:
        """Fresh lanes: ``keys u32[P, 2]``, ``talents f32[P, 3]`` -> a :class:`TrainState` stacked over ``P``."""
        return self._run("init", keys, talents)

    def advance(self, state: TrainState, updates: int | None = None) -> tuple[TrainState, dict]:
        """``updates`` PPO updates (default ``chunk``) of every lane; metrics ``[P, updates, ...]``."""
        n = self.chunk if updates is None else updates
        name = f"advance{n}"
        self._lanes.setdefault(name, jax.vmap(lambda s: self.trainer.update_chunk(s, n)))
        return self._run(name, state)

    def score(self, params: Any, talents: jnp.ndarray, keys: jax.Array) -> dict:
        """Greedy training-bank episodes of every lane: per-episode arrays ``[P, fitness_episodes]``."""
        return self._run("score", params, talents, keys)


@functools.lru_cache(maxsize=4)
def population_programs(
    config: TrainConfig, map_path: str | None, fitness_episodes: int, devices: int = 1
) -> PopulationPrograms:
    """The programs of a setting, kept per process: the search, the final training and the
    throughput stage (and tests) share one set of compilations."""
    return PopulationPrograms(config, training_env(config, map_path), fitness_episodes, devices)


class PopulationResult(NamedTuple):
    """One population trained and scored (``P`` designs).

    Attributes:
        designs: ``f32[P, D]`` the designs (discrete variables on their catalogues).
        talents: ``f32[P, 3]`` their talents by f_M.
        constraints: ``f32[P, C]`` constraint values (:data:`CONSTRAINTS`; feasible where all <= 0).
        feasible: ``bool[P]``; infeasible lanes are trained on placeholder talents and ignored.
        fitness: per lane the training-bank metrics (``success_rate``, ``reward_mean``, ...),
            ``None`` for infeasible lanes.
        state: the lanes' final :class:`TrainState`.
        metrics: training metrics ``[P, U, ...]``.
        seconds: ``init``, ``train`` and ``score`` wall time (compilation excluded).
    """

    designs: np.ndarray
    talents: np.ndarray
    constraints: np.ndarray
    feasible: np.ndarray
    fitness: list[dict | None]
    state: TrainState
    metrics: dict
    seconds: dict


def design_constraints(designs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Talents ``f32[P, 3]`` and constraints ``f32[P, C]`` of designs ``f32[P, D]``.

    The last column is 1 where f_M's talents are not something the simulator can fly (not finite,
    or no cruise speed or range): such a design is infeasible like one that breaks a constraint.
    """
    talents = np.asarray(quadcopter.batch_talents(jnp.asarray(designs, jnp.float32)))
    g = np.asarray(quadcopter.batch_constraints(jnp.asarray(designs, jnp.float32)))
    flyable = np.all(np.isfinite(talents), axis=1) & (talents[:, 1] > 0) & (talents[:, 2] > 0)
    return talents, np.concatenate([g, np.where(flyable, 0.0, 1.0)[:, None]], axis=1).astype(np.float32)


def evaluate_population(
    programs: PopulationPrograms,
    designs: np.ndarray,
    key: jax.Array,
    *,
    on_update: Callable[[int, dict], None] | None = None,
) -> PopulationResult:
    """Train a fixed-talent policy for every design, all lanes at once, and score each greedily.

    Args:
        programs: :class:`PopulationPrograms`.
        designs: ``f32[P, D]`` morphologies.
        key: PRNG key; lane ``i`` trains with ``split(key, P)[i]`` (split again into training
            and scoring keys), so a lane's result does not depend on the other lanes.
        on_update: called after each chunk with (updates done, the chunk's metrics ``[P, c, ...]``).

    Returns:
        :class:`PopulationResult`. Infeasible designs keep their lane (the program's shape is
        fixed) but fly the simulator's mid-range talents, so nothing non-finite enters the
        computation, and get no fitness: Deb's feasibility rules rank them by violation.
    """
    designs = np.asarray(designs, np.float32)
    talents, g = design_constraints(designs)
    feasible = np.all(g <= 0, axis=1)
    placeholder = np.asarray(programs.env.default_params().talents, np.float32)
    flown = jnp.asarray(np.where(feasible[:, None], talents, placeholder))
    lane_keys = jax.vmap(jax.random.split)(jax.random.split(key, designs.shape[0]))
    k_train, k_score = lane_keys[:, 0], lane_keys[:, 1]

    state, init_s = programs.timed(lambda: programs.init(k_train, flown))
    seconds = {"init": init_s, "train": 0.0}
    chunks, done = [], 0
    while done < programs.config.num_updates:
        (state, metrics), train_s = programs.timed(lambda s=state: programs.advance(s))
        seconds["train"] += train_s
        metrics = jax.device_get(metrics)
        chunks.append(metrics)
        done += programs.chunk
        if on_update is not None:
            on_update(done, metrics)
    episodes, seconds["score"] = programs.timed(lambda: programs.score(state.params, flown, k_score))
    episodes = jax.device_get(episodes)
    metrics = {k: np.concatenate([c[k] for c in chunks], axis=1) for k in chunks[0]}
    fitness = [
        summarize({k: v[i] for k, v in episodes.items()}) if feasible[i] else None for i in range(designs.shape[0])
    ]
    return PopulationResult(designs, talents, g, feasible, fitness, state, metrics, seconds)


def objectives(optimizer: str, result: PopulationResult) -> np.ndarray:
    """Minimised objectives ``f32[P, M]``: ``(-success, -reward)`` (NSGA-II) or ``(-reward,)`` (GA)."""
    rows = []
    for fit in result.fitness:
        if fit is None:
            rows.append(_UNTRAINED[optimizer])
        elif optimizer == "nsga2":
            rows.append((-fit["success_rate"], -fit["reward_mean"]))
        else:
            rows.append((-fit["reward_mean"],))
    return np.asarray(rows, np.float32)


def initial_designs(key: jax.Array, n: int) -> np.ndarray:
    """``n`` designs for the first generation, ``f32[n, D]``: uniform in the bounds (discrete
    variables uniform over their catalogues), feasible ones first.

    About half of uniform designs break a constraint; each evaluation is a whole training run, so
    spending the first generation on designs known to be infeasible (a cheap f_M call) is waste.
    """
    candidates = np.asarray(quadcopter.sample(key, 16 * n))
    _, g = design_constraints(candidates)
    order = np.argsort(~np.all(g <= 0, axis=1), kind="stable")
    return candidates[order[:n]]


def best_index(f: np.ndarray, feasible: np.ndarray) -> int:
    """The feasible design with the lexicographically smallest objectives (success first for
    NSGA-II, so the pick lies on its first front).

    Raises:
        SwarmjaxError: no design is feasible.
    """
    if not feasible.any():
        raise SwarmjaxError("no feasible design in the final population; raise --population or --generations")
    candidates = np.flatnonzero(feasible)
    order = np.lexsort(tuple(f[candidates, m] for m in reversed(range(f.shape[1]))))
    return int(candidates[order[0]])


# --------------------------------------------------------------------------------------------------
# The study's stages
# --------------------------------------------------------------------------------------------------


def _programs(cfg: NestedConfig) -> PopulationPrograms:
    return population_programs(cfg.train_config(), cfg.map_path, cfg.fitness_episodes, cfg.devices)


def _bar(total: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="upd", dynamic_ncols=True, disable=not enabled, leave=False)


def _progress_hook(bar) -> Callable[[int, dict], None]:
    def hook(done: int, metrics: dict) -> None:
        latest = {k: float(np.mean(metrics[k][:, -1])) for k in ("return", "success")}
        bar.set_postfix({"return": f"{latest['return']:+.3f}", "success": f"{latest['success']:.2f}"}, refresh=False)
        bar.update(done - bar.n)

    return hook


def _generation_record(g: int, result: PopulationResult, compile_s: float) -> dict:
    fit = result.fitness
    return {
        "generation": g + 1,
        "designs": result.designs.tolist(),
        "talents": result.talents.tolist(),
        "constraints": result.constraints.tolist(),
        "feasible": result.feasible.tolist(),
        **{m: [None if f is None else f[m] for f in fit] for m in ("success_rate", "reward_mean", "survival_rate")},
        # Training curves per lane: the mean return and success of each update's finished episodes.
        "train_return": np.asarray(result.metrics["return"]).round(4).tolist(),
        "train_success": np.asarray(result.metrics["success"]).round(4).tolist(),
        "training_episodes": np.asarray(result.metrics["episodes"]).sum(axis=1).tolist(),
        "seconds": dict(result.seconds, compile=compile_s),
    }


def _save_state(path: Path, state: nsga2.State) -> None:
    with atomic_path(path) as tmp:
        np.savez(tmp, **{f.name: np.asarray(getattr(state, f.name)) for f in dataclasses.fields(state)})


def _load_state(path: Path) -> nsga2.State:
    with np.load(path) as z:
        return nsga2.State(**{f.name: jnp.asarray(z[f.name]) for f in dataclasses.fields(nsga2.State)})


def _stage_search(cfg: NestedConfig, folder: Path, results: dict, *, log, progress: bool) -> dict:
    programs = _programs(cfg)
    bounds = nsga2.default_params(quadcopter.LOWER, quadcopter.UPPER)
    root_key = jax.random.PRNGKey(cfg.seed)
    state_path, history_path = folder / "state.npz", folder / "history.json"
    history: list[dict] = []
    state, start = None, 0
    if state_path.exists() and history_path.exists():
        # A search killed between generations goes on from the last finished one.
        state = _load_state(state_path)
        start = int(state.generation)
        history = json.loads(history_path.read_text())[:start]
        log(f"  resuming the search after generation {start}")
    ask, tell, init = jax.jit(nsga2.ask), jax.jit(nsga2.tell), jax.jit(nsga2.init)
    for g in range(start, cfg.generations):
        k_ask, k_lanes = jax.random.split(jax.random.fold_in(root_key, g))
        if g == 0:
            x = initial_designs(k_ask, cfg.population)
        else:
            x = np.asarray(quadcopter.snap(ask(k_ask, state, bounds)))
        compiled_before = sum(programs.compile_s.values())
        bar = _bar(programs.config.num_updates, f"generation {g + 1}/{cfg.generations}", progress)
        try:
            result = evaluate_population(programs, x, k_lanes, on_update=_progress_hook(bar))
        finally:
            bar.close()
        f, gcon = jnp.asarray(objectives(cfg.optimizer, result)), jnp.asarray(result.constraints)
        state = init(jnp.asarray(x), f, gcon, bounds) if g == 0 else tell(jnp.asarray(x), f, gcon, state, bounds)
        history.append(_generation_record(g, result, sum(programs.compile_s.values()) - compiled_before))
        write_json(history_path, history)
        _save_state(state_path, state)
        trained = [h for h in result.fitness if h is not None]
        best = max((h["success_rate"] for h in trained), default=float("nan"))
        log(
            f"  generation {g + 1}/{cfg.generations}: {len(trained)}/{cfg.population} feasible, "
            f"best success {best:.2f}, mean reward {np.mean([h['reward_mean'] for h in trained]):+.3f} "
            f"({sum(result.seconds.values()):.0f} s)"
        )

    x, f = np.asarray(state.x), np.asarray(state.f)
    feasible = np.asarray(state.violation) <= 0
    pick = best_index(f, feasible)
    talents, _ = design_constraints(x[pick : pick + 1])
    # The pick's training-bank metrics, from the generation that evaluated it.
    found = next(
        (h, i) for h in reversed(history) for i, d in enumerate(h["designs"]) if np.allclose(d, x[pick], atol=1e-6)
    )
    fitness = {m: found[0][m][found[1]] for m in ("success_rate", "reward_mean", "survival_rate")}
    seconds = [h["seconds"] for h in history]
    batch = programs.config.batch_size
    episodes = sum(sum(e for e, ok in zip(h["training_episodes"], h["feasible"]) if ok) for h in history)
    trained_lanes = sum(sum(h["feasible"]) for h in history)
    return {
        "best": {
            "design": quadcopter.to_dict(x[pick]),
            "vector": x[pick].tolist(),
            "talents": dict(zip(TALENT_NAMES, map(float, talents[0]))),
            "fitness": fitness,
            "generation": found[0]["generation"],
        },
        "final_population": {"designs": x.tolist(), "objectives": f.tolist(), "feasible": feasible.tolist()},
        "designs_evaluated": cfg.population * cfg.generations,
        "designs_trained": int(trained_lanes),
        "env_steps": cfg.population * cfg.generations * programs.config.num_updates * batch,
        "decisions_per_episode": trained_lanes * programs.config.num_updates * batch / episodes if episodes else None,
        "seconds_by_part": {k: float(sum(s[k] for s in seconds)) for k in ("init", "train", "score", "compile")},
        "generation_seconds": [float(s["init"] + s["train"] + s["score"]) for s in seconds],
        "history": str(history_path),
    }


def _write_run(folder: Path, cfg: NestedConfig, result: PopulationResult, seed: int, seeds: int) -> None:
    """The final training as an ordinary run directory (``swarmjax evaluate`` reads it)."""
    from swarmjax.train.checkpoint import CheckpointStore
    from swarmjax.figures import save_png
    from swarmjax.train.curves import plot_curves
    from swarmjax.train.progress import MetricsLog, metric_rows
    from swarmjax.train.run import map_record

    config = cfg.train_config()
    meta = {
        "train": config.to_dict(),
        **map_record(cfg.map_path),
        "seeds": seeds,
        "devices": 1,
        "seed": seed,
        "chunk_updates": default_chunk(config.num_updates),
    }
    write_json(folder / "config.json", meta)
    rows = metric_rows({k: v[:seeds] for k, v in result.metrics.items()}, 0, config.batch_size)
    MetricsLog(folder).append(rows)
    store = CheckpointStore(folder / "checkpoints")
    try:
        store.save(config.num_updates, jax.tree.map(lambda a: a[:seeds], result.state))
    finally:
        store.close()
    named = lambda t: dict(zip(TALENT_NAMES, map(float, t)))  # noqa: E731
    per_seed = [named(t) for t in result.talents[:seeds]]
    chosen = {**per_seed[0], "mode": "fixed", "seed": best_seed(rows, seeds), "per_seed": per_seed}
    write_json(folder / "talents.json", chosen)
    title = f"best nested design: {config.num_updates * config.batch_size:,} steps per seed"
    save_png(plot_curves(rows, title=title), folder / "curves.png", dpi=110)


def _stage_final(cfg: NestedConfig, folder: Path, results: dict, *, log, progress: bool) -> dict:
    best = results["search"]["best"]
    lanes = max(cfg.final_seeds, cfg.population)
    # Every lane trains the best design with its own seed; with seeds <= population the search's
    # compiled program is reused and only the first `seeds` lanes are kept.
    designs = np.broadcast_to(np.asarray(best["vector"], np.float32), (lanes, len(best["vector"])))
    programs = _programs(cfg)
    bar = _bar(programs.config.num_updates, "best design, fresh seeds", progress)
    try:
        key = jax.random.PRNGKey(cfg.seed + 1000)
        result = evaluate_population(programs, designs, key, on_update=_progress_hook(bar))
    finally:
        bar.close()
    seeds = cfg.final_seeds
    _write_run(folder, cfg, result, cfg.seed + 1000, seeds)
    fit = result.fitness[:seeds]
    log(f"  retrained {seeds} seeds: training-bank success {np.mean([f['success_rate'] for f in fit]):.2f}")
    return {
        "run": str(folder),
        "seeds": seeds,
        "env_steps": lanes * programs.config.num_updates * programs.config.batch_size,
        "train_bank": {m: [f[m] for f in fit] for m in ("success_rate", "reward_mean", "survival_rate")},
        "seconds_by_part": result.seconds,
    }


def _stage_evaluate(cfg: NestedConfig, folder: Path, results: dict) -> dict:
    from swarmjax.env.make import make
    from swarmjax.study.trained import evaluate_run

    env, _ = make(cfg.map_path, "test")
    # The same evaluation key as the co-design study's, so both face the same victims.
    key = jax.random.PRNGKey(cfg.seed + 7)
    out = evaluate_run(results["final"]["run"], env, env.generator, episodes=cfg.episodes, key=key)
    write_json(folder / "nested.json", out)
    return {"nested": out}


def measure_throughput(programs: PopulationPrograms, sizes, *, rounds: int = 3, log=print) -> list[dict]:
    """PPO updates of ``p`` designs in one ``vmap``, for each ``p`` in ``sizes``.

    The lanes start from a ``max(sizes)``-lane ``init`` (lane ``i`` of a larger population is the
    same computation), so only the update program is compiled per size. After one compiling call
    per size, ``rounds`` rounds time one update of every size in turn and the fastest of each size
    counts: on a machine shared with other work, interleaving keeps a change of load from
    favouring the sizes timed first.

    Returns:
        One row per size: ``population``, ``update_s`` (one update of all lanes), ``steps_per_s``
        (decisions per second over all lanes), ``design_steps_per_s`` (per design), ``compile_s``.
    """
    sizes = sorted(set(int(p) for p in sizes))
    top = max(sizes)
    talents, _ = design_constraints(initial_designs(jax.random.PRNGKey(0), top))
    base = jax.block_until_ready(programs.init(jax.random.split(jax.random.PRNGKey(1), top), jnp.asarray(talents)))
    states, compile_s, best = {}, {}, {}
    for p in sizes:
        before = sum(programs.compile_s.values())
        states[p], _ = jax.block_until_ready(programs.advance(jax.tree.map(lambda a: a[:p], base), 1))
        compile_s[p] = sum(programs.compile_s.values()) - before
    for _ in range(rounds):
        for p in sizes:
            (states[p], _), seconds = programs.timed(lambda s=states[p]: programs.advance(s, 1))
            best[p] = min(best.get(p, math.inf), seconds)
    batch = programs.config.batch_size
    rows = []
    for p in sizes:
        rows.append({
            "population": p,
            "update_s": best[p],
            "steps_per_s": p * batch / best[p],
            "design_steps_per_s": batch / best[p],
            "compile_s": compile_s[p],
            "devices": programs.lane_devices(p),
        })  # fmt: skip
        log(f"  {p:4d} designs in one vmap on {programs.lane_devices(p)} device(s): {p * batch / best[p]:8.0f} "
            f"decisions/s ({best[p]:.2f} s per update)")
    return rows


def _stage_throughput(cfg: NestedConfig, folder: Path, results: dict, *, log) -> dict:
    programs = _programs(cfg)
    rows = measure_throughput(programs, cfg.throughput, log=log)
    search = results["search"]
    # Initialising and scoring a design cost what they cost in the search (per lane).
    parts = search["seconds_by_part"]
    per_lane_other = (parts["init"] + parts["score"]) / search["designs_evaluated"]
    updates = programs.config.num_updates
    for row in rows:
        per_design = updates * row["update_s"] / row["population"] + per_lane_other
        row["design_s"] = per_design
        row["designs_per_hour"] = 3600.0 / per_design
    write_json(folder / "throughput.json", rows)
    steps = updates * programs.config.batch_size
    return {"rows": rows, "steps_per_design": steps, "other_s_per_design": per_lane_other}


def _stage_compare(cfg: NestedConfig, folder: Path, results: dict, *, log) -> dict:
    from swarmjax.study.codesign import StudyConfig, run_codesign

    search_steps = results["search"]["env_steps"]
    out = {}
    for name, steps in (("equal", max(1, search_steps // cfg.compare_seeds)), ("natural", None)):
        study = StudyConfig(preset=cfg.preset, map_path=cfg.map_path, seeds=cfg.compare_seeds, episodes=cfg.episodes,
                            steps=steps, seed=cfg.seed)  # fmt: skip
        train = study.train_config("codesign")
        if steps is not None and steps < train.batch_size:
            study = dataclasses.replace(study, steps=train.batch_size)
            train = study.train_config("codesign")
        study = dataclasses.replace(study, devices=divisor_at_most(train.num_envs, cfg.devices))
        log(f"  co-design, {name} budget: {train.num_updates * train.batch_size:,} decisions per seed")
        report = run_codesign(folder / name, study, log=lambda line, n=name: log(f"    [{n}] {line}"))
        out[name] = {
            "codesign": report["codesign"],
            "fixed": report["fixed"],
            "talents": report["talents"],
            "morphology": report["morphology"],
            "env_steps_codesign": cfg.compare_seeds * train.num_updates * train.batch_size,
            "steps_per_seed": train.num_updates * train.batch_size,
            "timings_s": report["timings_s"],
            "report": str(folder / name / "report.md"),
        }
    return out


def nested_stages(cfg: NestedConfig, *, compare: bool, log, progress: bool) -> list[Stage]:
    stages = [
        Stage("search", f"nested search ({cfg.optimizer}, {cfg.population} designs x {cfg.generations} generations)",
              lambda f, r: _stage_search(cfg, f, r, log=log, progress=progress)),
        Stage("final", f"best design trained again ({cfg.final_seeds} seeds)",
              lambda f, r: _stage_final(cfg, f, r, log=log, progress=progress)),
        Stage("evaluate", "best design's policy on the test bank", lambda f, r: _stage_evaluate(cfg, f, r)),
        Stage("throughput", f"throughput of {', '.join(map(str, cfg.throughput))} designs per vmap",
              lambda f, r: _stage_throughput(cfg, f, r, log=log)),
    ]  # fmt: skip
    if compare:
        stages.append(Stage("compare", "co-design at equal compute and at its own budget",
                            lambda f, r: _stage_compare(cfg, f, r, log=log)))  # fmt: skip
    return stages


def run_nested(out: str | Path, cfg: NestedConfig, *, compare: bool = False, log=print, progress: bool = True) -> dict:
    """Run (or resume) the nested study in ``out``; returns ``report.json``'s content.

    Raises:
        SwarmjaxError: bad map, impossible configuration, or ``out`` holds another study.
    """
    if cfg.map_path is not None:
        from swarmjax.maps import open_map

        open_map(cfg.map_path)  # a bad map fails here, before any stage starts
    t0 = time.perf_counter()
    stages = nested_stages(cfg, compare=compare, log=log, progress=progress)
    config = dataclasses.asdict(cfg)
    with locked(out):
        results = run_stages(out, stages, config, log=log)
        write_report(Path(out), config, cfg.train_config().to_dict(), results, wall_s=time.perf_counter() - t0)
        log(f"report: {Path(out) / 'report.md'}")
        return json.loads((Path(out) / "report.json").read_text())
