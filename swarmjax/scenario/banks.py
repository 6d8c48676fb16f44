"""Scenario banks: building missions by hand, checking them, and the train/test bank files.

A bank file (``.npz``) holds the stacked :data:`~swarmjax.scenario.types.SPEC_FIELDS` of ``S``
scenarios, one-line descriptions and the fingerprint of the map it was built for; routes are
recomputed (Floyd-Warshall, eight scenarios at a time) when it is loaded. The package ships
``banks/train.npz`` (30 scenarios, one depot) and ``banks/test.npz`` (40 handcrafted, harder ones)
for the default map (downtown Buffalo), written by ``scripts/build_banks.py``. For any other map,
:func:`scenario_bank` draws banks of the same sizes deterministically from fixed seeds.

Both banks come from the :data:`~swarmjax.scenario.generator.HARD` ranges (disjoint seeds); the
test scenarios are then edited into hard themes. Training on the gentler default ranges taught
nothing: a random policy already rescued the victim in 92 % of them whatever the talents, so
neither the tactics nor the talents had a learning signal (``docs/training.md``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import zipfile
from importlib.resources import files
from pathlib import Path

import jax
import numpy as np

from swarmjax._compile import cpu_tuned_jit, device_array
from swarmjax.config import EnvConfig
from swarmjax.errors import SwarmjaxError
from swarmjax.io import atomic_path
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.generator import (
    HARD,
    BankGenerator,
    ScenarioRanges,
    attach_routes,
    sample_scenario,
    shortest_next_hops,
)
from swarmjax.scenario.routes import AGGRESSIVE, CAUTIOUS
from swarmjax.scenario.types import ADV_BOMB, ADV_DYNAMIC, ADV_NAMES, ADV_NONE, ADV_SMOKE, SPEC_FIELDS, Scenario

#: Version of the bank file layout.
BANK_FORMAT_VERSION = 1
#: Bank sizes per split, and the first seed of the deterministic banks for maps without files.
SPLITS = {"train": (30, 1_000), "test": (40, 2_000)}
#: Largest training bank: its seeds stop short of the test bank's first seed.
MAX_TRAIN_SCENARIOS = SPLITS["test"][1] - SPLITS["train"][1]

#: Scenarios routed per call of the route program. Routing a whole bank as one batch streams every
#: scenario's distance matrices through memory on each of the N relaxations; eight at a time stay
#: in cache. A fixed block also makes the program's shapes independent of the bank's size, so a
#: study's banks (30 training, 40 test, 1,000 drawn) share one compiled program.
ROUTE_BLOCK = 8
_attach_block = jax.jit(lambda city, block: jax.vmap(lambda s: attach_routes(city, s))(block))


def _attach_all(city: CityMap, scenarios: Scenario) -> Scenario:
    """Routes attached to every scenario of a stacked bank, :data:`ROUTE_BLOCK` at a time (the last
    block padded with copies of the last scenario, which are dropped)."""
    host = jax.tree.map(np.asarray, scenarios)
    size = host.goal.shape[0]
    padded = jax.tree.map(lambda x: np.concatenate([x, np.repeat(x[-1:], -size % ROUTE_BLOCK, axis=0)]), host)
    blocks = [
        jax.tree.map(np.asarray, _attach_block(city, jax.tree.map(lambda x: x[i : i + ROUTE_BLOCK], padded)))
        for i in range(0, size, ROUTE_BLOCK)
    ]
    return jax.tree.map(lambda *parts: device_array(np.concatenate(parts)[:size]), *blocks)


# The sampler runs once per bank, so its compilation is what costs: it is compiled for that. The
# keys are made from the seeds inside it, where they cost no program of their own.
_draw_all = cpu_tuned_jit(
    jax.vmap(lambda seed, *args: sample_scenario(jax.random.key(seed), *args), in_axes=(0, None, None, None, None)),
    static_argnums=(2, 3),
)

_DTYPES = {
    "depot": np.int32,
    "bld": np.int32,
    "bld_mask": np.bool_,
    "goal": np.int32,
    "adv_type": np.int32,
    "adv_radius": np.float32,
    "patrol": np.float32,
    "adv_speed": np.float32,
    "robots": np.int32,
    "t_max": np.float32,
}


@dataclasses.dataclass(frozen=True)
class ScenarioBank:
    """A stacked set of scenarios with routes, ready for :class:`BankGenerator`.

    Attributes:
        scenarios: :class:`Scenario` with a leading axis ``S``.
        descriptions: one line per scenario saying what it is (for the test bank: what makes it hard).
        split: ``"train"``, ``"test"`` or a free name.
        source: where it came from (a file path or the seeds it was drawn from).
    """

    scenarios: Scenario
    descriptions: tuple[str, ...]
    split: str
    source: str

    def __len__(self) -> int:
        return len(self.descriptions)

    def generator(self) -> BankGenerator:
        return BankGenerator(self.scenarios)


def map_fingerprint(city: CityMap) -> str:
    """A short hash of the map's geometry; a bank file only loads on the map it was built for."""
    h = hashlib.sha1()
    for field in ("node_xy", "edge_len", "bld_xy", "bld_entrance", "depot"):
        h.update(np.ascontiguousarray(np.asarray(getattr(city, field))).tobytes())
    return h.hexdigest()[:16]


def _spec_arrays(scenarios: Scenario) -> dict[str, np.ndarray]:
    return {k: np.asarray(getattr(scenarios, k)).astype(_DTYPES[k]) for k in SPEC_FIELDS}


def validate_arrays(arrays: dict[str, np.ndarray], city: CityMap, config: EnvConfig, source: str) -> None:
    """Check stacked scenario arrays against the map and config; raise :class:`SwarmjaxError` if bad."""
    s = arrays["goal"].shape[0] if arrays["goal"].ndim else 0
    b, a, k, p = config.n_bld, config.n_adv, config.patrol_len, config.n_platoons
    shapes = {
        "depot": (s,),
        "bld": (s, b),
        "bld_mask": (s, b),
        "goal": (s,),
        "adv_type": (s, a),
        "adv_radius": (s, a),
        "patrol": (s, a, k, 2),
        "adv_speed": (s, a),
        "robots": (s, p),
        "t_max": (s,),
    }
    for name, shape in shapes.items():
        if arrays[name].shape != shape:
            raise SwarmjaxError(
                f"{source}: field {name!r} has shape {arrays[name].shape}, expected {shape} "
                f"(B={b} suspects, A={a} adversaries, K={k} waypoints, P={p} platoons); "
                "was it built with another EnvConfig?"
            )
    if s == 0:
        raise SwarmjaxError(f"{source}: the bank holds no scenarios")
    node_mask, bld_mask = np.asarray(city.node_mask), np.asarray(city.bld_mask)
    for i in range(s):
        where = f"{source}: scenario {i}"
        active = arrays["bld_mask"][i]
        n_active = int(active.sum())
        if n_active == 0 or not active[:n_active].all():
            raise SwarmjaxError(f"{where}: the active suspect slots must be a non-empty prefix")
        if n_active > int(bld_mask.sum()):
            raise SwarmjaxError(
                f"{where}: {n_active} suspects but the map has only {int(bld_mask.sum())} buildings"
            )
        idx = arrays["bld"][i][active]
        if (idx < 0).any() or (idx >= bld_mask.shape[0]).any() or not bld_mask[np.clip(idx, 0, None)].all():
            raise SwarmjaxError(f"{where}: a suspect is not a building of this map")
        if len(set(idx.tolist())) != n_active:
            raise SwarmjaxError(f"{where}: the same building is a suspect twice")
        if not (0 <= arrays["goal"][i] < n_active):
            raise SwarmjaxError(f"{where}: the goal slot {arrays['goal'][i]} is not an active suspect")
        depot = int(arrays["depot"][i])
        if not (0 <= depot < node_mask.shape[0] and node_mask[depot]):
            raise SwarmjaxError(f"{where}: the depot {depot} is not a street node of this map")
        types, on = arrays["adv_type"][i], arrays["adv_type"][i] != ADV_NONE
        if ((types < 0) | (types >= len(ADV_NAMES))).any():
            raise SwarmjaxError(f"{where}: adversary types must be 0..{len(ADV_NAMES) - 1} ({', '.join(ADV_NAMES)})")
        if not (np.isfinite(arrays["adv_radius"][i]).all() and (arrays["adv_radius"][i][on] > 0).all()):
            raise SwarmjaxError(f"{where}: every adversary needs a positive radius")
        if not np.isfinite(arrays["patrol"][i]).all():
            raise SwarmjaxError(f"{where}: an adversary waypoint is not finite")
        speed = arrays["adv_speed"][i]
        if not np.isfinite(speed).all() or (speed < 0).any() or (speed[types != ADV_DYNAMIC] != 0).any():
            raise SwarmjaxError(f"{where}: speeds must be >= 0, and 0 for everything but dynamic adversaries")
        robots = arrays["robots"][i]
        if (robots < 0).any() or (robots > config.robots_max).any():
            raise SwarmjaxError(f"{where}: robots per platoon must be 0 (unused) to {config.robots_max}")
        if robots[config.n_uav :].sum() == 0:
            raise SwarmjaxError(f"{where}: the scenario has zero UGV robots, so nobody can rescue the victim")
        t_max = float(arrays["t_max"][i])
        if not (np.isfinite(t_max) and t_max > 0):
            raise SwarmjaxError(f"{where}: T_max must be a positive number of seconds, got {t_max}")


def _with_routes(city: CityMap, arrays: dict[str, np.ndarray]) -> Scenario:
    """Stacked :class:`Scenario` with routes from validated spec arrays."""
    s, n, b = arrays["goal"].shape[0], city.n_max, arrays["bld"].shape[1]
    stacked = Scenario(
        **arrays,
        route_dist=np.zeros((s, 3, n, b), np.float32),
        route_next=np.zeros((s, 3, n, b), np.int32),
        route_bomb=np.zeros((s, n, b), bool),
    )
    return _attach_all(city, stacked)


def make_scenario(
    city: CityMap,
    config: EnvConfig,
    *,
    suspects,
    goal: int,
    uav_robots=(4,),
    ugv_robots=(4,),
    adversaries=(),
    t_max: float = 1200.0,
    depot: int | None = None,
) -> Scenario:
    """Build one scenario by hand (for tests, situations and the handcrafted test bank).

    Args:
        suspects: map building indices of the suspects (at most ``B``).
        goal: index into ``suspects`` of the victim's building.
        uav_robots, ugv_robots: robots per active platoon (at most ``U`` and ``G`` entries).
        adversaries: ``(type, waypoints, radius, speed)`` tuples; ``type`` is a name from
            :data:`ADV_NAMES` or its number, ``waypoints`` a list of street-node indices (one for
            a static adversary, up to ``K`` for a patrol).
        t_max: mission time limit in seconds.
        depot: start node; default the map's depot.

    Raises:
        SwarmjaxError: if the scenario is impossible on this map with this config.
    """
    b, a, k = config.n_bld, config.n_adv, config.patrol_len
    if len(suspects) > b or len(uav_robots) > config.n_uav or len(ugv_robots) > config.n_ugv or len(adversaries) > a:
        raise SwarmjaxError(
            f"make_scenario: more suspects, platoons or adversaries than EnvConfig has slots (B={b}, "
            f"U={config.n_uav}, G={config.n_ugv}, A={a})"
        )
    node_xy = np.asarray(city.node_xy)
    arrays = {
        "depot": np.array([int(city.depot) if depot is None else depot]),
        "bld": np.zeros((1, b)),
        "bld_mask": np.zeros((1, b), bool),
        "goal": np.array([goal]),
        "adv_type": np.zeros((1, a)),
        "adv_radius": np.zeros((1, a)),
        "patrol": np.zeros((1, a, k, 2)),
        "adv_speed": np.zeros((1, a)),
        "robots": np.zeros((1, config.n_platoons)),
        "t_max": np.array([t_max]),
    }
    arrays["bld"][0, : len(suspects)] = suspects
    arrays["bld_mask"][0, : len(suspects)] = True
    arrays["robots"][0, : len(uav_robots)] = uav_robots
    arrays["robots"][0, config.n_uav : config.n_uav + len(ugv_robots)] = ugv_robots
    for j, (kind, waypoints, radius, speed) in enumerate(adversaries):
        waypoints = list(waypoints)
        if not 1 <= len(waypoints) <= k:
            raise SwarmjaxError(f"make_scenario: adversary {j} needs 1 to {k} waypoints, got {len(waypoints)}")
        arrays["adv_type"][0, j] = ADV_NAMES.index(kind) if isinstance(kind, str) else kind
        arrays["adv_radius"][0, j] = radius
        arrays["adv_speed"][0, j] = speed
        # Pad a short patrol by repeating its last waypoint (it then turns back there).
        padded = waypoints + waypoints[-1:] * (k - len(waypoints))
        arrays["patrol"][0, j] = node_xy[padded]
    arrays = {name: v.astype(_DTYPES[name]) for name, v in arrays.items()}
    validate_arrays(arrays, city, config, "make_scenario")
    return jax.tree.map(lambda x: x[0], _with_routes(city, arrays))


def sample_bank(city: CityMap, config: EnvConfig, ranges: ScenarioRanges, size: int, seed: int) -> Scenario:
    """``size`` scenarios drawn by the in-jit sampler from seeds ``seed .. seed + size - 1`` (routes attached)."""
    ranges.validate(config, city)
    seeds = np.arange(seed, seed + size, dtype=np.int32)
    return _attach_all(city, _draw_all(seeds, city, config, ranges, shortest_next_hops(city)))


def describe(arrays: dict[str, np.ndarray], i: int, config: EnvConfig) -> str:
    """A one-line summary of scenario ``i`` (counts of suspects, platoons, adversaries, time)."""
    types = arrays["adv_type"][i]
    robots = arrays["robots"][i]
    uav, ugv = robots[: config.n_uav], robots[config.n_uav :]
    advs = ", ".join(f"{int((types == t).sum())} {ADV_NAMES[t]}" for t in range(1, len(ADV_NAMES)))
    return (
        f"{int(arrays['bld_mask'][i].sum())} suspects; {int((uav > 0).sum())} UAV / {int((ugv > 0).sum())} UGV "
        f"platoons ({int(robots.sum())} robots); {advs}; T_max {float(arrays['t_max'][i]):.0f} s"
    )


def outside_ranges(bank: ScenarioBank, config: EnvConfig, ranges: ScenarioRanges = HARD) -> list[list[str]]:
    """Per scenario of ``bank``, the counts that ``ranges`` never draws (empty where it could).

    The test bank's hard themes push some counts past the training distribution's: a policy
    meets those scenarios out of distribution (``docs/history.md``: where the learned and the greedy
    commander differ).
    """
    arrays = _spec_arrays(bank.scenarios)
    within = lambda n, bounds: bounds[0] <= n <= bounds[1]  # noqa: E731
    found = []
    for i in range(arrays["goal"].shape[0]):
        robots = arrays["robots"][i]
        uav, ugv = robots[: config.n_uav], robots[config.n_uav :]
        counts = {
            "suspects": int(arrays["bld_mask"][i].sum()),
            "uav_platoons": int((uav > 0).sum()),
            "ugv_platoons": int((ugv > 0).sum()),
            "smoke": int((arrays["adv_type"][i] == ADV_SMOKE).sum()),
            "bombs": int((arrays["adv_type"][i] == ADV_BOMB).sum()),
            "dynamic": int((arrays["adv_type"][i] == ADV_DYNAMIC).sum()),
        }
        out = [f"{name} {n}" for name, n in counts.items() if not within(n, getattr(ranges, name))]
        out += [f"platoon of {int(n)} robots" for n in robots[robots > 0] if not within(n, ranges.robots)]
        t_max = float(arrays["t_max"][i])
        if not within(t_max, ranges.t_max):
            out.append(f"t_max {t_max:.0f} s")
        found.append(out)
    return found


def save_bank(
    path: str | os.PathLike,
    city: CityMap,
    config: EnvConfig,
    scenarios: Scenario,
    descriptions,
    split: str,
    *,
    ranges: ScenarioRanges | None = None,
) -> None:
    """Write a bank file atomically (routes are not stored; they are recomputed on load).

    ``ranges``, the distribution the scenarios were drawn from, is recorded (see :func:`bank_ranges`).
    """
    arrays = _spec_arrays(scenarios)
    validate_arrays(arrays, city, config, str(path))
    if len(descriptions) != arrays["goal"].shape[0]:
        raise SwarmjaxError("save_bank: one description per scenario is needed")
    meta = {
        "format_version": BANK_FORMAT_VERSION,
        "split": split,
        "map_fingerprint": map_fingerprint(city),
        "descriptions": list(descriptions),
        "ranges": None if ranges is None else dataclasses.asdict(ranges),
    }
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)


def _read_bank_file(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """``(meta, arrays)`` of a bank file; raise :class:`SwarmjaxError` if it is not one."""
    if not path.is_file():
        raise SwarmjaxError(f"scenario bank {str(path)!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {name: z[name] for name in z.files}
        meta = json.loads(str(data.pop("meta")))
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as err:
        raise SwarmjaxError(f"{str(path)!r} is not a swarmjax scenario bank (.npz with meta): {err}") from None
    if meta.get("format_version") != BANK_FORMAT_VERSION:
        raise SwarmjaxError(
            f"{str(path)!r} has bank format {meta.get('format_version')}, this swarmjax reads "
            f"{BANK_FORMAT_VERSION}; rebuild it with scripts/build_banks.py"
        )
    return meta, data


def bank_ranges(path: str | os.PathLike) -> ScenarioRanges | None:
    """The :class:`ScenarioRanges` a bank file was drawn from, if it records them."""
    return _recorded_ranges(_read_bank_file(Path(path))[0])


def _recorded_ranges(meta: dict) -> ScenarioRanges | None:
    fields = meta.get("ranges")
    if fields is None:
        return None
    return ScenarioRanges(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


def load_bank(path: str | os.PathLike, city: CityMap, config: EnvConfig) -> ScenarioBank:
    """Read and check a bank file for ``city``; raise :class:`SwarmjaxError` if it is unusable."""
    p = Path(path)
    meta, data = _read_bank_file(p)
    missing = [name for name in SPEC_FIELDS if name not in data]
    if missing:
        raise SwarmjaxError(f"{str(p)!r} is not a scenario bank: missing {', '.join(missing)}")
    if meta.get("map_fingerprint") != map_fingerprint(city):
        raise SwarmjaxError(f"{str(p)!r} was built for another map; rebuild it for this one")
    try:
        arrays = {name: data[name].astype(_DTYPES[name]) for name in SPEC_FIELDS}
    except (TypeError, ValueError) as err:
        raise SwarmjaxError(f"{str(p)!r}: a field has the wrong type: {err}") from None
    validate_arrays(arrays, city, config, str(p))
    descriptions = tuple(meta.get("descriptions", ()))
    if len(descriptions) != arrays["goal"].shape[0]:
        raise SwarmjaxError(f"{str(p)!r}: expected one description per scenario")
    return ScenarioBank(_with_routes(city, arrays), descriptions, meta.get("split", p.stem), str(p))


def shipped_bank_path(split: str) -> Path:
    """Where the package keeps the bank file of ``split`` for the default map."""
    return Path(str(files("swarmjax.scenario") / "banks" / f"{split}.npz"))


def scenario_bank(
    city: CityMap, config: EnvConfig, split: str, size: int | None = None, ranges: ScenarioRanges = HARD
) -> ScenarioBank:
    """The ``train`` or ``test`` bank for ``city``: the shipped file if it was built for this map,
    this config's slot counts and from ``ranges``, else a deterministic draw of the same size from
    ``ranges`` (its seeds are the split's, whatever the ranges).

    Args:
        ranges: the distribution (default the paper's mission, :data:`HARD`; a named mission's
            ranges are its :attr:`~swarmjax.scenario.missions.Mission.ranges`).
        size: a ``train`` bank of another size than the paper's 30: the sampler's draws from the
            same seeds on (the first 30 are the shipped ones), at most :data:`MAX_TRAIN_SCENARIOS`
            so that no training seed reaches the test bank's.
    """
    if split not in SPLITS:
        raise SwarmjaxError(f"unknown scenario split {split!r}; use one of {', '.join(SPLITS)}")
    default_size, seed = SPLITS[split]
    if size is not None and size != default_size:
        if split != "train" or not 1 <= size <= MAX_TRAIN_SCENARIOS:
            raise SwarmjaxError(
                f"only the train bank can be resized, to 1..{MAX_TRAIN_SCENARIOS} scenarios; got {split} with {size}"
            )
    else:
        size = default_size
        path = shipped_bank_path(split)
        if path.is_file() and config_matches_shipped(config):
            meta, _ = _read_bank_file(path)
            if meta.get("map_fingerprint") == map_fingerprint(city) and _recorded_ranges(meta) == ranges:
                return load_bank(path, city, config)
    ranges = _fit_ranges(ranges, config, city)
    scenarios = sample_bank(city, config, ranges, size, seed)
    arrays = _spec_arrays(scenarios)
    descriptions = tuple(describe(arrays, i, config) for i in range(size))
    return ScenarioBank(scenarios, descriptions, split, f"sampled: seeds {seed}..{seed + size - 1}")


def nearest_neighbour_tour(start: np.ndarray, between: np.ndarray) -> float:
    """Length of the greedy tour that always goes on to the nearest unvisited suspect.

    Args:
        start: ``f[K]`` distance from the start to each of ``K`` suspects.
        between: ``f[K, K]`` distance from suspect i to suspect j.

    Returns:
        The open tour's length (no way back), ``inf`` if some suspect cannot be reached.
    """
    left = np.ones(len(start), bool)
    here, total = start, 0.0
    while left.any():
        j = int(np.argmin(np.where(left, here, np.inf)))
        if not left[j] or not np.isfinite(here[j]):
            return float("inf")
        total += float(here[j])
        left[j] = False
        here = between[j]
    return total


def mission_distances(city: CityMap, bank: ScenarioBank) -> dict:
    """How far the suspects of ``bank`` lie from the depot and from each other (the paper's §5.D figures).

    Street distances come from the bank's route tables (``route_dist[path_class, node, suspect]``),
    on two path classes: ``cautious``, which avoids every street near the scenario's hazards (a
    suspect they cut off is unreachable, and left out of the means), and ``shortest`` (the
    aggressive class), the shortest street path with the hazards ignored. Between two suspects they
    run from one's entrance to the other's, in both directions. ``straight`` lines join the depot
    node to the building centroids, and centroids to each other. The tour starts at the depot,
    always goes on to the nearest unvisited suspect on the class's streets, and ends at the last one.

    Returns:
        ``scenarios``, ``suspects_mean`` (active suspects per scenario), ``straight`` (its
        ``depot_to_suspect_m`` and ``between_suspects_m``), and per path class (``cautious``,
        ``shortest``): ``depot_to_suspect_m`` (mean over reachable depot-suspect pairs) with
        ``depot_to_suspect_unreachable`` (the share that are not), ``between_suspects_m`` (mean over
        reachable ordered pairs) with ``between_suspects_unreachable``, ``tour_mean_m`` and
        ``tour_max_m`` over the scenarios whose tour reaches every suspect, and ``tour_unreachable``
        (how many do not).
    """
    sc = bank.scenarios
    active = np.asarray(sc.bld_mask)
    bld = np.asarray(sc.bld)
    depot = np.asarray(sc.depot)
    rows = np.arange(len(depot))
    entrance = np.asarray(city.bld_entrance)[bld]  # [S, B]
    pairs = active[:, :, None] & active[:, None, :] & ~np.eye(active.shape[1], dtype=bool)
    centroid = np.asarray(city.bld_xy, np.float64)[bld]  # [S, B, 2]
    depot_xy = np.asarray(city.node_xy, np.float64)[depot]

    def reachable_mean(values: np.ndarray, where: np.ndarray) -> tuple[float, float]:
        chosen = values[where]
        finite = np.isfinite(chosen)
        return float(chosen[finite].mean()) if finite.any() else float("inf"), float(1.0 - finite.mean())

    def on_streets(path_class: int) -> dict:
        dist = np.asarray(sc.route_dist, np.float64)[:, path_class]  # [S, N, B]
        to_suspect = dist[rows, depot]  # [S, B]
        between = dist[rows[:, None], entrance]  # [S, from, to]
        tours = np.array(
            [nearest_neighbour_tour(to_suspect[i][active[i]], between[i][np.ix_(active[i], active[i])]) for i in rows]
        )
        done = np.isfinite(tours)
        to_mean, to_unreachable = reachable_mean(to_suspect, active)
        between_mean, between_unreachable = reachable_mean(between, pairs)
        return {
            "depot_to_suspect_m": to_mean,
            "depot_to_suspect_unreachable": to_unreachable,
            "between_suspects_m": between_mean,
            "between_suspects_unreachable": between_unreachable,
            "tour_mean_m": float(tours[done].mean()) if done.any() else None,
            "tour_max_m": float(tours[done].max()) if done.any() else None,
            "tour_unreachable": int((~done).sum()),
        }

    straight_between = np.linalg.norm(centroid[:, :, None] - centroid[:, None, :], axis=-1)
    return {
        "scenarios": int(len(rows)),
        "suspects_mean": float(active.sum(1).mean()),
        "straight": {
            "depot_to_suspect_m": float(np.linalg.norm(centroid - depot_xy[:, None], axis=-1)[active].mean()),
            "between_suspects_m": float(straight_between[pairs].mean()),
        },
        "cautious": on_streets(CAUTIOUS),
        "shortest": on_streets(AGGRESSIVE),
    }


def config_matches_shipped(config: EnvConfig) -> bool:
    """The shipped files use the default slot counts."""
    default = EnvConfig()
    fields = ("n_uav", "n_ugv", "n_bld", "n_adv", "patrol_len")
    return all(getattr(config, f) == getattr(default, f) for f in fields) and config.robots_max >= default.robots_max


def _fit_ranges(ranges: ScenarioRanges, config: EnvConfig, city: CityMap) -> ScenarioRanges:
    """Clip a distribution's counts to the slots of ``config`` and the buildings of ``city``."""
    clip = lambda r, hi: (min(r[0], hi), min(r[1], hi))  # noqa: E731
    n_sus = min(config.n_bld, city.n_buildings)
    adv_room = config.n_adv
    smoke = clip(ranges.smoke, adv_room)
    bombs = clip(ranges.bombs, max(adv_room - smoke[1], 0))
    dynamic = clip(ranges.dynamic, max(adv_room - smoke[1] - bombs[1], 0))
    return dataclasses.replace(
        ranges,
        suspects=clip(ranges.suspects, n_sus),
        uav_platoons=clip(ranges.uav_platoons, config.n_uav),
        ugv_platoons=(max(1, min(ranges.ugv_platoons[0], config.n_ugv)), min(ranges.ugv_platoons[1], config.n_ugv)),
        robots=clip(ranges.robots, config.robots_max),
        smoke=smoke,
        bombs=bombs,
        dynamic=dynamic,
    )
