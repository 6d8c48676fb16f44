"""``swarmjax bench env --profile``: every part of a decision is timed, on the mission's own states."""

from swarmjax.bench.env import STEP_PARTS, profile
from swarmjax.env import EnvConfig
from swarmjax.maps import default_map


def test_the_profile_times_each_part_of_a_decision_and_splits_the_step_into_them():
    city, _ = default_map()
    result = profile(city, EnvConfig(), batch=4, repeat=1, warm_steps=2)
    us = result["us_per_env"]
    assert set(us) == {"step", "action_masks", "observation", "scenario_draw", "reset", "tick_loop_and_order"}
    assert all(us[name] > 0 for name in ("step", "action_masks", "observation", "scenario_draw", "reset"))
    assert us["tick_loop_and_order"] == us["step"] - us["action_masks"] - us["observation"]
    shares = result["share_of_step"]
    assert set(shares) == set(STEP_PARTS) and abs(sum(shares.values()) - 1.0) < 1e-9
