"""Missions on a map: routes for the three path classes, scenario types, generators and banks."""

from swarmjax.scenario.banks import ScenarioBank, load_bank, make_scenario, save_bank, scenario_bank
from swarmjax.scenario.generator import HARD, BankGenerator, ScenarioRanges, ScenarioSampler
from swarmjax.scenario.types import Scenario

__all__ = [
    "HARD",
    "BankGenerator",
    "Scenario",
    "ScenarioBank",
    "ScenarioRanges",
    "ScenarioSampler",
    "load_bank",
    "make_scenario",
    "save_bank",
    "scenario_bank",
]
