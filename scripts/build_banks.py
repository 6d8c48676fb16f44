"""Regenerate the shipped scenario banks for the default map: ``swarmjax/scenario/banks/{train,test}.npz``.

Both banks are drawn from :data:`RANGES` (the ``HARD`` ranges of ``swarmjax/scenario/generator.py``),
which each file records; change those and run this again:

* train: 30 scenarios drawn by the in-jit sampler (the map's one depot), seeds 1000..1029, exactly
  what :func:`swarmjax.scenario.banks.scenario_bank` draws for maps without bank files.
* test: 40 handcrafted scenarios, 5 of each of 8 themes below, each built from a draw of the same
  ranges (seeds from 2000) and then edited so that the theme holds; every one carries a line saying
  what makes it hard.

Run from the repository root: ``python scripts/build_banks.py``.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from swarmjax.env import EnvConfig
from swarmjax.maps import default_map
from swarmjax.scenario.banks import (
    SPLITS,
    _spec_arrays,
    _with_routes,
    describe,
    sample_bank,
    save_bank,
    shipped_bank_path,
    validate_arrays,
)
from swarmjax.scenario.generator import HARD, ScenarioRanges, shortest_next_hops
from swarmjax.scenario.types import ADV_BOMB, ADV_DYNAMIC, ADV_NONE, ADV_SMOKE, SPEC_FIELDS, Scenario

#: The ranges both shipped banks are drawn from.
RANGES = HARD


def _route(next_hop: np.ndarray, a: int, b: int) -> list[int]:
    nodes = [a]
    while nodes[-1] != b and len(nodes) <= next_hop.shape[0]:
        nodes.append(int(next_hop[nodes[-1], b]))
    return nodes


class Editor:
    """Host-side edits of one scenario's spec arrays on a map, for scenarios drawn from ``ranges``."""

    def __init__(self, city, config: EnvConfig, ranges: ScenarioRanges):
        self.city, self.config, self.ranges = city, config, ranges
        self.xy = np.asarray(city.node_xy)
        self.edges = np.isfinite(np.asarray(city.edge_len)) & ~np.eye(city.n_max, dtype=bool)
        self.next_hop = np.asarray(shortest_next_hops(city))
        self.entrance = np.asarray(city.bld_entrance)
        self.depot = int(city.depot)

    def goal_entrance(self, s) -> int:
        return int(self.entrance[s["bld"][s["goal"]]])

    def free_slot(self, s, kind: int) -> int:
        """An empty adversary slot, else one of a different kind, else the first."""
        types = s["adv_type"]
        for cond in (types == ADV_NONE, types != kind):
            idx = np.flatnonzero(cond)
            if idx.size:
                return int(idx[0])
        return 0

    def place(self, s, slot: int, kind: int, nodes: list[int], radius: float, speed: float = 0.0):
        k = self.config.patrol_len
        nodes = (nodes + nodes[-1:] * k)[:k]
        s["adv_type"][slot], s["adv_radius"][slot], s["adv_speed"][slot] = kind, radius, speed
        s["patrol"][slot] = self.xy[nodes]

    def patrol_from(self, start: int, rng) -> list[int]:
        nodes = [start]
        for _ in range(self.config.patrol_len - 1):
            nbrs = np.flatnonzero(self.edges[nodes[-1]])
            nodes.append(int(rng.choice(nbrs)))
        return nodes

    def far_from_depot(self, node: int, radius: float) -> bool:
        """As the sampler keeps adversaries: clear of the streets out of the depot."""
        gap = np.linalg.norm(self.xy[node] - self.xy[self.depot])
        return bool(gap > max(radius + 30.0, self.ranges.depot_clearance))

    def clear_of(self, node: int, s, radius: float) -> bool:
        """The node is farther than ``radius`` from the depot and every active entrance."""
        ent = self.entrance[s["bld"][s["bld_mask"]]]
        d = np.linalg.norm(self.xy[np.r_[ent, self.depot]] - self.xy[node], axis=-1)
        return bool((d > radius + 10.0).all())


def _themes(ed: Editor):
    """``(description, edit)`` pairs; ``edit(s, rng)`` returns False if the theme cannot hold."""

    def bomb_on_route(s, rng):
        route = _route(ed.next_hop, ed.depot, ed.goal_entrance(s))[1:-1]
        ok = [n for n in route if ed.clear_of(n, s, 35.0) and ed.far_from_depot(n, 35.0)]
        if not ok:
            return False
        ed.place(s, ed.free_slot(s, ADV_BOMB), ADV_BOMB, [int(rng.choice(ok))], 35.0)
        return True

    def farthest_goal(s, rng):
        ent = ed.entrance[s["bld"]]
        d = np.where(s["bld_mask"], np.linalg.norm(ed.xy[ent] - ed.xy[ed.depot], axis=-1), -1)
        s["goal"] = int(np.argmax(d))
        return True

    def single_small_ugv(s, rng):
        s["robots"][ed.config.n_uav :] = 0
        s["robots"][ed.config.n_uav] = 2
        return True

    def one_uav_many_suspects(s, rng):
        s["robots"][: ed.config.n_uav] = 0
        s["robots"][0] = 3
        return bool(s["bld_mask"].sum() == min(ed.config.n_bld, ed.city.n_buildings))

    def patrols_at_goal(s, rng):
        start = ed.goal_entrance(s)
        for _ in range(2):
            ed.place(s, ed.free_slot(s, ADV_DYNAMIC), ADV_DYNAMIC, ed.patrol_from(start, rng), 55.0, 2.0)
        return ed.far_from_depot(start, 55.0)

    def tight_time(s, rng):
        s["t_max"] = 450.0
        return True

    def smoke_on_goal(s, rng):
        start = ed.goal_entrance(s)
        ed.place(s, ed.free_slot(s, ADV_SMOKE), ADV_SMOKE, [start], 70.0)
        return ed.far_from_depot(start, 70.0)

    return [
        ("a bomb sits on the fastest road to the victim: aggressive UGV orders there end in a blast", bomb_on_route),
        ("the victim is in the suspect farthest from the depot", farthest_goal),
        ("a single UGV platoon of two robots: one loss and nobody can rescue", single_small_ugv),
        ("one UAV platoon of three robots must sweep ten suspects", one_uav_many_suspects),
        ("two dynamic adversaries patrol the victim's entrance", patrols_at_goal),
        ("only 450 s to find and reach the victim", tight_time),
        ("smoke over the victim's entrance: UAVs slowed and cautious routes cut off", smoke_on_goal),
    ]


def build_train_bank(city, config: EnvConfig, ranges: ScenarioRanges) -> tuple[Scenario, list[str]]:
    """The training bank: the sampler's draws from the train split's seeds, with one line each."""
    size, seed = SPLITS["train"]
    scenarios = sample_bank(city, config, ranges, size, seed)
    arrays = _spec_arrays(scenarios)
    return scenarios, [describe(arrays, i, config) for i in range(size)]


def build_test_bank(city, config: EnvConfig, ranges: ScenarioRanges) -> tuple[Scenario, list[str]]:
    """The handcrafted test bank: draws from ``ranges`` edited into the themes, with one line each."""
    ed = Editor(city, config, ranges)
    themes = _themes(ed)
    full = dataclasses.replace(ranges, smoke=(2, 2), bombs=(2, 2), dynamic=(2, 2))
    per_theme = SPLITS["test"][0] // (len(themes) + 1)
    rng = np.random.default_rng(0)
    specs, descriptions = [], []
    seed = SPLITS["test"][1]
    for text, edit in themes:
        made = 0
        while made < per_theme:
            draw = _spec_arrays(sample_bank(city, config, ranges, 1, seed))
            seed += 1
            s = {k: v[0].copy() for k, v in draw.items()}
            if not edit(s, rng):
                continue
            specs.append(s)
            descriptions.append(text)
            made += 1
    # The eighth theme: every adversary slot filled (2 smoke, 2 bombs, 2 dynamic).
    extra = _spec_arrays(sample_bank(city, config, full, SPLITS["test"][0] - len(specs), seed))
    for i in range(extra["goal"].shape[0]):
        specs.append({k: v[i] for k, v in extra.items()})
        descriptions.append("every adversary slot is used: two smoke clouds, two bombs, two patrols")
    arrays = {k: np.stack([s[k] for s in specs]) for k in SPEC_FIELDS}
    validate_arrays(arrays, city, config, "handcrafted test bank")
    return _with_routes(city, arrays), [f"{d} ({describe(arrays, i, config)})" for i, d in enumerate(descriptions)]


def main(ranges: ScenarioRanges = RANGES) -> None:
    city, _ = default_map()
    config = EnvConfig()
    for split, build in (("train", build_train_bank), ("test", build_test_bank)):
        scenarios, descriptions = build(city, config, ranges)
        save_bank(shipped_bank_path(split), city, config, scenarios, descriptions, split, ranges=ranges)
        print(f"wrote {shipped_bank_path(split)} ({len(descriptions)} scenarios)")


if __name__ == "__main__":
    jax.config.update("jax_platforms", "cpu")
    main()
