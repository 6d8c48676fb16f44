"""Named missions: a simulator calibration, a scenario distribution and a layout rule, under one name.

A :class:`Mission` is everything that decides what a study's episodes are apart from the map and
the policy: the :class:`~swarmjax.config.EnvConfig` physics, the :class:`ScenarioRanges` the banks
are drawn from (``T_max`` lives there, per scenario) and where on a map the depot and the suspects
go. Each calibration keeps its name, so a comparison run on one stays reproducible when another
is added:

* ``rebuilt``: the paper's mission as first rebuilt (``EnvConfig()``, :data:`HARD`, the map's own
  depot, every building a possible suspect). The co-design comparison in ``docs/results.md`` ran on
  it; on the embedded map its banks are the shipped files.
* ``sourced``: the same mission with every constant SHaSTA sets taken from SHaSTA (its
  search-and-rescue experiment: a 600 s mission, 1 floor-m² of indoor search per UGV-second, a UAV
  sweep of 2 floor-metres of facade per second at the lightest payload) and the paper's geometry
  (a depot as far from the suspects as the map allows the paper's 758 m). ``docs/simulator.md`` gives the
  source of each value and says why the others stay.

:func:`mission_family` declares the missions around ``sourced`` that the map of missions in
``docs/results.md`` measures: one axis changed at a time (UAV platoons, sweep rate, UGV speed,
``T_max``, the map's scale, the adversaries' strength).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.config import EnvConfig
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.generator import HARD, ScenarioRanges
from swarmjax.scenario.routes import floyd_warshall


@dataclasses.dataclass(frozen=True)
class Mission:
    """A named mission (module doc).

    Attributes:
        name: how ``--mission`` names it.
        summary: one line saying what it is.
        axis: for a member of :func:`mission_family`, what it changes of ``sourced`` (empty otherwise).
        config: the simulator's physics and slots.
        ranges: the distribution both scenario banks are drawn from.
        depot_distance_m: ``None`` keeps the map's own depot; otherwise the depot is the street
            node whose mean shortest street distance to the suspect pool is nearest this
            (:func:`mission_layout`).
        suspect_radius_m: ``None`` lets every building be a suspect; otherwise only those within
            this shortest street distance of the depot.
    """

    name: str
    summary: str
    axis: str = ""
    config: EnvConfig = EnvConfig()
    ranges: ScenarioRanges = HARD
    depot_distance_m: float | None = None
    suspect_radius_m: float | None = None

    @property
    def uses_map_layout(self) -> bool:
        """The map's own depot and every building: the layout the shipped bank files were drawn on."""
        return self.depot_distance_m is None and self.suspect_radius_m is None


#: SHaSTA's search-and-rescue experiment (``../shared/shasta/complex_experiment_config.yml``):
#: ``total_time: 600`` s; UGV ``search_speed: 1.0`` floor-m² of footprint per second (``target.py``).
SHASTA_TOTAL_TIME_S = 600.0
SHASTA_UGV_SEARCH = 1.0
#: SHaSTA's UAV ``search_speed: 2.0`` is floor-metres of facade per second per UAV (``target.py``).
#: Flown as passes whose band is at least two floors (the lightest payload's 6 m), that rate is a
#: pass speed of 1 m/s; heavier payloads cover more floors per pass at the same speed.
SHASTA_UAV_SEARCH = 2.0

_REBUILT = Mission(
    name="rebuilt",
    summary="the paper's mission as first rebuilt: 1,200 s, indoor search 25 floor-m²/s per UGV, the map's depot",
)
_SOURCED = Mission(
    name="sourced",
    summary=(
        "SHaSTA's constants (600 s, indoor search 1 floor-m²/s per UGV, sweep 2 floor-m/s at the lightest "
        "payload) and a depot at the paper's distance from the suspects"
    ),
    config=dataclasses.replace(
        EnvConfig(),
        v_in=SHASTA_UGV_SEARCH,
        sweep_speed=SHASTA_UAV_SEARCH * EnvConfig().floor_height / EnvConfig().sweep_band[0],
    ),
    ranges=dataclasses.replace(HARD, t_max=(SHASTA_TOTAL_TIME_S, SHASTA_TOTAL_TIME_S)),
    # The paper's 758 m is on the cautious path, which detours around the hazards placed on the
    # routes out of the depot. The rule is set on the shortest streets (hazard-free, so a property
    # of the map alone); 620 m was chosen on the embedded map, before any episode ran on this
    # mission, as the target whose banks measure closest to the paper's geometry: cautious path
    # depot -> suspect 721 m (paper 758), 540 m between suspects (paper about 550)
    # (``swarmjax map show --stats --mission sourced``).
    depot_distance_m=620.0,
    suspect_radius_m=1_500.0,
)

#: Every named mission, by name.
MISSIONS: dict[str, Mission] = {m.name: m for m in (_REBUILT, _SOURCED)}
#: The mission a study runs when none is named: the one its recorded comparison ran on.
DEFAULT_MISSION = "rebuilt"


def get_mission(name: str | Mission | None) -> Mission:
    """The mission called ``name`` (``None``: :data:`DEFAULT_MISSION`; a :class:`Mission` is returned as is)."""
    if isinstance(name, Mission):
        return name
    name = DEFAULT_MISSION if name is None else name
    known = MISSIONS | {m.name: m for m in mission_family()}
    if name not in known:
        raise SwarmjaxError(f"unknown mission {name!r}; known: {', '.join(known)}")
    return known[name]


def _variant(name: str, axis: str, summary: str, *, config=None, ranges=None, **layout) -> Mission:
    base = _SOURCED
    return dataclasses.replace(
        base,
        name=f"sourced/{name}",
        summary=summary,
        axis=axis,
        config=base.config if config is None else dataclasses.replace(base.config, **config),
        ranges=base.ranges if ranges is None else dataclasses.replace(base.ranges, **ranges),
        **layout,
    )


@functools.lru_cache(maxsize=1)
def mission_family() -> tuple[Mission, ...]:
    """The missions the map of missions measures: ``sourced`` itself and one axis changed at a time.

    Axes: UAV platoons for the ten suspects (1, 2; ``sourced`` has 4), the UAV sweep rate (a
    quarter and a tenth of SHaSTA's), UGV speed (half and double SHaSTA's 7 m/s), ``T_max`` (SHaSTA's
    default 300 s, and 1,200 s), the map's scale (the map's own depot, near the suspects' centre),
    and the adversaries' strength (none; patrols that hit twice as often, with twice their radius).
    """
    sweep = _SOURCED.config.sweep_speed
    return (
        _SOURCED,
        _variant("uav1", "UAV platoons", "1 UAV platoon for 10 suspects", ranges={"uav_platoons": (1, 1)}),
        _variant("uav2", "UAV platoons", "2 UAV platoons for 10 suspects", ranges={"uav_platoons": (2, 2)}),
        _variant("sweep/4", "sweep rate", "a quarter of SHaSTA's sweep rate", config={"sweep_speed": sweep / 4}),
        _variant("sweep/10", "sweep rate", "a tenth of SHaSTA's sweep rate", config={"sweep_speed": sweep / 10}),
        _variant("ugv3.5", "UGV speed", "UGVs at 3.5 m/s", config={"ugv_speed": 3.5}),
        _variant("ugv14", "UGV speed", "UGVs at 14 m/s", config={"ugv_speed": 14.0}),
        _variant("t300", "T_max", "300 s (SHaSTA's default simulation)", ranges={"t_max": (300.0, 300.0)}),
        _variant("t1200", "T_max", "1,200 s", ranges={"t_max": (1200.0, 1200.0)}),
        _variant("near", "map scale", "the map's own depot (near the suspects' centre)",
                 depot_distance_m=None, suspect_radius_m=None),
        _variant("no-adversaries", "adversaries", "no smoke, bombs or patrols",
                 ranges={"smoke": (0, 0), "bombs": (0, 0), "dynamic": (0, 0)}),
        _variant("strong-patrols", "adversaries", "patrols hit twice as often, with twice their radius",
                 config={"hit_prob": 2 * EnvConfig().hit_prob},
                 ranges={"dynamic_radius": tuple(2 * r for r in HARD.dynamic_radius)}),
    )


def street_distances(city: CityMap) -> np.ndarray:
    """``f64[N, M]`` shortest street distance from every node to every building's entrance (``inf``
    where a one-way network gives no way there)."""
    dist = np.asarray(_all_pairs(city.edge_len), np.float64)
    return dist[:, np.asarray(city.bld_entrance)]


_all_pairs = jax.jit(lambda weights: floyd_warshall(weights)[0])


def mission_layout(city: CityMap, mission: Mission) -> CityMap:
    """``city`` with the mission's depot and with ``bld_mask`` marking the buildings that may be suspects.

    The depot is the street node whose mean shortest street distance to its suspect pool (the
    buildings within ``suspect_radius_m`` of it, every one reachable) is nearest
    ``depot_distance_m``, among the nodes whose pool holds at least ``n_bld`` buildings; ties go to
    the lower node index. The same rule places a depot on any imported map, so its missions have
    the paper's scale where the map is large enough (and the nearest it allows where it is not).

    Raises:
        SwarmjaxError: no street node has ``n_bld`` buildings within ``suspect_radius_m``.
    """
    if mission.uses_map_layout:
        return city
    dist = street_distances(city)
    nodes, buildings = np.asarray(city.node_mask), np.asarray(city.bld_mask)
    radius = np.inf if mission.suspect_radius_m is None else mission.suspect_radius_m
    pool = buildings[None, :] & (dist <= radius)  # [N, M]
    size = pool.sum(1)
    mean = np.where(pool, dist, 0.0).sum(1) / np.maximum(size, 1)
    enough = nodes & (size >= mission.ranges.suspects[1])
    if not enough.any():
        raise SwarmjaxError(
            f"mission {mission.name!r} needs {mission.ranges.suspects[1]} buildings within {radius:.0f} m of "
            f"the depot, and no street node of this map has them"
        )
    if mission.depot_distance_m is None:
        depot = int(city.depot)
    else:
        depot = int(np.argmin(np.where(enough, np.abs(mean - mission.depot_distance_m), np.inf)))
    return city.replace(depot=jnp.int32(depot), bld_mask=jnp.asarray(pool[depot]))


def mission_bank(city: CityMap, mission: str | Mission | None, split: str, size: int | None = None):
    """``(laid_out_city, bank)``: the map as the mission lays it out (:func:`mission_layout`) and the
    mission's ``split`` bank on it (:func:`~swarmjax.scenario.banks.scenario_bank` of its config
    and ranges: the shipped files for ``rebuilt`` on the embedded map)."""
    from swarmjax.scenario.banks import scenario_bank

    chosen = get_mission(mission)
    laid_out = mission_layout(city, chosen)
    return laid_out, scenario_bank(laid_out, chosen.config, split, size=size, ranges=chosen.ranges)
