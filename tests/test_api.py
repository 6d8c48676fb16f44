"""The top-level API as a user calls it: the documented ten-line script, ``make``'s choices and errors.

(``make``'s training bank, resized and with fresh victims, is what ``swarmjax train`` flies: see
``test_cli_train.py``.)"""

import re
from pathlib import Path

import jax
import numpy as np
import pytest

import swarmjax
from swarmjax.env import greedy_policy
from swarmjax.errors import SwarmjaxError
from swarmjax.maps.procedural import procedural_city
from swarmjax.scenario.generator import ScenarioSampler

ROOT = Path(__file__).parent.parent


def _first_python_block(path: Path) -> str:
    return re.search(r"```python\n(.*?)```", path.read_text(), re.S).group(1)


def test_the_documented_user_script_runs(capsys):
    script = _first_python_block(ROOT / "README.md")
    assert script == _first_python_block(ROOT / "docs" / "api.md")  # the README shows what docs/api.md does
    assert len(script.strip().splitlines()) <= 10 and "4096" in script
    exec(compile(script, "README.md", "exec"), {})
    rate = float(re.fullmatch(r"greedy success rate: ([\d.]+)%\n", capsys.readouterr().out).group(1))
    assert 0 < rate < 100


def test_make_picks_map_scenarios_and_config():
    city, _ = procedural_city(2)
    env, params = swarmjax.make(city, "sample", hit_prob=0.05)
    assert isinstance(env.generator, ScenarioSampler) and env.config.hit_prob == 0.05
    np.testing.assert_array_equal(params.talents, env.default_params().talents)
    # A sampled scenario per episode: the rollout's shapes, traced without compiling the simulator.
    out = jax.eval_shape(lambda k: swarmjax.rollout(env, greedy_policy, k, 5, params=params), jax.random.key(0))
    scalars = ("success", "reward", "survival", "time_s", "decisions", "detection_s", "detector", "finisher",
               "critical_platoon", "failure_cause")
    assert {name: x.shape for name, x in out.items()} == {
        **dict.fromkeys(scalars, (5,)), "split_s": (5, 5), "lost_to": (5, env.config.n_platoons)
    }


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"scenarios": "eval"}, "unknown scenarios"),
        ({"n_drones": 3}, "unknown EnvConfig field"),
        ({"n_bld": 0}, "n_bld"),
        ({"scenarios": "sample", "size": 5}, "has none"),
        ({"map": "atlantis"}, "atlantis"),
    ],
)
def test_make_rejects_bad_input(kwargs, words):
    with pytest.raises(SwarmjaxError, match=words):
        swarmjax.make(**{"map": procedural_city(2)[0], **kwargs})


def test_top_level_names_resolve_lazily():
    assert swarmjax.decode is swarmjax.design.pareto.decode and swarmjax.finalize.__module__ == "swarmjax.design.mdpso"
    assert {"make", "rollout", "load_policy", "default_pareto", "decode", "finalize"} <= set(dir(swarmjax))
    with pytest.raises(AttributeError):
        swarmjax.nonexistent  # noqa: B018


def test_a_map_file_is_opened_once_however_many_set_ups_name_it(tmp_path, monkeypatch):
    """What a study does: check the map up front, then set up each stage's environment from its
    path. The file is read once; a rewritten file is read again."""
    import swarmjax.maps
    from swarmjax.maps import open_map, save_map

    loads = []
    load_map = swarmjax.maps.load_map
    monkeypatch.setattr(swarmjax.maps, "load_map", lambda path: loads.append(path) or load_map(path))
    path = tmp_path / "city.npz"
    save_map(path, *procedural_city(2))
    city, _ = open_map(str(path))
    for _ in range(2):
        env, _ = swarmjax.make(path, "sample")
        assert env.city is city
    assert open_map(tmp_path / "." / "city.npz")[0] is city and len(loads) == 1
    save_map(path, *procedural_city(3))
    assert open_map(path)[0] is not city and len(loads) == 2
