"""A training run on disk: build everything from a config, train in chunks, checkpoint, resume.

Run directory layout::

    RUN/config.json      what the run is (training config, map and its content hash, seeds, devices, chunking)
    RUN/metrics.csv      one row per update and seed (see :mod:`swarmjax.train.progress`)
    RUN/metrics.jsonl    the same rows as JSON lines
    RUN/checkpoints/     orbax checkpoints of the whole TrainState (all seeds)
    RUN/talents.json     the learned (deterministic) talents: search_speed, cruise_speed_mps, range_m
    RUN/curves.png       training curves (paper Fig. 5)

The chunk length is fixed by the config (it is recorded), and every chunk runs the same compiled
program, so a resumed run goes through exactly the computations an uninterrupted one does.

A run is written by one process at a time (:mod:`swarmjax.runlock`), and everything it checks
(settings, devices, map, Pareto model, the output folder) is checked before its first write, so a
refused command leaves the folder as it was. Checkpoints are written between chunks; a resume
takes the newest that verifies (:class:`~swarmjax.train.checkpoint.CheckpointStore`). Training
stops with an error at the first update whose metrics are not finite.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, PartitionSpec

from swarmjax._compile import RUN_ONCE, cpu_tuned_jit
from swarmjax.devices import divisor_at_most, use_devices
from swarmjax.env import AutoResetWrapper
from swarmjax.env.types import TALENT_NAMES, Observation
from swarmjax.errors import SwarmjaxError
from swarmjax.figures import save_png
from swarmjax.io import check_output_dir, write_json
from swarmjax.runlock import locked
from swarmjax.train.checkpoint import CheckpointStore
from swarmjax.policy.talent import Decoder
from swarmjax.train.config import MODES, TrainConfig
from swarmjax.train.curves import plot_curves
from swarmjax.train.ppo import Trainer, TrainState, make_network, make_trainer
from swarmjax.train.progress import MetricsLog, ProgressBar, metric_rows, read_rows

#: The mapped device axis of data-parallel training.
DATA_AXIS = "data"

#: Most updates in one chunk: checkpoints (and ``--checkpoint-every``) fall between chunks, so a
#: long run's chunks stay short enough to be saved often.
MAX_CHUNK_UPDATES = 16

#: What a run directory holds as files and as folders (checked before the first write).
RUN_FILES = ("config.json", "metrics.csv", "metrics.jsonl", "talents.json", "curves.png")
RUN_DIRS = ("checkpoints",)


def build_env(
    map_path: str | None,
    mission: str | None = None,
    *,
    fresh_victims: bool = True,
    train_scenarios: int | None = None,
) -> AutoResetWrapper:
    """The auto-resetting training environment: the map's training scenario bank of a named
    mission (default the default mission; of ``train_scenarios`` scenarios, default the paper's
    30), by default with the victim's building drawn afresh among each scenario's suspects every
    episode (see :class:`BankGenerator` and ``TrainConfig.fresh_victims``). Kept per process: a
    sampled bank of 1,000 scenarios takes seconds to route, and a study's two trainings fly the
    same bank."""
    from swarmjax.scenario.banks import SPLITS
    from swarmjax.scenario.missions import get_mission

    # One cache key per environment, however the call spells it (the default bank is the paper's 30).
    size = SPLITS["train"][0] if train_scenarios is None else train_scenarios
    return _cached_env(map_path, get_mission(mission).name, fresh_victims, size)


@functools.lru_cache(maxsize=4)
def _cached_env(map_path: str | None, mission: str, fresh_victims: bool, train_scenarios: int) -> AutoResetWrapper:
    from swarmjax.env.make import make

    env, _ = make(map_path, "train", mission=mission, size=train_scenarios, fresh_victims=fresh_victims)
    return AutoResetWrapper(env)


def training_env(config: TrainConfig, map_path: str | None) -> AutoResetWrapper:
    """:func:`build_env` as ``config`` asks for it."""
    return build_env(
        map_path, config.mission, fresh_victims=config.fresh_victims, train_scenarios=config.train_scenarios
    )


def talent_space(config: TrainConfig, model_path: str | Path | None = None) -> dict[str, Any]:
    """``make_trainer`` keywords: a Pareto model's decoder and the fixed design's talents (its
    front point nearest ``config.fixed_range_m``), from the shipped model or a saved one."""
    from swarmjax.design import pareto

    path = Path(pareto.DEFAULT_PATH if model_path is None else model_path).absolute()
    if not path.is_file():
        raise SwarmjaxError(f"Pareto model file {path} does not exist; create one with `swarmjax pareto --out DIR`")
    model, decode = _pareto_model(str(path), path.stat().st_mtime_ns)
    talents, _ = pareto.point_with_range(model, config.fixed_range_m, nearest=True)
    return {"decode": decode, "fixed_talents": jnp.asarray(talents, jnp.float32)}


@functools.lru_cache(maxsize=4)
def _pareto_model(path: str, mtime_ns: int) -> tuple[Any, Decoder]:
    """A saved model and its decoder, one decoder object per file (and version of it): trainings
    that decode with the same model then find the same programs in :func:`compiled_for`."""
    from swarmjax.design import pareto

    del mtime_ns  # part of the cache key only
    model = pareto.load_pareto(path)
    return model, functools.partial(pareto.decode, model)


def default_chunk(num_updates: int) -> int:
    """Updates per chunk: about 50 chunks per run (a live progress bar) and at most
    :data:`MAX_CHUNK_UPDATES`, a divisor of the run so every chunk has the same length (one
    compilation)."""
    return divisor_at_most(num_updates, min(MAX_CHUNK_UPDATES, max(1, num_updates // 50)))


def check_split(config: TrainConfig, devices: int) -> None:
    """Refuse a device count that does not split each seed's environments evenly."""
    if config.num_envs % devices:
        raise SwarmjaxError(f"num_envs ({config.num_envs}) must be divisible by --devices ({devices})")


def over_seeds(fn: Callable[[TrainState], Any]) -> Callable[[TrainState], Any]:
    """``fn`` of one seed's state, applied to a state with a leading seed axis.

    Seeds are independent runs. On accelerators they are batched (``vmap``). On a CPU they run one
    after the other in the same program (``lax.map``): batching seeds turns every weight gradient
    into a small batched matmul plus layout copies, and the plain matmuls of one seed at a time run
    faster per update (``swarmjax bench train``; ``docs/training.md``). The results are the same
    runs either way.
    """
    if jax.default_backend() == "cpu":
        return lambda states: jax.lax.map(fn, states)
    return jax.vmap(fn)


class Compiled:
    """The jitted init and chunk of a multi-seed run (sharded over several devices).

    ``init(keys, designs, codesign)`` is vmapped over the seeds' keys and designs (``f32[seeds, 3]``:
    every seed may fly its own fixed design, so one program trains a population of designs as its
    lanes); ``chunk`` runs the seeds as :func:`over_seeds` says. With a decoder the mode is an
    input of the programs (``codesign``, see :mod:`swarmjax.train.ppo`), so one ``Compiled`` trains
    both; without one it trains fixed designs only (``codesign`` is ``None``). :meth:`start` fills
    these in.

    Args:
        config: training config.
        env: auto-resetting environment.
        seeds: independent runs in one program.
        devices: devices to split each seed's environment batch over.
        chunk: updates per ``chunk`` call.
        decode: the Pareto decoder (:func:`talent_space`), or ``None`` for fixed designs only.
    """

    def __init__(self, config: TrainConfig, env: Any, seeds: int, devices: int, chunk: int, decode: Decoder | None):
        available = use_devices(devices, jax.process_count())
        check_split(config, devices)
        self.seeds = seeds
        self.decodes = decode is not None
        seeded = functools.partial(jax.vmap, in_axes=(0, 0, None))
        if devices == 1:
            self.trainer = make_trainer(config, env, decode=decode)
            self.init = cpu_tuned_jit(seeded(self.trainer.init), RUN_ONCE)
            self.chunk = cpu_tuned_jit(over_seeds(lambda s: self.trainer.update_chunk(s, chunk)))
            return
        self.trainer = make_trainer(
            config, env, decode=decode, num_envs=config.num_envs // devices, axis_name=DATA_AXIS
        )
        mesh = Mesh(np.asarray(available), (DATA_AXIS,))
        replicated = PartitionSpec()
        # Environments are split over devices (axis 1, after seeds); the rest is replicated.
        envs = PartitionSpec(None, DATA_AXIS)
        spec = TrainState(**{f.name: replicated for f in dataclasses.fields(TrainState)} | {"runner": envs})
        # The simulator's tick loop mixes per-device keys with constants built inside the mapped
        # function, which shard_map's replication check rejects although the result is per device.
        shard = functools.partial(jax.shard_map, mesh=mesh, check_vma=False)
        self.init = cpu_tuned_jit(shard(seeded(self.trainer.init), in_specs=replicated, out_specs=spec), RUN_ONCE)
        chunk_fn = over_seeds(lambda s: self.trainer.update_chunk(s, chunk))
        self.chunk = cpu_tuned_jit(shard(chunk_fn, in_specs=(spec,), out_specs=(spec, replicated)))

    def keys(self, seed: int, seed_of_lane: Any = None) -> jax.Array:
        """The seeds' keys ``split(PRNGKey(seed), n)``; with ``seed_of_lane``, lane ``i`` gets seed
        ``seed_of_lane[i]``'s key (``split`` is prefix-consistent, so seed ``k`` of a population is
        seed ``k`` of a run of that design alone)."""
        if seed_of_lane is None:
            return jax.random.split(jax.random.PRNGKey(seed), self.seeds)
        index = np.asarray(seed_of_lane, np.int64)
        if index.shape != (self.seeds,) or index.min() < 0:
            raise SwarmjaxError(f"seed_of_lane must hold a seed >= 0 for each of the {self.seeds} lanes")
        return jax.random.split(jax.random.PRNGKey(seed), int(index.max()) + 1)[index]

    def _init_args(self, seed: int, codesign: bool, design: Any, seed_of_lane: Any) -> tuple:
        if codesign and not self.decodes:
            raise SwarmjaxError("co-design training needs the Pareto decoder (`decode`)")
        if not codesign and design is None:
            raise SwarmjaxError("fixed-design training needs the design's talents (`fixed_talents`)")
        design = jnp.zeros(3) if design is None else jnp.asarray(design, jnp.float32)
        if design.shape not in ((3,), (self.seeds, 3)):
            raise SwarmjaxError(
                f"fixed talents must be f32[3] or f32[{self.seeds}, 3] (one per seed), got {design.shape}"
            )
        designs = jnp.broadcast_to(design, (self.seeds, 3))
        return self.keys(seed, seed_of_lane), designs, jnp.asarray(codesign) if self.decodes else None

    def start(self, seed: int, *, codesign: bool, design: Any = None, seed_of_lane: Any = None) -> TrainState:
        """Fresh states of the seeds of base ``seed``; ``design`` (``f32[3]``, or ``f32[seeds, 3]``
        one per seed) is what fixed mode flies; ``seed_of_lane`` as in :meth:`keys`."""
        return self.init(*self._init_args(seed, codesign, design, seed_of_lane))

    def abstract_state(self, seed: int, *, codesign: bool, design: Any = None, seed_of_lane: Any = None) -> TrainState:
        return jax.eval_shape(self.init, *self._init_args(seed, codesign, design, seed_of_lane))


def compiled_for(
    config: TrainConfig, env: Any, seeds: int, devices: int, chunk: int, decode: Decoder | None
) -> Compiled:
    """The programs of a setting, shared by every run of it in this process: a resume after an
    interrupt in a notebook, repeated runs, and, with a decoder, both modes (a study's two
    trainings compile once)."""
    if decode is not None:
        config = config.replace(mode=MODES[0], fixed_range_m=TrainConfig.fixed_range_m)
    return _compiled(config, env, seeds, devices, chunk, decode)


@functools.lru_cache(maxsize=4)
def _compiled(config: TrainConfig, env: Any, seeds: int, devices: int, chunk: int, decode: Decoder | None) -> Compiled:
    return Compiled(config, env, seeds, devices, chunk, decode)


def map_record(map_path: str | None) -> dict[str, str | None]:
    """How a run's metadata names its map: ``{"map": name}`` for an embedded one (``None``: the
    default), ``{"map": absolute path, "map_sha256": content hash}`` for a file, so that a later
    evaluation finds it and notices when the file has changed."""
    from swarmjax.maps import EMBEDDED

    if map_path is None or map_path in EMBEDDED:
        return {"map": map_path}
    path = Path(map_path).absolute()
    return {"map": str(path), "map_sha256": file_sha256(path)}


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _bundle_digest(spec: str | None) -> str:
    """The content hash of the map file that a ``--map`` value (or a recorded map) names."""
    from importlib.resources import files

    from swarmjax.maps import DEFAULT_MAP, EMBEDDED

    if spec is None or spec in EMBEDDED:
        return file_sha256(files("swarmjax.maps") / "data" / EMBEDDED[spec or DEFAULT_MAP])
    return file_sha256(spec)


def evaluation_map(run_dir: str | Path, requested: str | None, transfer: bool) -> tuple[str | None, bool]:
    """The map to test a run on, and whether that is a transfer to another map than its own.

    Without ``requested`` it is the map the run recorded (a file must still hold what it held);
    a ``requested`` map with other content is refused unless ``transfer`` asks for it, as a run
    tested on a city it never saw scores what it would there, not what it learned.
    """
    from swarmjax.maps import DEFAULT_MAP, open_map

    recorded = read_meta(run_dir)
    trained, digest = recorded.get("map"), recorded.get("map_sha256")
    name = trained or DEFAULT_MAP
    if requested is None:
        if transfer:
            raise SwarmjaxError("--transfer needs --map: the map to test the run on instead of its own")
        if digest is not None and not (Path(trained).is_file() and file_sha256(trained) == digest):
            raise SwarmjaxError(
                f"{str(run_dir)!r} was trained on {trained}, which is missing or has changed since (its content "
                "hash differs); pass --map MAP --transfer to test the run on another map"
            )
        return trained, False
    open_map(requested)  # a bad map is refused as such, before it is compared
    if _bundle_digest(requested) == (digest or _bundle_digest(trained)):
        return requested, False
    if not transfer:
        raise SwarmjaxError(
            f"{str(run_dir)!r} was trained on {name}, not {requested}; add --transfer to test it on another map"
        )
    return requested, True


def _run_meta(config: TrainConfig, map_path: str | None, seeds: int, devices: int, seed: int, chunk: int) -> dict:
    return {
        "train": config.to_dict(),
        **map_record(map_path),
        "seeds": seeds,
        "devices": devices,
        "seed": seed,
        "chunk_updates": chunk,
    }


def run_mission(run_dir: str | Path, requested: str | None) -> str:
    """The mission a run was trained on (its ``config.json``); another ``requested`` one is refused,
    as a run tested on other physics or other scenarios scores what it would there, not what it learned."""
    from swarmjax.scenario.missions import get_mission

    trained = get_mission(read_meta(run_dir)["train"].get("mission")).name
    if requested is not None and get_mission(requested).name != trained:
        raise SwarmjaxError(f"{str(run_dir)!r} was trained on mission {trained}, not {requested}")
    return trained


def read_meta(run_dir: str | Path) -> dict:
    """The run's ``config.json``."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise SwarmjaxError(f"{str(run_dir)!r} is not a training run (no config.json); train with `swarmjax train`")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise SwarmjaxError(f"{str(path)!r} is not valid JSON: {err}") from None


def best_seed(rows: list[dict], seeds: int) -> int:
    """The seed with the highest mean return over the last tenth of its updates."""
    scores = []
    for s in range(seeds):
        returns = [r["return"] for r in sorted((r for r in rows if r["seed"] == s), key=lambda r: r["update"])]
        tail = returns[-max(1, len(returns) // 10) :]
        scores.append(float(np.mean(tail)) if tail else -np.inf)
    return int(np.argmax(scores))


def train_run(
    run_dir: str | Path,
    config: TrainConfig,
    *,
    map_path: str | None = None,
    seeds: int = 1,
    devices: int = 1,
    seed: int = 0,
    resume: bool = False,
    checkpoint_every_s: float = 60.0,
    chunk: int | None = None,
    progress: bool = True,
    env: Any = None,
    talents: dict[str, Any] | None = None,
    pareto_model: str | Path | None = None,
    seed_of_lane: Any = None,
) -> dict:
    """Train (or resume) a run in ``run_dir``; returns the ``talents.json`` content.

    Args:
        run_dir: the run directory (created).
        config: training config (on resume it must equal the recorded one).
        map_path: compiled map (default: the embedded map).
        seeds: independent seeds, trained in one program.
        devices: devices to shard the environment batch over.
        seed: base PRNG seed.
        resume: continue from the newest checkpoint.
        checkpoint_every_s: seconds between checkpoints (one is always written at the end).
        chunk: updates per compiled chunk (default :func:`default_chunk`).
        progress: show a tqdm bar.
        env: the environment (default :func:`build_env` of ``map_path``).
        talents: ``make_trainer`` keywords (default :func:`talent_space`): ``decode`` to train
            the talents (and to share one program between modes), ``fixed_talents`` for the
            fixed design (``f32[3]``, or ``f32[seeds, 3]``: a population, one design per lane).
        pareto_model: with ``talents`` left out, the Pareto model file (``swarmjax pareto``) whose
            decoder and fixed design the run uses (default: the shipped model); recorded, so a
            resume must name the same file.
        seed_of_lane: with a population, the training seed of each lane (lane ``i`` starts from
            the key seed ``seed_of_lane[i]`` has in a run of its own; default: lane ``i`` is seed
            ``i``); recorded.
    """
    run = Path(run_dir)
    chunk = default_chunk(config.num_updates) if chunk is None else chunk
    if config.num_updates % chunk:
        raise SwarmjaxError(f"the chunk length ({chunk}) must divide the number of updates ({config.num_updates})")
    if talents is not None and pareto_model is not None:
        raise SwarmjaxError("train_run takes talents or a pareto_model, not both")
    if not (math.isfinite(checkpoint_every_s) and checkpoint_every_s >= 0):
        raise SwarmjaxError(f"--checkpoint-every must be a finite number of seconds >= 0, got {checkpoint_every_s}")
    check_split(config, devices)
    meta = _run_meta(config, map_path, seeds, devices, seed, chunk)
    if pareto_model is not None:  # runs on the shipped model record none, as they did before
        meta["pareto_model"] = str(Path(pareto_model).absolute())
    if seed_of_lane is not None:
        meta["seed_of_lane"] = [int(k) for k in seed_of_lane]
    talents = talent_space(config, pareto_model) if talents is None else talents
    env = training_env(config, map_path) if env is None else env  # a bad map fails here
    check_output_dir(run, RUN_FILES, RUN_DIRS)
    # In a run of several processes every process trains and checkpoints its share, and process 0
    # alone writes the run's files and holds the lock (the run directory is shared, as orbax needs).
    primary = jax.process_index() == 0
    with locked(run) if primary else contextlib.nullcontext():
        _check_run_dir(run, meta, resume)
        if primary:
            write_json(run / "config.json", meta)
        compiled = compiled_for(config, env, seeds, devices, chunk, talents.get("decode"))
        start = {"codesign": config.codesign, "design": talents.get("fixed_talents"), "seed_of_lane": seed_of_lane}
        store = CheckpointStore(run / "checkpoints")
        bar = None
        try:
            state, done = _starting_state(run, store, compiled, seed, start, resume, primary)
            log = MetricsLog(run, keep_up_to=done) if primary else None
            bar = ProgressBar(config.num_updates, done, codesign=config.codesign, disable=not (progress and primary))
            last_save = time.monotonic()
            while done < config.num_updates:
                state, metrics = compiled.chunk(state)
                rows = metric_rows(jax.device_get(metrics), done, config.batch_size)
                _refuse_non_finite(rows, store.latest_step())
                done += chunk
                if log is not None:
                    log.append(rows)
                bar.update(rows)
                if time.monotonic() - last_save >= checkpoint_every_s or done >= config.num_updates:
                    store.save(done, state)
                    last_save = time.monotonic()
        finally:
            if bar is not None:
                bar.close()
            store.close()
        return _finish(run, compiled.trainer, state, seeds, config)


def _check_run_dir(run: Path, meta: dict, resume: bool) -> None:
    """A resume continues a run of the same settings; a fresh start needs a folder without one."""
    if resume:
        recorded = read_meta(run)
        if recorded != meta:
            changed = sorted(k for k in {*meta, *recorded} if recorded.get(k) != meta.get(k))
            raise SwarmjaxError(
                f"{str(run)!r} was started with other settings ({', '.join(changed)}); resume with the same ones"
            )
        return
    existing = CheckpointStore(run / "checkpoints", writable=False)
    steps = existing.steps()
    existing.close()
    if steps:
        raise SwarmjaxError(f"{str(run)!r} already holds a run; pass --resume to continue it or choose another --out")


def _note(primary: bool, text: str) -> None:
    if primary:
        sys.stderr.write(f"note: {text}\n")


def _starting_state(
    run: Path, store: CheckpointStore, compiled: Compiled, seed: int, start: dict, resume: bool, primary: bool
) -> tuple[TrainState, int]:
    """The state to train on from, and its update count: a fresh one, or on resume the newest
    checkpoint that verifies; with none complete yet a resume starts afresh (nothing was lost)."""
    if not resume:
        return compiled.start(seed, **start), 0
    like = compiled.abstract_state(seed, **start)

    def read(step: int) -> TrainState:
        state = store.restore(like, step)
        counts = np.asarray(state.update.addressable_shards[0].data)
        if not np.all(counts == step):
            raise ValueError(f"it holds update {counts.ravel()[0]}, not {step}")
        return state

    state, done, skipped = store.restore_newest(read)
    for text in skipped:
        _note(primary, f"skipped {text}")
    if done is not None:
        _note(primary, f"resuming {run} from checkpoint {done}")
        return state, done
    if skipped:
        raise SwarmjaxError(
            f"none of the checkpoints of {str(run)!r} restores ({'; '.join(skipped)}); "
            "start the run anew with another --out"
        )
    _note(primary, f"{run} has no complete checkpoint yet; starting it from the beginning (nothing was lost)")
    return compiled.start(seed, **start), 0


def _refuse_non_finite(rows: list[dict], saved: int | None) -> None:
    """Stop a run whose losses, talents or returns are no longer finite numbers (a divergence)."""
    for row in rows:
        bad = sorted(k for k, v in row.items() if isinstance(v, float) and not math.isfinite(v))
        if bad:
            kept = f"checkpoint {saved} is kept" if saved else "no checkpoint was written"
            raise SwarmjaxError(
                f"training diverged at update {row['update']} (seed {row['seed']}): {', '.join(bad)} not finite; "
                f"lower lr or talent_lr with --set ({kept}; metrics.jsonl ends before this update)"
            )


def _finish(run: Path, trainer: Trainer, state: TrainState, seeds: int, config: TrainConfig) -> dict:
    per_seed = np.asarray(jax.vmap(trainer.talents_of)(state))  # every process: the state spans them all
    if jax.process_index() != 0:
        multihost_utils.sync_global_devices("talents.json written")
        return json.loads((run / "talents.json").read_text())
    rows = read_rows(run / "metrics.jsonl")
    chosen = best_seed(rows, seeds)
    result = {name: float(per_seed[chosen, i]) for i, name in enumerate(TALENT_NAMES)}
    result.update(
        mode=config.mode,
        seed=chosen,
        per_seed=[{name: float(t[i]) for i, name in enumerate(TALENT_NAMES)} for t in per_seed],
    )
    write_json(run / "talents.json", result)
    title = f"{config.mode}: {config.num_updates * config.batch_size:,} steps per seed"
    save_png(plot_curves(rows, title=title), run / "curves.png", dpi=110)
    if jax.process_count() > 1:
        multihost_utils.sync_global_devices("talents.json written")
    return result


Policy = Callable[[jax.Array, Observation], jnp.ndarray]


def load_run(run_dir: str | Path):
    """``(network, params stacked over seeds, talents f32[S, 3], talents.json)`` of a finished run."""
    run = Path(run_dir)
    config = TrainConfig.from_dict(read_meta(run)["train"])
    talents_path = run / "talents.json"
    if not talents_path.is_file():
        raise SwarmjaxError(f"{str(run)!r} has no talents.json; the run has not finished (resume it with --resume)")
    chosen = json.loads(talents_path.read_text())
    talents = np.asarray([[s[name] for name in TALENT_NAMES] for s in chosen["per_seed"]], np.float32)
    if not np.isfinite(talents).all():
        raise SwarmjaxError(f"{str(talents_path)!r} holds non-finite talents; the training run diverged")
    store = CheckpointStore(run / "checkpoints", writable=False)
    try:
        params = store.restore_params()
    finally:
        store.close()
    return make_network(config), params, talents, chosen


def greedy_action(network, params, obs: Observation) -> jnp.ndarray:
    """The most likely valid action (the network masks invalid ones to ``-inf``); batch axes carry through."""
    logits = network.apply(params, obs, jnp.zeros(obs.action_mask.shape[:-1], bool))[0]
    return jnp.argmax(logits, axis=-1).astype(jnp.int32)


def load_policy(run_dir: str | Path, seed: int | None = None) -> tuple[Policy, np.ndarray]:
    """The trained policy of a run for testing (paper §2.C, testing phase).

    Args:
        run_dir: a finished (or checkpointed) run.
        seed: which seed's policy (default: the one ``talents.json`` names, else 0).

    Returns:
        ``(policy_fn, talents)``: a jitted ``policy_fn(key, obs) -> i32[...]`` taking the most
        likely valid action (``key`` is unused: the policy is deterministic; any leading batch axes
        of ``obs`` carry through), and the deterministic talents ``f32[3]``.
    """
    network, all_params, talents, chosen = load_run(run_dir)
    seed = chosen["seed"] if seed is None else seed
    params = jax.tree.map(lambda x: jnp.asarray(x[seed]), all_params)

    @jax.jit
    def policy_fn(key: jax.Array, obs: Observation) -> jnp.ndarray:
        del key
        return greedy_action(network, params, obs)

    return policy_fn, talents[seed]
