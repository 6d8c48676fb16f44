"""Figures compose: every plotting function returns its Figure, draws on axes it is given, and never
switches matplotlib's backend; an episode animates to a GIF."""

import inspect
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from swarmjax.bench.mdpso import TARGET_DESIGNS
from swarmjax.design import pareto, quadcopter
from swarmjax.env.render import Trajectory, animate, plot_replay
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.plot import plot_map
from swarmjax.maps.procedural import procedural_city
from swarmjax.study import ablations, critical_path, landscape, mission_map, nested_report, report, sensitivity
from swarmjax.study.drawing import plot_quadcopters
from swarmjax.train.curves import plot_curves

PACKAGE = Path(__file__).parent.parent / "swarmjax"


@pytest.fixture(scope="module")
def city():
    return procedural_city(2)


@pytest.fixture(scope="module")
def front():
    model = pareto.default_pareto()
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 6), np.linspace(0, 1, 6)), -1).reshape(-1, 2)
    return model, np.asarray(pareto.decode(model, grid))


def _trajectory(city) -> Trajectory:
    """A hand-made episode: two platoons, three decisions, one adversary of each kind."""
    c = city[0]
    a, n = 3, int(c.n_nodes)
    scenario = {
        "adv_type": np.array([1, 2, 3]), "adv_radius": np.full(a, 40.0),
        "patrol": np.asarray(c.node_xy)[np.arange(a * 3).reshape(a, 3) % n],
        "bld": np.arange(4), "bld_mask": np.array([True, True, True, False]), "goal": 1, "depot": 0,
    }  # fmt: skip
    routes = [[(0, [0, 1, 2]), (2, [2, 3])], [], [(1, [0, 4, 5])], []]
    return Trajectory(routes=routes, dead=np.array([False, False, True, False]), n_uav=2, scenario=scenario,
                      success=True, time_s=900.0, reward=1.3, survival=0.75, decisions=3, order=(0, 2, 0))


def _rows():
    return [
        {"seed": s, "update": u, "episodes": 4, "return": 0.1 * u, "episode_range_m": 5000.0 + u, "range_m": 5000.0,
         "episode_cruise_speed_mps": 20.0, "cruise_speed_mps": 20.0, "episode_search_speed": 0.5, "search_speed": 0.5}
        for s in range(2) for u in range(3)
    ]  # fmt: skip


def _evaluation(rate):
    ci = {"success_rate": [rate - 0.1, rate + 0.1], "reward_mean": [None, None]}
    return {"success_rate": rate, "reward_mean": 0.2, "survival_rate": 0.9, "completion_time_s": 800.0, "ci95": ci,
            "per_scenario_success": [rate, 1.0, 0.0]}  # fmt: skip


def _plots(city, front):
    """``name -> (function, args, panels)`` for every plotting function of the package."""
    model, talents = front
    designs = {"a": quadcopter.to_dict(TARGET_DESIGNS[0]), "b": quadcopter.to_dict(TARGET_DESIGNS[2])}
    evaluations = {"codesign": _evaluation(0.8), "fixed": _evaluation(0.6), "greedy": _evaluation(0.5)}
    history = [{"generation": g, "success_rate": [0.5, None], "reward_mean": [0.1, 0.2],
                "talents": talents[:2].tolist(), "feasible": [True, False]} for g in (1, 2)]  # fmt: skip
    best = {"talents": dict(zip(("search_speed", "cruise_speed_mps", "range_m"), talents[0].tolist()))}
    baselines = {"random": {"success_rate": 0.2}, "greedy": {"success_rate": 0.5}}
    return {
        "plot_pareto": (pareto.plot_pareto, (model, talents), 2),
        "plot_talent_space": (pareto.plot_talent_space, (None, 200, talents), 3),
        "plot_curves": (plot_curves, (_rows(), "title"), 4),
        "plot_map": (plot_map, city, 1),
        "plot_replay": (plot_replay, (city[0], _trajectory(city), "title"), 1),
        "plot_quadcopters": (plot_quadcopters, (designs,), 2),
        "plot_pareto_designs": (report.plot_pareto_designs, (model, talents, {"codesign": talents[0]}), 1),
        "plot_test_results": (report.plot_test_results, (evaluations,), len(report.TEST_PANELS)),
        "plot_test_scenarios": (report.plot_test_scenarios, (evaluations, [1]), 1),
        "plot_mdpso": (report.plot_mdpso, ({"codesign": {"history": [1.0, 0.1, float("inf")]}},), 1),
        "plot_fitness": (nested_report.plot_fitness, (history,), 2),
        "plot_designs": (nested_report.plot_designs, (history, best), 1),
        "plot_throughput": (nested_report.plot_throughput, ([{"population": p, "steps_per_s": 10.0 * p,
                                                             "designs_per_hour": p} for p in (1, 2)],), 2),
        "plot_compare": (nested_report.plot_compare, (evaluations["greedy"], {"equal": {
            "codesign": evaluations["codesign"], "fixed": evaluations["fixed"], "baselines": baselines}}), 1),
        "plot_ablations": (ablations.plot_ablations, ({"base": evaluations["codesign"]},), 1),
        "plot_sensitivity": (sensitivity.plot_sensitivity, (_sensitivity(talents),), 1),
        "plot_critical_path": (critical_path.plot_critical_path, (_critical_paths(),), 2),
        "plot_mission_map": (mission_map.plot_mission_map,
                             ({"missions": [_mission_row("a", None), _mission_row("b", 0.0)]},), 1),
        "plot_landscape": (landscape.plot_landscape, (_landscape(), np.array([[0.5, 0.5], [0.8, 0.3]])), 1),
    }  # fmt: skip


def _landscape():
    """A 2 x 2 lattice and one 5 km point, the oracle at a corner."""
    def point(name, kind, y, rate):
        return {"name": name, "set": kind, "y": y, "success": rate}

    points = [point(f"grid {i},{j}", "surface", [float(i), float(j)], 0.6 + 0.1 * i + 0.05 * j)
              for i in (0, 1) for j in (0, 1)] + [point("5 km 0", "along_5km_curve", [0.7, 1.0], 0.7)]
    return {"mission": "sourced/uav1", "points": points, "oracle": points[3], "best_5km": points[4],
            "headroom": {"difference": 0.15, "ci95": [0.05, 0.25]},
            "config": {"grid": 2, "range_m": 5000.0, "pareto_model": None}}  # fmt: skip


def _mission_row(name, low):
    """A row of the map of missions; ``low`` ``None`` for an interval that could not be formed."""
    return {"mission": name, "spread": 0.02, "spread_ci95": [low, 0.05], "range_gain": 0.0,
            "range_gain_ci95": [0.0, 0.0]}  # fmt: skip


def _critical_paths():
    """Two policies' critical paths: one with rescues and failures, one that never fails."""
    from swarmjax.env import EnvConfig

    n, p = 3, EnvConfig().n_platoons
    out = {"success": np.array([True, True, False]), "time_s": np.array([100.0, 80.0, 120.0]),
           "split_s": np.array([[20, 30, 40, 10, 0], [0, 0, 50, 30, 0], [30, 30, 60, 0, 0.0]]),
           "detection_s": np.array([50.0, 80.0, 60.0]), "detector": np.array([0, 4, 1]),
           "critical_platoon": np.array([0, 4, 5]), "failure_cause": np.array([0, 0, 1]),
           "lost_to": np.zeros((n, p), np.int32)}  # fmt: skip
    never_fails = {name: v[:2] for name, v in out.items()}
    config = EnvConfig()
    return {"greedy": critical_path.critical_path_summary(out, config),
            "fixed": critical_path.critical_path_summary(never_fails, config)}  # fmt: skip


def _sensitivity(talents):
    def point(t, rate):
        return {"talents": dict(zip(("search_speed", "cruise_speed_mps", "range_m"), t)), "success": rate,
                "ci95": [rate - 0.05, rate + 0.05]}  # fmt: skip

    return {"range_m": 5000.0, "long_range_m": 15000.0, "range_15km_minus_5km": 0.02, "ci95": [0.0, 0.04],
            "along_5km_curve": [point(t, 0.8) for t in talents[:2].tolist()], "along_5km_spread": 0.0,
            "along_5km_spread_ci95": [0.0, 0.1],
            "at_long_range": [point(t, 0.82) for t in talents[:2].tolist()]}  # fmt: skip


def test_every_plotting_function_is_covered_here(city, front):
    defined = {
        name for path in PACKAGE.rglob("*.py") for name in re.findall(r"^def (plot_\w+)\(", path.read_text(), re.M)
    }
    assert defined == set(_plots(city, front))


def test_each_returns_its_figure_and_draws_on_given_axes(city, front):
    for name, (fn, args, n) in _plots(city, front).items():
        own = fn(*args)
        assert isinstance(own, Figure) and own.axes, name
        host = Figure()
        kinds = ["3d" if name == "plot_pareto" and i == 1 else None for i in range(n)]
        axes = [host.add_subplot(1, n, i + 1, projection=k) for i, k in enumerate(kinds)]
        assert fn(*args, ax=axes if n > 1 else axes[0]) is host, name
        assert all(ax.has_data() or ax.get_title() for ax in axes), name
        assert "ax" in inspect.signature(fn).parameters


def test_wrong_axes_are_refused(front):
    with pytest.raises(SwarmjaxError, match="3 panel"):
        pareto.plot_talent_space(None, 50, ax=Figure().add_subplot())
    fig = Figure()
    with pytest.raises(SwarmjaxError, match="3-D"):
        pareto.plot_pareto(*front, ax=[fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)])


def test_the_package_never_switches_the_backend():
    assert not [p for p in PACKAGE.rglob("*.py") if "matplotlib.use(" in p.read_text()]


def test_an_episode_animates_to_a_gif_frame_by_decision(city, tmp_path):
    path = tmp_path / "episode.gif"
    assert animate(path, city[0], _trajectory(city), "title") == "episode.gif"
    with Image.open(path) as gif:
        # The start and each decision; the last frame is drawn twice, which Pillow stores as one held longer.
        assert gif.format == "GIF" and gif.n_frames == 1 + 3
        gif.seek(3)
        assert gif.info["duration"] == 2 * 1000 / 2.0
    with pytest.raises(SwarmjaxError, match=".gif or an .mp4"):
        animate(tmp_path / "episode.avi", city[0], _trajectory(city))
