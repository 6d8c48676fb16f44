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
from swarmjax.scenario.generator import BankGenerator

#: What ``make(scenarios=...)`` accepts: the map's training or test bank, or fresh draws.
SCENARIOS = ("train", "test", "sample")


def make(
    map: str | os.PathLike | CityMap | None = None,  # noqa: A002 - the name users write
    scenarios: str = "train",
    *,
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
            the default ranges at every reset.
        config: the simulator configuration (default ``EnvConfig()``); ``overrides`` replace its
            fields, e.g. ``make(n_bld=8)``.
        size: scenarios in the ``train`` bank (default the paper's 30).
        fresh_victims: the ``train`` bank draws each episode's victim building afresh among the
            scenario's suspects (what training uses, ``TrainConfig.fresh_victims``).

    Raises:
        SwarmjaxError: an unknown map, scenario set or configuration field.
    """
    from swarmjax.maps import open_map

    fields = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise SwarmjaxError(f"unknown EnvConfig field(s) {', '.join(unknown)}; known: {', '.join(sorted(fields))}")
    if scenarios not in SCENARIOS:
        raise SwarmjaxError(f"unknown scenarios {scenarios!r}; use one of {', '.join(SCENARIOS)}")
    config = dataclasses.replace(config or EnvConfig(), **overrides)
    city = map if isinstance(map, CityMap) else open_map(map)[0]
    if scenarios == "sample":
        if size is not None or fresh_victims:
            raise SwarmjaxError("size and fresh_victims choose a scenario bank; scenarios='sample' has none")
        return _with_params(SwarmEnv(city, config))
    from swarmjax.scenario.banks import scenario_bank

    bank = scenario_bank(city, config, scenarios, size=size)
    return _with_params(SwarmEnv(city, config, BankGenerator(bank.scenarios, shuffle_goals=fresh_victims)))


def _with_params(env: SwarmEnv) -> tuple[SwarmEnv, EnvParams]:
    return env, env.default_params()


