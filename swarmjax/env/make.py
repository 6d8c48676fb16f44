"""``make``: an environment in one call, in the spirit of ``gymnax.make`` (re-exported as
:func:`swarmjax.make`). It lives in the env layer so that training, benchmarks and studies set up
their environments through it too."""

from __future__ import annotations

import dataclasses
import os

from swarmjax.config import EnvConfig
from swarmjax.env.env import SwarmEnv
from swarmjax.env.types import EnvParams
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.generator import BankGenerator, ScenarioSampler

#: What ``make(scenarios=...)`` accepts: the map's training or test bank, or fresh draws.
SCENARIOS = ("train", "test", "sample")


def make(
    map: str | os.PathLike | CityMap | None = None,  # noqa: A002 - the name users write
    scenarios: str = "train",
    *,
    mission: str | None = None,
    config: EnvConfig | None = None,
    size: int | None = None,
    fresh_victims: bool = False,
    **overrides,
) -> tuple[SwarmEnv, EnvParams]:
    """A :class:`~swarmjax.env.SwarmEnv` and its default :class:`~swarmjax.env.types.EnvParams`.

    Args:
        map: an embedded map's name, a compiled ``.npz`` path, a :class:`CityMap`, or ``None`` for
            the default map.
        scenarios: ``"train"`` or ``"test"`` for the map's scenario bank (the shipped one on the
            embedded map, a deterministic draw elsewhere), ``"sample"`` for a fresh scenario from
            the default ranges at every reset (a named mission's ranges when ``mission`` is given).
        mission: a named mission (:mod:`swarmjax.scenario.missions`: ``"rebuilt"``, ``"sourced"``,
            a member of the map of missions); default the study's default mission. It sets the
            configuration, the banks' distribution and the depot and suspects on the map.
        config: the simulator configuration (default the mission's); ``overrides`` replace its
            fields, e.g. ``make(n_bld=8)``.
        size: scenarios in the ``train`` bank (default the paper's 30).
        fresh_victims: the ``train`` bank draws each episode's victim building afresh among the
            scenario's suspects (what training uses, ``TrainConfig.fresh_victims``).

    Raises:
        SwarmjaxError: an unknown map, mission, scenario set or configuration field.
    """
    from swarmjax.maps import open_map
    from swarmjax.scenario.missions import get_mission, mission_layout

    fields = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise SwarmjaxError(f"unknown EnvConfig field(s) {', '.join(unknown)}; known: {', '.join(sorted(fields))}")
    if scenarios not in SCENARIOS:
        raise SwarmjaxError(f"unknown scenarios {scenarios!r}; use one of {', '.join(SCENARIOS)}")
    chosen = get_mission(mission)
    config = dataclasses.replace(config or chosen.config, **overrides)
    city = mission_layout(map if isinstance(map, CityMap) else open_map(map)[0], chosen)
    if scenarios == "sample":
        if size is not None or fresh_victims:
            raise SwarmjaxError("size and fresh_victims choose a scenario bank; scenarios='sample' has none")
        if mission is None:
            return _with_params(SwarmEnv(city, config))
        return _with_params(SwarmEnv(city, config, ScenarioSampler(city, config, chosen.ranges)))
    from swarmjax.scenario.banks import scenario_bank

    bank = scenario_bank(city, config, scenarios, size=size, ranges=chosen.ranges)
    return _with_params(SwarmEnv(city, config, BankGenerator(bank.scenarios, shuffle_goals=fresh_victims)))


def _with_params(env: SwarmEnv) -> tuple[SwarmEnv, EnvParams]:
    return env, env.default_params()


