"""The critical path summed over episodes: means per outcome, shares by platoon kind, failure causes."""

import numpy as np
import pytest

from swarmjax.env import EnvConfig
from swarmjax.env.types import FAILURE_CAUSES, LOST_TO_BOMB, LOST_TO_PATROL, SPLIT_NAMES, TIME_LIMIT, UGVS_LOST_BOMB
from swarmjax.study.critical_path import critical_path_markdown, critical_path_summary

CONFIG = EnvConfig()
U, P = CONFIG.n_uav, CONFIG.n_platoons


def episodes():
    """Four hand-made episodes: two rescues (a UAV detection, a UGV one), a bomb failure, a time-out."""
    lost = np.zeros((4, P), np.int32)
    lost[2, U:] = LOST_TO_BOMB
    lost[2, U + 1] = LOST_TO_PATROL
    lost[0, 0] = LOST_TO_PATROL  # a UAV platoon lost on a rescue counts among no UGV losses
    return {
        "success": np.array([True, True, False, False]),
        "time_s": np.array([100.0, 60.0, 80.0, 300.0]),
        "split_s": np.array([[20, 30, 40, 10, 0], [0, 0, 20, 40, 0], [10, 20, 50, 0, 0], [0, 0, 100, 150, 50.0]]),
        "detection_s": np.array([50.0, 60.0, 30.0, -1.0]),
        "detector": np.array([1, U, 0, -1]),
        "critical_platoon": np.array([U + 2, U, U, U + 3]),
        "failure_cause": np.array([0, 0, UGVS_LOST_BOMB, TIME_LIMIT]),
        "lost_to": lost,
    }


def test_the_summary_keeps_rescues_and_failures_apart():
    # Any leading shape: two seeds of two episodes read as the four.
    two_seeds = {name: v.reshape(2, 2, *v.shape[1:]) for name, v in episodes().items()}
    s = critical_path_summary(two_seeds, CONFIG)
    assert s["split_order"] == list(SPLIT_NAMES)
    ok, failed = s["successful"], s["failed"]
    assert ok["episodes"] == failed["episodes"] == 2
    assert ok["split_s"] == {"uav_flight": 10, "uav_sweep": 15, "ugv_drive": 30, "ugv_search": 25, "waiting": 0}
    assert sum(ok["split_s"].values()) == pytest.approx(ok["time_s"]) == 80.0
    assert ok["detection_s"] == 55.0 and failed["detection_s"] == 30.0  # only where the victim was located
    assert ok["detected_by"] == {"uav": 0.5, "ugv": 0.5, "none": 0.0}
    assert failed["detected_by"] == {"uav": 0.5, "ugv": 0.0, "none": 0.5}
    assert ok["critical_platoon"] == {"uav": 0.0, "ugv": 1.0, "none": 0.0}
    assert ok["ugv_platoons_lost"] == {"bomb": 0.0, "patrol": 0.0, "range": 0.0}
    assert failed["ugv_platoons_lost"] == {"bomb": 1.5, "patrol": 0.5, "range": 0.0}
    causes = s["failure_causes"]
    assert list(causes) == list(FAILURE_CAUSES[1:])
    assert causes["ugvs_lost_bomb"] == causes["time_limit"] == {"count": 1, "fraction": 0.5}
    assert causes["stuck"] == {"count": 0, "fraction": 0.0}


def test_a_policy_that_never_fails_has_an_empty_failed_group_and_a_report_row_for_rescues_only():
    rescues = {name: v[:2] for name, v in episodes().items()}
    s = critical_path_summary(rescues, CONFIG)
    assert s["failed"]["episodes"] == 0 and s["failed"]["split_s"] is None
    assert all(c == {"count": 0, "fraction": None} for c in s["failure_causes"].values())
    lines = critical_path_markdown({"greedy": s}, "fig_critical_path.png")
    assert any(line.startswith("| greedy, rescued | 2 | 10.0 | 15.0 | 30.0 | 25.0 | 0.0 | 50 % | 100 % |")
               for line in lines)
    assert not any("greedy, failed" in line for line in lines)
    assert "| greedy | 0 | 0 | 0 | 0 | 0 | 0 |" in lines and lines[-2] == "![critical path](fig_critical_path.png)"
