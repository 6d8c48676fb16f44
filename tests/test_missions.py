"""Named missions: the calibrations stay reachable by name, and the layout rule places depot and suspects."""

import dataclasses

import numpy as np
import pytest

import swarmjax
from swarmjax.errors import SwarmjaxError
from swarmjax.maps import default_map
from swarmjax.scenario.banks import shipped_bank_path
from swarmjax.scenario.missions import MISSIONS, get_mission, mission_family, mission_layout, street_distances


def test_the_rebuilt_mission_is_the_default_and_flies_the_shipped_banks():
    env, _ = swarmjax.make(scenarios="test")
    rebuilt, _ = swarmjax.make(scenarios="test", mission="rebuilt")
    assert env.config == rebuilt.config == get_mission(None).config
    city, _ = default_map()
    assert int(env.city.depot) == int(city.depot)
    assert np.array_equal(np.asarray(env.generator.bank.goal), np.asarray(rebuilt.generator.bank.goal))
    assert shipped_bank_path("test").is_file()
    assert np.all(np.asarray(env.generator.bank.t_max) <= 1200.0)


def test_the_sourced_mission_takes_shastas_constants_and_a_far_depot():
    mission = get_mission("sourced")
    env, _ = swarmjax.make(scenarios="train", mission="sourced")
    assert env.config.v_in == 1.0  # SHaSTA's UGV search_speed, floor-m² per UGV-second
    # SHaSTA's UAV search_speed: 2 floor-metres of facade per second at the lightest payload's band.
    lightest = env.config.sweep_speed * env.config.sweep_band[0] / env.config.floor_height
    assert lightest == pytest.approx(2.0)
    assert np.all(np.asarray(env.generator.bank.t_max) == 600.0)
    city, _ = default_map()
    dist = street_distances(city)
    depot = int(env.city.depot)
    pool = np.asarray(env.city.bld_mask)
    assert depot != int(city.depot)
    assert abs(dist[depot][pool].mean() - mission.depot_distance_m) < abs(dist[int(city.depot)][pool].mean() - 620.0)
    assert np.asarray(env.generator.bank.depot).tolist() == [depot] * 30


def test_the_layout_rule_refuses_a_map_without_enough_suspects_near_any_node():
    city, _ = default_map()
    tight = dataclasses.replace(get_mission("sourced"), suspect_radius_m=1.0)
    with pytest.raises(SwarmjaxError, match="buildings within 1 m"):
        mission_layout(city, tight)


def test_every_mission_has_a_name_lookup_and_an_unknown_one_is_refused():
    names = [m.name for m in mission_family()]
    assert names[0] == "sourced" and len(set(names)) == len(names)
    assert all(get_mission(name).name == name for name in [*MISSIONS, *names])
    with pytest.raises(SwarmjaxError, match="unknown mission 'moon'"):
        get_mission("moon")
