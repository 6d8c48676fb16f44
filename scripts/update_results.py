"""Rebuild ``docs/results.md`` and ``docs/benchmarks.md`` from run outputs, so a re-run refreshes them.

Each input is a study folder holding ``report.json`` (``swarmjax codesign`` or ``swarmjax nested``)
or a file that ``swarmjax bench NAME --json`` printed. Every row of the two tables names the command
that made it (rebuilt from what the output records) and the machine it ran on::

    swarmjax codesign --preset quick --out runs/quick
    swarmjax bench train --json > runs/bench_train.json
    python scripts/update_results.py runs/quick runs/bench_train.json

A folder holding ``missions.json`` (``swarmjax missions``) gives the map of missions, a second table
in ``docs/results.md``; a folder holding ``landscape.json`` (``swarmjax landscape``) a row of a third,
with the regret of any study given beside it that was compared with it (``codesign --landscape``).
A page given no input of its kind is left as it is (a missing one is written with its table's
header and no rows). Nothing here runs a study or a benchmark: the numbers are the outputs'.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parent.parent / "docs"

RESULTS_HEADER = (
    "| study | co-design success [95 % CI] | fixed design [95 % CI] | co-design minus fixed | greedy | random "
    "| learned talents | details | time | machine | command |"
)
BENCH_HEADER = "| benchmark | result | machine | command |"
MISSIONS_HEADER = (
    "| mission | axis | what changes | greedy success, 5 km | spread along the 5 km curve [95 % CI] "
    "| 15 km minus 5 km [95 % CI] | critical path (successes) |"
)
LANDSCAPE_HEADER = (
    "| mission | points x seeds | trained success over the points | oracle: test success [95 % CI] "
    "| best 5 km point | headroom [95 % CI] "
    "| co-design regret [95 % CI] | co-design minus best 5 km point | time | machine | command |"
)
#: Written before the map of missions was run (commit 56e1159 froze the missions it measures).
MISSIONS_INTRO = """## Map of missions: where the body can matter

Before any training: for each mission of `swarmjax.scenario.missions.mission_family()` (the `sourced`
mission and one axis changed at a time), the greedy commander flies the sensitivity stage's talent
points on the mission's 30 training scenarios, every point on the same 500 episodes. What it
compares, fixed before it ran: per mission, the spread of success along the 5 km Pareto curve (5
points, best minus worst) and the success at 15 km minus 5 km with search and cruise held, each
with a 95 % stratified bootstrap interval over the training scenarios and their paired episodes.
The body *matters* on a mission where either number is at least 0.05 with its interval above 0;
the mission where it matters most is the one with the largest spread (`most_body_sensitive`), the
mission a trained landscape is checked on next. The missions' calibration was committed in 56e1159
before any episode ran on them."""


LANDSCAPE_INTRO = """## Trained design landscape and the talent head against its oracle

What it compares, fixed before any training on it: `swarmjax landscape --preset quick --grid 4
--seeds 2` trains every point of a 4 x 4 lattice of the decoder square and the 5 points along the 5
km curve as a fixed design with the quick study's budget (262,144 decisions per seed), 2 seeds each,
on the mission the map of missions picked by its rule fixed in code (`most_body_sensitive`, the
largest greedy spread: `sourced/uav1`) and on the default mission. The oracle and the best 5 km
point are picked on 250 training-scenario episodes per seed, then scored on 250 test episodes per
seed with the co-design study's test keys. *Headroom* is the oracle's test success minus the best
5 km point's (paired over seeds, scenarios and episodes); it exists where it is at least 0.05 with
its 95 % interval above 0. Where it exists, the talent head passes if co-design's *regret* (oracle
minus co-design, paired over the common seeds) is at most 0.02 and co-design minus the study's
fixed design (5 seeds, 250 test episodes each, `swarmjax codesign --preset quick --seeds 5
--landscape DIR`) has its 95 % interval above 0. Where it does not exist, the landscape cannot test
the talent head, and the result says so."""

def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f} %"


def _interval(pair: Any) -> str:
    if not isinstance(pair, (list, tuple)) or len(pair) != 2 or None in pair:
        return "n/a"
    return f"[{100 * pair[0]:.1f}, {100 * pair[1]:.1f}]"


#: The mark of an interval that is a Student-t interval over training seeds: the ``ci95`` of a report
#: whose evaluations hold no ``ci95_seeds`` beside it.
OVER_SEEDS = " (t over seeds)"


def _success(result: dict | None) -> str:
    """``74.0 % [69.1, 80.8]`` of one evaluation (``success_rate`` and its ``ci95``)."""
    if not result:
        return "n/a"
    mark = "" if "ci95_seeds" in result else OVER_SEEDS
    return f"{_pct(result.get('success_rate'))} {_interval(result.get('ci95', {}).get('success_rate'))}{mark}"


def _value(v: Any) -> str:
    """Any JSON value as a short table cell (numbers to 3 significant digits, dicts as ``k: v``)."""
    if isinstance(v, bool) or v is None:
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_value(x)}" for k, x in v.items())
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v).replace("|", "/")


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "n/a"
    if seconds >= 3600:
        return f"{seconds / 3600:.2f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def _flags(config: dict, flags: dict[str, str], defaults: dict[str, Any]) -> list[str]:
    """``--flag value`` for each config field that a command line sets (skipping its default)."""
    out = []
    for field, flag in flags.items():
        value = config.get(field)
        if value is not None and value != defaults.get(field):
            out += [flag, ",".join(map(str, value)) if isinstance(value, list) else str(value)]
    return out


def study_command(report: dict, folder: Path) -> str:
    """The ``swarmjax codesign`` or ``swarmjax nested`` command line that a report's config records."""
    config = report.get("config", {})
    if "nested" in report:
        fields = ("preset", "map_path", "optimizer", "population", "generations", "steps", "fitness_episodes", "seeds")
        fields += ("episodes", "throughput", "seed", "devices")
        flags = {f: "--" + f.replace("_path", "").replace("_", "-") for f in fields}
        args = ["swarmjax", "nested", *_flags(config, flags, {})]
        args += ["--compare"] if report.get("comparison") else []
    else:
        fields = {f: "--" + f.replace("_path", "") for f in ("preset", "map_path", "seeds", "episodes", "steps")}
        fields.update(seed="--seed", devices="--devices", mission="--mission")
        args = ["swarmjax", "codesign", *_flags(config, fields, {"seed": 0, "devices": 1, "mission": "rebuilt"})]
        for name, value in config.get("overrides") or ():
            args += ["--set", f"{name}={value}"]
        if "landscape" in report:
            args += ["--landscape", report["landscape"]["folder"]]
    return shlex.join([*args, "--out", str(folder)])


def landscape_command(summary: dict, folder: Path) -> str:
    """The ``swarmjax landscape`` command line that a ``landscape.json`` records."""
    fields = {f: "--" + f.replace("_path", "").replace("_", "-") for f in (
        "preset", "map_path", "mission", "grid", "seeds", "episodes", "selection_episodes", "steps", "seed",
        "pareto_model")}  # fmt: skip
    fields["curve_points"] = "--points"
    defaults = {"mission": "rebuilt", "grid": 4, "seeds": 2, "episodes": 250, "selection_episodes": 250, "seed": 0,
                "curve_points": 5}  # fmt: skip
    args = ["swarmjax", "landscape", *_flags(summary["config"], fields, defaults)]
    for name, value in summary["config"].get("overrides") or ():
        args += ["--set", f"{name}={value}"]
    return shlex.join([*args, "--out", str(folder)])


def _difference(d: dict | None) -> str:
    if not d:
        return "not compared"
    lo, hi = d["ci95"]
    return f"{d['difference']:+.3f} [{lo:+.3f}, {hi:+.3f}] ({d.get('seeds_compared', d.get('seeds'))} seeds)"


def landscape_row(summary: dict, folder: Path, studies: list[tuple[dict, Path]]) -> str:
    """One row per landscape, with the first study given that was compared with it."""
    compared = next((r for r, _ in studies if Path(r.get("landscape", {}).get("folder", "")).resolve()
                     == folder.resolve()), {})  # fmt: skip
    o, b = summary["oracle"], summary["best_5km"]
    cfg = summary["config"]
    def point(p: dict) -> str:
        lo, hi = p["ci95"]
        return f"{p['name']} (y {p['y'][0]:.2f}, {p['y'][1]:.2f}): {p['success']:.3f} [{lo:.3f}, {hi:.3f}]"

    rates = [p["success"] for p in summary["points"]]
    cells = [
        f"`{summary['mission']}`",
        f"{len(summary['points'])} x {cfg['seeds']}",
        f"{min(rates):.3f} to {max(rates):.3f}",
        point(o),
        point(b),
        _difference(summary["headroom"]),
        _difference(compared.get("regret")),
        _difference(compared.get("codesign_minus_best_5km")),
        _duration(sum(summary.get("timings_s", {}).values()) or None),
        summary.get("device", {}).get("summary", "n/a"),
        f"`{landscape_command(summary, folder)}`",
    ]
    return "| " + " | ".join(cells) + " |"


def landscapes_section(landscapes: list[tuple[dict, Path]], studies: list[tuple[dict, Path]]) -> str:
    rule = "|" + "---|" * LANDSCAPE_HEADER.count(" | ") + "---|"
    rows = [landscape_row(summary, folder, studies) for summary, folder in landscapes]
    figure = "![the trained landscape](img/landscape.png)"
    note = ("Intervals of points are over seeds, test scenarios and episodes; differences are paired (the "
            "co-design study's seeds that the landscape also has). The oracle and the best 5 km point are "
            "picked on training-scenario episodes.")
    return "\n".join([LANDSCAPE_INTRO, "", LANDSCAPE_HEADER, rule, *rows, "", note, "", figure, ""])


def _comparison(report: dict) -> str:
    """The paired co-design minus fixed difference where the report has one (its interval over seeds,
    scenarios and episodes, and the one over seeds alone), else the two rates'."""
    c = report.get("comparison")
    if isinstance(c, dict) and "codesign_minus_fixed" in c:
        seeds = f", {c['seeds']} seeds" if "seeds" in c else ""
        beside = f" (seeds alone {_interval(c['ci95_seeds'])})" if "ci95_seeds" in c else OVER_SEEDS
        return f"{100 * c['codesign_minus_fixed']:+.1f} points {_interval(c.get('ci95'))}{beside}{seeds}"
    codesign, fixed = report.get("codesign"), report.get("fixed")
    if codesign and fixed:
        return f"{100 * (codesign['success_rate'] - fixed['success_rate']):+.1f} points"
    return "n/a"


def _talents(t: dict) -> str:
    """``0.49 / 25.7 m/s / 16.2 km``: search speed, cruise speed and range."""
    if not {"search_speed", "cruise_speed_mps", "range_m"} <= set(t):
        return _value(t)
    return f"{t['search_speed']:.2f} / {t['cruise_speed_mps']:.1f} m/s / {t['range_m'] / 1000:.1f} km"


def _details(report: dict) -> str:
    """The optional parts of a report, each named and short: the fixed design chosen and from how
    many candidates, the sensitivity to range, the decisions per episode."""
    parts = []
    selection = (report.get("fixed") or {}).get("selection")
    if selection:
        scores = ", ".join(f"{s:.3f}" for s in selection["scores"])
        parts.append(
            f"fixed design {_talents(selection['talents'])}, candidate {selection['chosen']} of "
            f"{len(selection['candidates'])} (greedy success {scores})"
        )
    sens = report.get("sensitivity")
    if sens:
        lo, hi = sens["ci95"]
        span = "n/a" if lo is None else f"[{lo:+.3f}, {hi:+.3f}]"
        spread_lo, spread_hi = sens.get("along_5km_spread_ci95") or (None, None)
        spread_span = "" if spread_lo is None else f" [{spread_lo:.3f}, {spread_hi:.3f}]"
        parts.append(
            f"greedy success {sens['long_range_m'] / 1000:g} km minus {sens['range_m'] / 1000:g} km "
            f"{sens['range_15km_minus_5km']:+.3f} {span}, spread along the curve "
            f"{sens['along_5km_spread']:.3f}{spread_span}"
        )
    decisions = report.get("decisions_per_episode")
    if decisions:
        parts.append("decisions per episode " + " / ".join(f"{k} {v:.1f}" for k, v in decisions.items()))
    return "; ".join(parts) or "-"


def study_row(report: dict, folder: Path) -> str:
    machine = report.get("device", {}).get("summary", "n/a")
    time_s = report.get("timings_s", {}).get("total")
    if "nested" in report:
        cells = [
            f"nested `{folder.name}`", _success(report["nested"]), "-", "-", "-", "-",
            _talents(report.get("talents", {})), _details(report), _duration(time_s),
        ]  # fmt: skip
    else:
        baselines = report.get("baselines", {})
        cells = [
            f"co-design `{folder.name}`", _success(report.get("codesign")), _success(report.get("fixed")),
            _comparison(report), _success(baselines.get("greedy")), _success(baselines.get("random")),
            _talents(report.get("talents", {})), _details(report), _duration(time_s),
        ]  # fmt: skip
    return "| " + " | ".join([*cells, machine, f"`{study_command(report, folder)}`"]) + " |"


def bench_name(result: dict) -> str:
    """Which ``swarmjax bench`` printed ``result``, from the keys only that benchmark writes."""
    for name, key in (("train", "swarmjax_steps_per_s"), ("env", "best_batch"), ("nsga2", "problems")):
        if key in result:
            return name
    if "error_swarmjax_median" in result:
        return "mdpso"
    raise ValueError("not the output of swarmjax bench --json")


def bench_command(result: dict) -> str:
    """``swarmjax bench NAME --json`` with the options its output records."""
    name = bench_name(result)
    if "command" in result:
        return result["command"]
    args = ["swarmjax", "bench", name, "--json"]
    if name == "train":
        args += ["--preset", str(result["preset"]), "--rounds", str(result["rounds"])]
        multi = [k for k in result if k.startswith("codesign_") and k.endswith("_devices_steps_per_s")]
        args += ["--devices", multi[0].split("_")[1]] if multi else []
    elif name == "nsga2":
        budget = result.get("budget", {})
        args += ["--problems", ",".join(result["problems"])]
        args += [f"--{k}={budget[k]}" for k in ("runs", "pop", "gens", "seed") if k in budget]
    return shlex.join(args)


def _on_devices(row: dict, result: dict) -> str:
    """How many devices an env row split its batch over (older outputs say it for the whole run)."""
    n = row.get("devices", result.get("devices", 1))
    return f" over {n} devices" if n > 1 else " on one device"


def bench_summary(result: dict) -> str:
    name = bench_name(result)
    if name == "train":
        text = f"{result['swarmjax_steps_per_s']:,.0f} training decisions/s"
        if result.get("fraction_of_peak") is not None:
            text += (
                f", {result['flops_per_step'] / 1e6:,.1f} MFLOP each: {result['fraction_of_peak']:.0%} of the "
                f"{result['peak_flops'] / 1e9:,.0f} GFLOP/s matmul peak (gradients alone "
                f"{result['gradient_fraction_of_peak']:.0%})"
            )
        labels = (
            ("speedup_best_vs_best", "SB3 with the same encoders, each at its best"),
            ("speedup_one_device", "SB3, one device"),
            ("speedup_vs_mlp", "SB3's MLP"),
        )
        for key, label in labels:
            if result.get(key) is not None:
                low, high = result.get(f"{key}_range") or (None, None)
                spread = f" (rounds {low:.1f}-{high:.1f}x)" if low is not None else ""
                text += f"; {result[key]:.1f}x {label}{spread}"
        return text
    if name == "env":
        best = max(result["rows"], key=lambda row: row["steps_per_s"])
        return (
            f"{best['steps_per_s']:,.0f} decisions/s at batch {result['best_batch']}{_on_devices(best, result)} "
            f"on `{result.get('map')}`, "
            f"{result['speedup']:.0f}x the sequential Gymnasium loop"
        )
    if name == "nsga2":
        rows = [
            f"{problem}: {r['speedup']:.1f}x pymoo ({r['speedup_compiled']:.0f}x compiled), "
            f"hypervolume ratio {r['hv_ratio']:.3f}"
            for problem, r in result["problems"].items()
        ]
        return "; ".join(rows)
    return (
        f"median error {result['error_swarmjax_median']:.3g} (evosax {result['error_evosax_median']:.3g}), "
        f"better on {_pct(result['swarmjax_better_share'])} of targets, recovered {_pct(result['recovered_share'])}"
    )


def bench_row(result: dict) -> str:
    machine = result.get("device", {}).get("summary", "n/a")
    return f"| {bench_name(result)} | {bench_summary(result)} | {machine} | `{bench_command(result)}` |"


STAGES_HEADER = "| stage | seconds | of which compiling |"


def stages_section(report: dict, folder: Path) -> str:
    """A co-design study's stages with their seconds and the part spent compiling (``compile_s``)."""
    compiling = report.get("compile_s") or {}
    config = report.get("config", {})
    command = f"SWARMJAX_CACHE_DIR=off swarmjax codesign --preset {config.get('preset', 'quick')} --out {folder}"
    rows = [
        f"| {stage} | {seconds:.1f} | {'n/a' if compiling.get(stage) is None else f'{compiling[stage]:.1f}'} |"
        for stage, seconds in report["timings_s"].items()
    ]
    rule = "|" + "---|" * STAGES_HEADER.count(" | ") + "---|"
    intro = (
        f"The main job's stages (`{command}`, a cold start: no compilation cache), on "
        f"{report.get('device', {}).get('summary', 'n/a')}; compiling is tracing, lowering and XLA's "
        "compilation (`report.json`'s `compile_s`)."
    )
    return "\n".join(["", "## The main job, stage by stage", "", intro, "", STAGES_HEADER, rule, *rows, ""])


def page(title: str, intro: str, header: str, rows: list[str], rebuilt_by: str) -> str:
    rule = "|" + "---|" * header.count(" | ") + "---|"
    empty = [] if rows else ["", "No output given: the table fills when this script is run on some."]
    return "\n".join([f"# {title}", "", intro, "", f"Rebuilt by `{rebuilt_by}`.", "", header, rule, *rows, *empty, ""])


def _split(split: dict | None) -> str:
    """A critical-path split in seconds as ``name s`` parts (``n/a`` without one)."""
    if not split:
        return "n/a"
    return ", ".join(f"{name.replace('_', ' ')} {seconds:.0f} s" for name, seconds in split.items())


def mission_rows(result: dict) -> list[str]:
    """One row per mission of a ``missions.json``."""
    rows = []
    for r in result["missions"]:
        lo, hi = r["spread_ci95"]
        glo, ghi = r["range_gain_ci95"]
        critical = ((r.get("critical_path") or {}).get("successful") or {}).get("split_s")
        rows.append(
            f"| `{r['mission']}` | {r['axis']} | {r['summary']} | {r['greedy_success_5km']:.3f} "
            f"| {r['spread']:.3f} [{lo:.3f}, {hi:.3f}] | {r['range_gain']:+.3f} [{glo:+.3f}, {ghi:+.3f}] "
            f"| {_split(critical)} |"
        )
    return rows


def missions_section(result: dict) -> str:
    rule = "|" + "---|" * MISSIONS_HEADER.count(" | ") + "---|"
    matters = ", ".join(f"`{m}`" for m in result["where_the_body_matters"]) or "none of the family"
    summary = (
        f"The body matters (a number >= 0.05 with its interval above 0) on: {matters}. Largest spread: "
        f"`{result['most_sensitive']}`. Command: `{result.get('command', 'swarmjax missions')}`; "
        f"{result['episodes']} episodes per point; {_duration(result.get('elapsed_s'))} on "
        f"{result.get('device', {}).get('summary', 'n/a')}."
    )
    figure = "![the map of missions](img/missions.png)"
    return "\n".join([MISSIONS_INTRO, "", MISSIONS_HEADER, rule, *mission_rows(result), "", summary, "", figure, ""])


def read_inputs(paths: list[Path]) -> tuple[list[tuple[dict, Path]], list[dict], list[dict], list[tuple[dict, Path]]]:
    """``(studies, benchmarks, mission maps, landscapes)``: each study folder's ``report.json``, each
    bench output, each ``missions.json`` folder's map and each ``landscape.json`` folder's landscape."""
    studies, benches, maps, landscapes = [], [], [], []
    for path in paths:
        if path.is_dir() and (path / "missions.json").is_file():
            maps.append(json.loads((path / "missions.json").read_text()))
        elif path.is_dir() and (path / "landscape.json").is_file():
            landscapes.append((json.loads((path / "landscape.json").read_text()), path))
        elif path.is_dir():
            studies.append((json.loads((path / "report.json").read_text()), path))
        else:
            result = json.loads(path.read_text())
            bench_name(result)  # not a bench output: refused here, by name
            benches.append(result)
    return studies, benches, maps, landscapes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("inputs", nargs="*", type=Path, help="study folders (report.json) and bench --json files")
    parser.add_argument("--docs", type=Path, default=DOCS, help="folder of results.md and benchmarks.md")
    parser.add_argument(
        "--stages", type=Path, help="a co-design study folder whose stage timings go into benchmarks.md"
    )
    args = parser.parse_args(argv)
    try:
        studies, benches, maps, landscapes = read_inputs(args.inputs)
        stages = None if args.stages is None else json.loads((args.stages / "report.json").read_text())
    except (OSError, ValueError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    stages_flag = [] if args.stages is None else ["--stages", str(args.stages)]
    rebuilt_by = shlex.join(["python", "scripts/update_results.py", *map(str, args.inputs), *stages_flag])
    results = page(
        "Results",
        "One row per study: test-bank success rates with their 95 % intervals, a stratified bootstrap over "
        "training seeds, test scenarios and episodes; the greedy commander's sensitivity to the design with "
        "95 % intervals over the training scenarios and their episodes (`swarmjax/study/intervals.py`). An "
        f"interval marked{OVER_SEEDS} is a Student-t interval over the training seeds' means, from a report "
        "that holds no other.",
        RESULTS_HEADER,
        [study_row(report, folder) for report, folder in studies],
        rebuilt_by,
    )
    benchmarks = page(
        "Benchmarks",
        "One row per `swarmjax bench` run, each against its baseline in the same process.",
        BENCH_HEADER,
        [bench_row(result) for result in benches],
        rebuilt_by,
    )
    if stages is not None:
        benchmarks += stages_section(stages, args.stages)
    results += "".join("\n" + missions_section(m) for m in maps)
    if landscapes:
        results += "\n" + landscapes_section(landscapes, studies)
    args.docs.mkdir(parents=True, exist_ok=True)
    pages = (
        ("results.md", results, studies or maps or landscapes), ("benchmarks.md", benchmarks, benches or stages)
    )
    for name, text, given in pages:
        if given or not (args.docs / name).exists():
            (args.docs / name).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
