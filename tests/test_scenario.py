"""Scenario sampling, banks and their files, and the errors bad input gets."""

import dataclasses
import json
import subprocess
import sys

import jax
import numpy as np
import pytest

from swarmjax.env import EnvConfig, SwarmEnv
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import (
    SPLITS,
    _spec_arrays,
    load_bank,
    make_scenario,
    outside_ranges,
    sample_bank,
    save_bank,
    scenario_bank,
    shipped_bank_path,
    validate_arrays,
)
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges, ScenarioSampler
from swarmjax.scenario.types import ADV_BOMB, ADV_DYNAMIC, ADV_NONE


@pytest.fixture(scope="module")
def city():
    return procedural_city(1)[0]


@pytest.fixture(scope="module")
def banks(city):
    config = EnvConfig()
    return {split: scenario_bank(city, config, split) for split in SPLITS}


def test_sampled_scenarios_are_valid(city, banks):
    """The deterministic banks are draws of the in-jit sampler (sample_scenario + attach_routes)."""
    config = EnvConfig()
    for bank in banks.values():
        arrays = _spec_arrays(bank.scenarios)
        validate_arrays(arrays, city, config, "sampler")  # raises on any invalid draw
        # Every suspect is reachable on the aggressive class from the depot.
        assert np.isfinite(np.asarray(bank.scenarios.route_dist)[:, 0, int(city.depot)][arrays["bld_mask"]]).all()
        # Patrols only move dynamic adversaries; empty slots stay empty.
        assert (arrays["adv_speed"][arrays["adv_type"] != ADV_DYNAMIC] == 0).all()
        assert (arrays["adv_radius"][arrays["adv_type"] == ADV_NONE] == 0).all()
        assert (arrays["robots"][:, config.n_uav :] > 0).any(axis=1).all()


def test_banks_have_their_sizes_and_are_deterministic(city, banks):
    for split, (size, _) in SPLITS.items():
        assert len(banks[split]) == size == banks[split].scenarios.goal.shape[0]
        again = scenario_bank(city, EnvConfig(), split)
        for a, b in zip(jax.tree.leaves(banks[split].scenarios), jax.tree.leaves(again.scenarios)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _walked_bomb_routes(city, scen, i):
    """``bool[N, B]`` by walking every aggressive route of scenario ``i`` hop by hop (the reference)."""
    dist, nxt = np.asarray(scen.route_dist[i, 0]), np.asarray(scen.route_next[i, 0])
    xy = np.asarray(city.node_xy, np.float64)
    bomb = np.asarray(scen.adv_type[i]) == ADV_BOMB
    centre, radius = np.asarray(scen.patrol[i, :, 0], np.float64)[bomb], np.asarray(scen.adv_radius[i])[bomb]
    node = np.repeat(np.arange(dist.shape[0])[:, None], dist.shape[1], axis=1)
    slot = np.broadcast_to(np.arange(dist.shape[1]), node.shape)
    crossed = np.zeros(node.shape, bool)
    for _ in range(dist.shape[0]):
        walking = np.isfinite(dist[node, slot]) & (dist[node, slot] > 0)
        step = np.where(walking, nxt[node, slot], node)
        a, b = xy[node][..., None, :], xy[step][..., None, :]
        t = np.clip(np.sum((centre - a) * (b - a), -1) / np.maximum(np.sum((b - a) ** 2, -1), 1e-9), 0, 1)
        gap = np.linalg.norm(centre - (a + t[..., None] * (b - a)), axis=-1)
        crossed |= walking & np.any(gap < radius, axis=-1)
        node = step
    return crossed


def test_the_bomb_table_is_what_walking_each_aggressive_route_finds(city, banks):
    scen = banks["test"].scenarios
    table = np.asarray(scen.route_bomb)
    for i in range(len(banks["test"])):
        np.testing.assert_array_equal(table[i], _walked_bomb_routes(city, scen, i), err_msg=f"scenario {i}")
    # Bombs sit on the routes to the suspects they guard, so some routes cross them and most do not.
    active = np.asarray(scen.bld_mask)[:, None, :] & np.isfinite(np.asarray(scen.route_dist)[:, 0])
    assert 0.02 < table[active].mean() < 0.6


def test_banks_of_any_size_route_with_one_program_as_one_scenario_alone_would(city, banks):
    """The route program runs fixed blocks, so banks of 30, 40 and 3 scenarios (padded) share one
    compiled program, and every scenario gets the routes :func:`attach_routes` gives it alone."""
    from swarmjax.scenario.banks import ROUTE_BLOCK, _attach_all, _attach_block
    from swarmjax.scenario.generator import attach_routes

    scen = banks["test"].scenarios
    assert len(banks["test"]) % ROUTE_BLOCK == 0 and len(banks["train"]) % ROUTE_BLOCK != 0
    compiled = _attach_block._cache_size()  # the fixture's banks routed on this map already
    three = jax.tree.map(lambda x: np.asarray(x)[[5, 17, 39]], scen)
    routed = _attach_all(city, three)
    assert _attach_block._cache_size() == compiled
    alone = jax.jit(attach_routes)
    for row, i in enumerate([5, 17, 39]):
        expected = alone(city, jax.tree.map(lambda x: x[row], three))
        for got, want in zip(jax.tree.leaves(routed), jax.tree.leaves(expected)):
            np.testing.assert_array_equal(np.asarray(got)[row], np.asarray(want))


def _mission_keys(bank):
    a = _spec_arrays(bank.scenarios)
    return {(tuple(a["bld"][i]), int(a["goal"][i]), tuple(a["adv_type"][i])) for i in range(len(bank))}


def test_shuffled_goals_draw_every_suspect_and_change_nothing_else(banks):
    """A shuffling generator keeps the drawn scenario as stored except its victim, which is
    uniform over the scenario's active suspects; ``get`` and a plain generator never shuffle."""
    bank = banks["train"]
    plain, shuffled = BankGenerator(bank.scenarios), BankGenerator(bank.scenarios, shuffle_goals=True)
    keys = jax.random.split(jax.random.PRNGKey(0), 4000)
    index = np.asarray(jax.vmap(lambda k: jax.random.randint(jax.random.split(k)[0], (), 0, len(bank)))(keys))
    drawn = jax.vmap(shuffled)(keys)
    stored = jax.vmap(shuffled.get)(index)
    for field in ("bld", "bld_mask", "adv_type", "patrol", "robots", "t_max", "route_dist"):
        np.testing.assert_array_equal(getattr(drawn, field), getattr(stored, field))
    goal, active = np.asarray(drawn.goal), np.asarray(stored.bld_mask).sum(-1)
    assert ((goal >= 0) & (goal < active)).all()
    # Uniform over the suspects: the goal's rank within its scenario's suspects is ~U[0, 1).
    assert abs(float(np.mean((goal + 0.5) / active)) - 0.5) < 0.02
    assert (goal != np.asarray(stored.goal)).mean() > 0.5
    np.testing.assert_array_equal(jax.vmap(plain)(keys).goal, np.asarray(bank.scenarios.goal)[
        np.asarray(jax.vmap(lambda k: jax.random.randint(k, (), 0, len(bank)))(keys))])


def test_sampled_train_and_test_banks_are_disjoint(banks):
    # Both are drawn from the HARD ranges, from disjoint seeds.
    assert not _mission_keys(banks["train"]) & _mission_keys(banks["test"])
    assert all(banks["test"].descriptions)


def test_shipped_test_bank_is_disjoint_and_harder_than_training():
    from swarmjax.maps import default_map

    city, _ = default_map()
    train, test = (scenario_bank(city, EnvConfig(), split) for split in ("train", "test"))
    assert not _mission_keys(train) & _mission_keys(test)
    # The handcrafted themes cut teams and time and turn hazards into patrols on top of the shared
    # HARD draws (which already fill every adversary slot).
    a, b = _spec_arrays(train.scenarios), _spec_arrays(test.scenarios)
    assert b["robots"].sum(1).mean() < a["robots"].sum(1).mean()
    assert (b["adv_type"] != ADV_NONE).sum(1).mean() >= (a["adv_type"] != ADV_NONE).sum(1).mean()
    assert (b["adv_type"] == ADV_DYNAMIC).sum(1).mean() > (a["adv_type"] == ADV_DYNAMIC).sum(1).mean()
    assert b["t_max"].mean() < a["t_max"].mean()


def test_outside_ranges_names_the_counts_the_training_distribution_never_draws(city, banks):
    from swarmjax.maps import default_map
    from swarmjax.scenario.generator import HARD

    config = EnvConfig()
    assert not any(outside_ranges(banks["train"], config))  # drawn from HARD itself
    embedded, _ = default_map()
    shipped = scenario_bank(embedded, config, "test")
    themes: dict[str, list[list[str]]] = {}
    for description, out in zip(shipped.descriptions, outside_ranges(shipped, config)):
        themes.setdefault(description.split(" (")[0], []).append(out)
    # Themes that push past HARD: two more patrols on top of the drawn ones, a 450 s mission; the
    # themes that only move the victim or fill the adversary slots within HARD stay inside.
    patrols = themes["two dynamic adversaries patrol the victim's entrance"]
    assert all(any(o.startswith("dynamic ") for o in out) for out in patrols)
    assert all("t_max 450 s" in out for out in themes["only 450 s to find and reach the victim"])
    assert not any(themes["the victim is in the suspect farthest from the depot"])
    assert not any(themes["every adversary slot is used: two smoke clouds, two bombs, two patrols"])
    narrow = outside_ranges(banks["train"], config, dataclasses.replace(HARD, robots=(1, 1), t_max=(1.0, 2.0)))
    assert all(any(o.startswith("platoon of") for o in out) and out[-1].startswith("t_max") for out in narrow)


def test_shipped_banks_load_on_the_embedded_map():
    from swarmjax.maps import default_map

    if not shipped_bank_path("test").is_file():
        pytest.skip("bank files not built yet (scripts/build_banks.py)")
    city, _ = default_map()
    for split, (size, _) in SPLITS.items():
        bank = scenario_bank(city, EnvConfig(), split)
        assert len(bank) == size and bank.source.endswith(f"{split}.npz")
    assert len(set(scenario_bank(city, EnvConfig(), "train").scenarios.depot.tolist())) == 1


def test_shipped_banks_are_current():
    """The files are for the default map and drawn from today's HARD ranges (else: run
    scripts/build_banks.py); the transfer maps get drawn banks."""
    from swarmjax.maps import default_map, embedded_map
    from swarmjax.scenario.banks import _read_bank_file, bank_ranges, map_fingerprint
    from swarmjax.scenario.generator import HARD

    for split in SPLITS:
        meta, _ = _read_bank_file(shipped_bank_path(split))
        assert meta["map_fingerprint"] == map_fingerprint(default_map()[0]), f"{split}: rebuild the banks"
        assert bank_ranges(shipped_bank_path(split)) == HARD, f"{split}: rebuild the banks for the new HARD ranges"
        for transfer in ("helsinki", "kotka"):
            assert meta["map_fingerprint"] != map_fingerprint(embedded_map(transfer)[0])


def test_bank_file_round_trip(city, banks, tmp_path):
    path = tmp_path / "bank.npz"
    bank = banks["test"]
    save_bank(path, city, EnvConfig(), bank.scenarios, bank.descriptions, "test")
    loaded = load_bank(path, city, EnvConfig())
    assert loaded.descriptions == bank.descriptions
    for a, b in zip(jax.tree.leaves(loaded.scenarios), jax.tree.leaves(bank.scenarios)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _corrupt(city, bank, tmp_path, **changes):
    arrays = _spec_arrays(bank.scenarios)
    for name, fn in changes.items():
        arrays[name] = fn(arrays[name].copy())
    path = tmp_path / "bad.npz"
    from swarmjax.scenario.banks import BANK_FORMAT_VERSION, map_fingerprint

    meta = {"format_version": BANK_FORMAT_VERSION, "map_fingerprint": map_fingerprint(city),
            "descriptions": list(bank.descriptions), "split": "test"}
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    return path


def _set(index, value):
    def fn(x):
        x[index] = value
        return x

    return fn


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"t_max": _set(0, -5.0)}, "T_max must be a positive"),
        ({"robots": _set((0, slice(4, None)), 0)}, "zero UGV robots"),
        ({"goal": _set(0, 10)}, "goal slot"),
        ({"bld": _set((0, 1), -3)}, "not a building"),
        ({"adv_radius": _set((0, slice(None)), -1.0)}, "positive radius"),
        ({"robots": lambda x: x[:, :5]}, "shape"),
    ],
)
def test_bad_bank_files_raise_clear_errors(city, banks, tmp_path, changes, message):
    path = _corrupt(city, banks["test"], tmp_path, **changes)
    with pytest.raises(SwarmjaxError, match=message):
        load_bank(path, city, EnvConfig())


def test_unreadable_or_foreign_bank_files(city, tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(SwarmjaxError, match="not a swarmjax scenario bank"):
        load_bank(junk, city, EnvConfig())
    with pytest.raises(SwarmjaxError, match="does not exist"):
        load_bank(tmp_path / "missing.npz", city, EnvConfig())
    other = procedural_city(9)[0]
    bank = scenario_bank(other, EnvConfig(), "train")
    save_bank(tmp_path / "other.npz", other, EnvConfig(), bank.scenarios, bank.descriptions, "train")
    with pytest.raises(SwarmjaxError, match="another map"):
        load_bank(tmp_path / "other.npz", city, EnvConfig())


def test_impossible_configurations(city):
    with pytest.raises(SwarmjaxError, match="n_ugv"):
        EnvConfig(n_ugv=0)
    with pytest.raises(SwarmjaxError, match="finite"):
        SwarmEnv(city, EnvConfig()).make_params([float("nan"), 20.0, 5000.0])
    with pytest.raises(SwarmjaxError, match="search speed"):
        SwarmEnv(city, EnvConfig()).make_params([1.5, 20.0, 5000.0])
    with pytest.raises(SwarmjaxError, match="dt"):
        EnvConfig(dt=-1.0)
    with pytest.raises(SwarmjaxError, match="robots_max"):
        EnvConfig(robots_min=5, robots_max=3)
    few = procedural_city(0, blocks=(2, 2), buildings_per_block=(1, 1))[0]
    with pytest.raises(SwarmjaxError, match="suspect buildings but the map has only"):
        SwarmEnv(few, EnvConfig())
    with pytest.raises(SwarmjaxError, match="positive seconds"):
        ScenarioSampler(city, EnvConfig(), ScenarioRanges(t_max=(-10.0, 5.0)))
    with pytest.raises(SwarmjaxError, match="at least one UGV"):
        ScenarioSampler(city, EnvConfig(), ScenarioRanges(ugv_platoons=(0, 2)))
    with pytest.raises(SwarmjaxError, match="slots"):
        make_scenario(city, EnvConfig(), suspects=list(range(11)), goal=0)
    with pytest.raises(SwarmjaxError, match="zero UGV robots"):
        make_scenario(city, EnvConfig(), suspects=[0, 1], goal=0, ugv_robots=())
    with pytest.raises(SwarmjaxError, match="the same building"):
        make_scenario(city, EnvConfig(), suspects=[0, 0], goal=0)
    scenario = make_scenario(city, EnvConfig(), suspects=[0, 1], goal=1, adversaries=[("bomb", [3], 30.0, 0.0)])
    assert scenario.adv_type[0] == ADV_BOMB


def test_cli_bad_map_is_one_error_line(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_text("garbage")
    proc = subprocess.run(
        [sys.executable, "-m", "swarmjax.cli", "evaluate", "--policy", "random", "--map", str(bad)],
        capture_output=True,
        text=True,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), proc.stderr


def _direct_distances(city, bank) -> dict:
    """The reference for ``mission_distances``: plain loops; the hazard-free street distances by an
    independent Floyd-Warshall on the map's edges, the cautious ones from the bank's tables."""
    edge = np.asarray(city.edge_len, np.float64)
    shortest = edge.copy()
    for k in range(len(shortest)):
        shortest = np.minimum(shortest, shortest[:, k : k + 1] + shortest[k : k + 1, :])
    node_xy, bld_xy = np.asarray(city.node_xy, np.float64), np.asarray(city.bld_xy, np.float64)
    entrance_of = np.asarray(city.bld_entrance)
    sc = bank.scenarios
    out = {"straight": {"to": [], "between": []}}
    for name in ("cautious", "shortest"):
        out[name] = {"to": [], "between": [], "tours": []}
    for i in range(len(bank)):
        depot = int(sc.depot[i])
        suspects = [int(b) for b, on in zip(np.asarray(sc.bld[i]), np.asarray(sc.bld_mask[i])) if on]
        ent = [int(entrance_of[b]) for b in suspects]
        out["straight"]["to"] += [float(np.hypot(*(bld_xy[b] - node_xy[depot]))) for b in suspects]
        out["straight"]["between"] += [
            float(np.hypot(*(bld_xy[a] - bld_xy[b]))) for a in suspects for b in suspects if a != b
        ]
        cautious = np.asarray(sc.route_dist[i, 2], np.float64)
        tables = {
            "cautious": lambda node, j: float(cautious[node, j]),
            "shortest": lambda node, j: float(shortest[node, ent[j]]),
        }
        for name, d in tables.items():
            k = len(suspects)
            out[name]["to"] += [d(depot, j) for j in range(k)]
            out[name]["between"] += [d(ent[a], b) for a in range(k) for b in range(k) if a != b]
            here, left, total = depot, set(range(k)), 0.0
            while left:
                j = min(sorted(left), key=lambda j: d(here, j))
                total += d(here, j)
                left.discard(j)
                here = ent[j]
            out[name]["tours"].append(total)
    return out


def test_mission_distances_are_the_direct_computation_on_a_tiny_bank(city, banks):
    from swarmjax.scenario.banks import ScenarioBank, mission_distances

    from swarmjax.scenario.generator import HARD

    # Four scenarios with fewer hazards than the paper's mission, so that some cautious tours reach
    # every suspect and some are cut off.
    light = dataclasses.replace(HARD, suspects=(4, 6), smoke=(0, 1), bombs=(0, 1), dynamic=(0, 1))
    tiny = ScenarioBank(sample_bank(city, EnvConfig(), light, 4, 7), ("",) * 4, "tiny", "drawn")
    got, ref = mission_distances(city, tiny), _direct_distances(city, tiny)
    assert got["scenarios"] == 4
    assert got["suspects_mean"] == pytest.approx(np.asarray(tiny.scenarios.bld_mask).sum() / 4)
    fields = {"to": "depot_to_suspect", "between": "between_suspects"}
    for key, field in fields.items():
        assert got["straight"][f"{field}_m"] == pytest.approx(np.mean(ref["straight"][key]), rel=1e-6)
    for name in ("cautious", "shortest"):
        for key, field in fields.items():
            values = np.array(ref[name][key])
            finite = np.isfinite(values)
            assert got[name][f"{field}_m"] == pytest.approx(values[finite].mean(), rel=1e-5)
            assert got[name][f"{field}_unreachable"] == pytest.approx(1 - finite.mean())
        tours = np.array(ref[name]["tours"])
        done = np.isfinite(tours)
        assert got[name]["tour_unreachable"] == int((~done).sum())
        assert got[name]["tour_mean_m"] == pytest.approx(tours[done].mean(), rel=1e-5)
        assert got[name]["tour_max_m"] == pytest.approx(tours[done].max(), rel=1e-5)
    # The hazards cut some cautious routes off; every suspect is reachable on the plain streets.
    assert got["cautious"]["depot_to_suspect_unreachable"] > 0 and 0 < got["cautious"]["tour_unreachable"] < 4
    assert got["shortest"]["depot_to_suspect_unreachable"] == 0 == got["shortest"]["tour_unreachable"]


def test_cli_map_show_stats(city, banks, tmp_path, capsys):
    from swarmjax.cli import main
    from swarmjax.maps import save_map
    from swarmjax.maps.procedural import procedural_city
    from swarmjax.scenario.banks import mission_distances

    path = tmp_path / "city.npz"
    save_map(path, city, procedural_city(1)[1])
    assert main(["map", "show", str(path), "--stats", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["map"]["street_nodes"] == city.n_nodes and shown["map"]["depot"] == int(city.depot)
    for split in SPLITS:
        assert shown["banks"][split] == json.loads(json.dumps(mission_distances(city, banks[split])))
    assert main(["map", "show", str(path), "--stats"]) == 0
    text = capsys.readouterr().out
    assert "train bank: 30 scenarios" in text and "nearest-neighbour tour from the depot:  cautious mean" in text
    assert main(["map", "show", str(tmp_path / "none.npz"), "--stats"]) == 2
    assert capsys.readouterr().err.startswith("error: ")
