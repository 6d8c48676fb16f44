"""The small environment that the Gymnasium and Stable-Baselines3 adapter tests step."""

from swarmjax.env import EnvConfig
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.banks import sample_bank
from swarmjax.scenario.generator import BankGenerator, ScenarioRanges


def small_env_setup() -> dict:
    """Keyword arguments of the adapters: a procedural city and four scenarios sampled on it."""
    city, _ = procedural_city(2)
    config = EnvConfig()
    generator = BankGenerator(sample_bank(city, config, ScenarioRanges(), 4, seed=3))
    return {"city": city, "config": config, "generator": generator}
