"""The co-design study's report: ``report.json`` (SPEC section 7 keys), ``report.md`` and figures."""

from __future__ import annotations

import dataclasses
import math
import platform
from pathlib import Path
from typing import Any

import numpy as np

from swarmjax.env.types import TALENT_NAMES
from swarmjax.errors import SwarmjaxError
from swarmjax.figures import panels, save_png
from swarmjax.io import write_json, write_text
from swarmjax.study import paper
from swarmjax.study.critical_path import critical_path_markdown, plot_critical_path
from swarmjax.study.evaluate import paired_difference
from swarmjax.study.intervals import StratifiedBootstrap, read_outcomes
from swarmjax.study.stages import BOOKKEEPING

#: Test metrics drawn in the results figure (paper Fig. 9): key, label.
TEST_PANELS = (
    ("reward_mean", "reward"),
    ("survival_rate", "survival rate"),
    ("completion_time_s", "completion time [s] (successes)"),
    ("success_rate", "success rate"),
)
POLICY_COLORS = {"codesign": "tab:green", "fixed": "tab:orange", "greedy": "tab:blue", "random": "0.6"}


def talent_plane(model, band_label: str, ax=None):
    """``(fig, ax)``: the search-cruise plane (on ``ax`` if given) with a Pareto model's Q05-Q95
    cruise band drawn."""
    import jax

    from swarmjax.design.pareto import cruise_band, talent_bounds

    fig, ax = panels(ax, figsize=(7, 5))
    lo, hi = (np.asarray(a) for a in talent_bounds(model))
    s = np.linspace(lo[0], hi[0], 200)
    q05, q95 = (np.asarray(a) for a in jax.jit(cruise_band)(model, s.astype(np.float32)))
    ax.fill_between(s, q05, q95, color="tab:blue", alpha=0.12, label=band_label)
    ax.plot(s, q05, color="tab:blue", lw=1)
    ax.plot(s, q95, color="tab:blue", lw=1)
    return fig, ax


def finish_talent_plane(fig, ax, colored, color_label: str, title: str):
    """Axis labels, legend and a colour bar for the ``colored`` scatter; returns ``fig``."""
    fig.colorbar(colored, ax=ax, label=color_label)
    ax.set_xlabel("search speed [0-1]")
    ax.set_ylabel("cruise speed [m/s]")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def plot_pareto_designs(model, front: np.ndarray, designs: dict[str, np.ndarray], *, ax=None):
    """The talent front in the search-cruise plane, coloured by range, with the Q05/Q95 bounds of
    cruise speed and the studied designs marked (paper Fig. 7)."""
    fig, ax = talent_plane(model, "Q05-Q95 of cruise speed", ax)
    sc = ax.scatter(front[:, 0], front[:, 1], c=front[:, 2] / 1000, cmap="viridis", s=14, label="Pareto points")
    for name, t in designs.items():
        ax.scatter([t[0]], [t[1]], marker="*", s=320, c=POLICY_COLORS.get(name, "k"), edgecolors="k", zorder=5,
                   label=f"{name}: {t[2] / 1000:.2f} km")
    return finish_talent_plane(fig, ax, sc, "flight range [km]", "Talent Pareto front and the two designs")


def plot_test_results(evaluations: dict[str, dict], *, ax=None):
    """Bars with 95 % intervals (bootstrap over seeds, test scenarios and episodes) for each policy
    and metric (paper Fig. 9)."""
    fig, axes = panels(ax, 1, len(TEST_PANELS), figsize=(14, 3.6))
    names = [n for n in ("codesign", "fixed", "greedy", "random") if n in evaluations]
    for ax, (key, label) in zip(axes, TEST_PANELS):
        values = [evaluations[n].get(key) for n in names]
        heights = [v if v is not None else 0.0 for v in values]
        errors = interval_errors([evaluations[n] for n in names], key)
        ax.bar(names, heights, yerr=errors, capsize=4, color=[POLICY_COLORS[n] for n in names])
        ax.set_title(label, fontsize=9)
        ax.tick_params(axis="x", labelsize=8)
    fig.suptitle("Test bank: 40 handcrafted scenarios (95 % intervals over seeds, scenarios and episodes)")
    return fig


#: Per-scenario success gap between two policies that counts as a scenario deciding between them.
DECIDING_GAP = 0.25


def scenario_split(evaluations: dict[str, dict], outside_training: list[int] | None = None) -> dict[str, Any]:
    """Which test scenarios decide co-design against the fixed design (``report.json``'s ``scenarios``).

    ``solved_by_both`` / ``failed_by_both``: scenarios both designs' policies win (success >= 0.9)
    / lose (<= 0.1); ``codesign_ahead`` / ``fixed_ahead``: scenario indices where one design's
    success exceeds the other's by more than :data:`DECIDING_GAP`; ``outside_training_ranges``:
    the scenarios with counts the training distribution never draws, when known.
    """
    codesign, fixed = (np.asarray(evaluations[n]["per_scenario_success"], float) for n in ("codesign", "fixed"))
    both = np.stack([codesign, fixed])
    gap = codesign - fixed
    return {
        "scenarios": int(gap.size),
        "solved_by_both": int((both >= 0.9).all(0).sum()),
        "failed_by_both": int((both <= 0.1).all(0).sum()),
        "codesign_ahead": np.flatnonzero(gap > DECIDING_GAP).tolist(),
        "fixed_ahead": np.flatnonzero(gap < -DECIDING_GAP).tolist(),
        **({} if outside_training is None else {"outside_training_ranges": list(outside_training)}),
    }


def plot_test_scenarios(evaluations: dict[str, dict], outside_training: list[int] = (), *, ax=None):
    """Success rate of each policy on each test scenario, as one row of cells per policy; the
    scenarios outside the training distribution are labelled with a ``*``."""
    names = [n for n in ("codesign", "fixed", "greedy", "random") if n in evaluations]
    rates = np.asarray([evaluations[n]["per_scenario_success"] for n in names], float)
    fig, ax = panels(ax, figsize=(12, 0.5 * len(names) + 1.4))
    image = ax.imshow(rates, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_yticks(range(len(names)), names)
    ax.set_xticks(range(rates.shape[1]), [f"{i}*" if i in outside_training else str(i) for i in range(rates.shape[1])])
    ax.tick_params(axis="x", labelsize=7)
    marked = " (*: counts the training distribution never draws)" if outside_training else ""
    ax.set_xlabel(f"test scenario{marked}")
    fig.colorbar(image, ax=ax, label="success rate", fraction=0.02)
    ax.set_title("Success per test scenario (all seeds' episodes of each scenario pooled)")
    return fig


def plot_mdpso(finalize: dict[str, dict], *, ax=None):
    """Best talent error per MDPSO iteration for each design (paper Fig. 6)."""
    fig, ax = panels(ax, figsize=(6, 4))
    for name, res in finalize.items():
        h = np.asarray(res["history"], float)
        drawn = np.where(np.isfinite(h), h, np.nan)  # an infinite error is a gap, not an axis limit
        ax.plot(np.arange(1, len(h) + 1), drawn, label=name, color=POLICY_COLORS.get(name))
    ax.set_yscale("log")
    ax.set_xlabel("MDPSO iteration")
    ax.set_ylabel("best normalised talent error")
    ax.legend()
    ax.set_title("Morphology finalisation")
    return fig


def fmt(v, digits=2) -> str:
    """A number for a report table: ``n/a`` for a missing or non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}f}"


def duration_text(seconds: float) -> str:
    """``2.61 h``, ``5.8 min`` or ``3.7 s``: a time in the unit a reader would use."""
    if seconds >= 3600:
        return f"{seconds / 3600:,.2f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def interval_percent(result: dict) -> str:
    """An evaluation's 95 % success interval (``ci95``) as ``[69.1, 80.8] %``, clipped to [0, 100]
    (a rate cannot leave it); ``n/a`` for a missing end."""
    lo, hi = (None if v is None else 100 * min(1.0, max(0.0, v)) for v in result["ci95"]["success_rate"])
    return f"[{fmt(lo, 1)}, {fmt(hi, 1)}] %"


def result_cells(result: dict) -> str:
    """An evaluation as the table cells ``success % | 95 % CI | reward | survival | completion s``
    (the interval over seeds, scenarios and episodes, ``ci95``)."""
    return (
        f"{fmt(100 * result['success_rate'], 1)} % | {interval_percent(result)} | {fmt(result['reward_mean'])} | "
        f"{fmt(result['survival_rate'])} | {fmt(result['completion_time_s'], 0)}"
    )


def interval_errors(results: list[dict], key: str = "success_rate") -> np.ndarray:
    """``[2, n]`` error-bar lengths below and above each result's ``key``, from its ``ci95``
    (zero where a result has no interval)."""
    errors = []
    for result in results:
        value = result.get(key) or 0.0
        low, high = result["ci95"].get(key, [None, None])
        errors.append([value - low if low is not None else 0.0, high - value if high is not None else 0.0])
    return np.asarray(errors, dtype=float).reshape(-1, 2).T


def effect_statement(codesign: dict, fixed: dict, comparison: dict) -> str:
    """Plain words on whether co-design beats the fixed design, judged on the paired 95 % interval
    over training seeds, test scenarios and episodes (``comparison["ci95"]``, :func:`paired_comparison`),
    with the interval over the training seeds alone (``ci95_seeds``) beside it."""
    c, f = codesign["success_rate"], fixed["success_rate"]
    diff, (lo, hi) = comparison["codesign_minus_fixed"], comparison["ci95"]
    if lo > 0:
        verdict = "co-design beats the best fixed design: the paired 95 % interval lies above 0"
    elif hi < 0:
        verdict = "co-design does NOT beat the best fixed design: the paired 95 % interval lies below 0"
    else:
        verdict = "no difference is shown between co-design and the best fixed design: the paired 95 % interval holds 0"
    seeds, (seeds_lo, seeds_hi) = comparison["seeds"], comparison["ci95_seeds"]
    if seeds_lo is None:
        beside = "one training seed: the interval holds the test's noise, not training's"
    else:
        beside = f"over the training seeds alone [{100 * seeds_lo:+.1f}, {100 * seeds_hi:+.1f}]"
    pc, pf = (100 * paper.SUCCESS[k] for k in ("codesign", "fixed"))
    return (
        f"Success rate {100 * c:.1f} % (co-design) vs {100 * f:.1f} % (fixed), paired difference "
        f"{100 * diff:+.1f} points [{100 * lo:+.1f}, {100 * hi:+.1f}] over {seeds} training "
        f"seed{'s' if seeds > 1 else ''}, the test scenarios and their episodes ({beside}): {verdict}. "
        f"The paper: {pc:.0f} % vs {pf:.0f} % ({pc - pf:+.0f} points)."
    )


def paired_comparison(evaluations: dict[str, dict], outcomes: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
    """Co-design minus the fixed design on the test bank (``report.json``'s ``comparison``): their
    success paired by training seed and episode (both play the same episodes), ``ci95`` from the
    stratified bootstrap over the training seeds, test scenarios and episodes, both sides read from
    the same resamples (:mod:`swarmjax.study.intervals`), and ``ci95_seeds`` the Student-t interval
    over the seeds' differences (:func:`~swarmjax.study.evaluate.paired_difference`).

    ``outcomes``: the evaluation's per-episode outcomes (``evaluate/outcomes.npz``).
    """
    rates = [[s["success_rate"] for s in evaluations[name]["per_seed"]] for name in ("codesign", "fixed")]
    over_seeds = paired_difference(*rates)
    codesign, fixed = outcomes["codesign"], outcomes["fixed"]
    bootstrap = StratifiedBootstrap(codesign["scenario"], codesign["seed"])
    return {
        "codesign_minus_fixed": over_seeds["difference"],
        "ci95": bootstrap.difference_interval(codesign["success"], fixed["success"], bounds=(-1.0, 1.0)),
        "ci95_seeds": over_seeds["ci95_seeds"],
        "seeds": over_seeds["seeds"],
        "per_seed": over_seeds["per_seed"],
        "metric": "test-bank success rate, paired by training seed and episode",
    }


#: How each talent's difference from the fixed design reads in words: unit scale, unit, name.
_TALENT_WORDS = {"range_m": (1e-3, "km", "range"), "cruise_speed_mps": (1.0, "m/s", "cruise speed"),
                 "search_speed": (1.0, "", "search speed")}


def paper_comparison(report: dict[str, Any]) -> list[dict[str, str]]:
    """The study next to the paper, quantity by quantity (``report.json``'s ``against_paper``).

    Each row: ``quantity``, ``paper`` (what it reports), ``swarmjax`` (this study) and, for the
    talents, whether each moved the paper's way from the fixed design.
    """
    c, f = report["codesign"]["success_rate"], report["fixed"]["success_rate"]
    pc, pf = paper.SUCCESS["codesign"], paper.SUCCESS["fixed"]
    moves = []
    for name, sign in paper.LEARNED_TALENT_DIRECTION.items():
        scale, unit, words = _TALENT_WORDS[name]
        delta = report["talents"][name] - report["fixed_talents"][name]
        agrees = "as the paper" if delta * sign > 0 else "unlike the paper"
        moves.append(f"{words} {scale * delta:+.2f}{' ' + unit if unit else ''} ({agrees})")
    paper_moves = ", ".join(
        f"{_TALENT_WORDS[n][2]} {'up' if sign > 0 else 'down'}" for n, sign in paper.LEARNED_TALENT_DIRECTION.items()
    )
    episodes, decisions = (report["training"]["codesign"][k] for k in ("episodes", "decisions"))
    train_s, total_s = report["timings_s"]["train_codesign"], report["timings_s"]["total"]
    return [
        {"quantity": "co-design success rate (test bank)", "paper": f"{100 * pc:.0f} %",
         "swarmjax": f"{100 * c:.1f} %"},
        {"quantity": "fixed-design success rate", "paper": f"{100 * pf:.0f} %", "swarmjax": f"{100 * f:.1f} %"},
        {"quantity": "co-design minus fixed", "paper": f"{100 * (pc - pf):+.0f} points",
         "swarmjax": f"{100 * (c - f):+.1f} points"},
        {"quantity": "learned talents against the fixed design", "paper": paper_moves, "swarmjax": ", ".join(moves)},
        {"quantity": "co-design training episodes (all seeds)", "paper": f"{paper.CODESIGN_EPISODES:,}",
         "swarmjax": f"{episodes:,}"},
        {"quantity": "training time per episode", "paper": f"{paper.SECONDS_PER_EPISODE} s",
         "swarmjax": f"{1e3 * train_s / max(episodes, 1):.2f} ms"},
        *_speed_rows(report["paper_network"], decisions, train_s, total_s),
    ]


def _speed_rows(paper_network: bool, decisions: int, train_s: float, total_s: float) -> list[dict[str, str]]:
    """The training rate and the whole study's time against the paper's, each ratio saying what it compares.

    Per decision is the fair rate (the paper's episodes run about 55 decisions, ours about 9), and
    it is like for like only for the paper's network: a smaller one needs fewer FLOPs per decision,
    and a ratio of its time mixes speed with a smaller experiment. ``paper_network``: whether the
    study trained the paper preset's network.
    """
    paper_decision_s = paper.STAGE_SECONDS["train_codesign"] / paper.CODESIGN_STEPS
    paper_ms = f"{1e3 * paper_decision_s:.0f} ms"
    ms = f"{1e3 * train_s / max(decisions, 1):.2f} ms"
    ratio = f"{paper_decision_s * decisions / train_s:.0f}x"
    if paper_network:
        rows = [{"quantity": "training time per decision, the paper's network", "paper": paper_ms,
                 "swarmjax": f"{ms} ({ratio} faster: the same network, like for like)"}]
    else:
        rows = [
            {"quantity": "training time per decision, the paper's network", "paper": paper_ms,
             "swarmjax": "not measured by this study (a smaller network); `swarmjax bench train "
                         "--preset paper` measures it (docs/benchmarks.md records a run)"},
            {"quantity": "training time per decision, this study's smaller network", "paper": paper_ms,
             "swarmjax": f"{ms} ({ratio} less time: speed and a smaller network together)"},
        ]
    network = "the paper's network" if paper_network else "a smaller network"
    rows.append(
        {"quantity": "whole study", "paper": duration_text(paper.STAGE_SECONDS["total"]),
         "swarmjax": f"{duration_text(total_s)} ({paper.STAGE_SECONDS['total'] / total_s:.0f}x less time, for "
                     f"{decisions:,} co-design decisions of {network} against the paper's {paper.CODESIGN_STEPS:,})"}
    )
    return rows


def comparison_text(rows: list[dict[str, str]]) -> str:
    """:func:`paper_comparison`'s rows as aligned plain-text columns, for a terminal."""
    width = max(len(row["quantity"]) for row in rows)
    lines = [f"{'':{width}s}  {'paper':>16s}  swarmjax"]
    lines += [f"{row['quantity']:{width}s}  {row['paper']:>16s}  {row['swarmjax']}" for row in rows]
    return "\n".join(lines)


def write_report(root: Path, cfg, results: dict[str, Any], landscape: str | Path | None = None) -> dict:
    """Write ``report.json``, ``report.md`` and the figures into ``root``; returns the summary.

    With ``landscape`` (a finished ``swarmjax landscape`` folder of the study's mission and settings),
    the report also holds the study against it (:func:`~swarmjax.study.landscape.codesign_against_landscape`:
    ``landscape``, ``regret``, ``codesign_minus_best_5km``, ``distance_to_oracle``) and
    ``fig_landscape.png``, the landscape with co-design's talents over training drawn on it."""
    from swarmjax.bench.common import device_info
    from swarmjax.design.pareto import load_pareto
    from swarmjax.study.drawing import plot_quadcopters
    from swarmjax.train.config import PAPER

    root = Path(root)
    # Stage summaries also carry their "seconds"; keep only the per-policy entries.
    ev = {k: v for k, v in results["evaluate"].items() if k in POLICY_COLORS}
    fin = {k: results["finalize"][k] for k in ("codesign", "fixed")}
    model = load_pareto(results["pareto"]["model"])
    learned = np.array([results["train_codesign"]["talents"][k] for k in TALENT_NAMES])
    fixed = np.array([results["train_fixed"]["talents"][k] for k in TALENT_NAMES])
    front = np.asarray(results["pareto"]["front_talents"])
    pareto_fig = plot_pareto_designs(model, front, {"codesign": learned, "fixed": fixed})
    figures = {
        "pareto": save_png(pareto_fig, root / "fig_pareto.png", dpi=120),
        "test_results": save_png(plot_test_results(ev), root / "fig_test_results.png", dpi=120),
        "mdpso": save_png(plot_mdpso(fin), root / "fig_mdpso.png", dpi=120),
        "training_codesign": "train_codesign/curves.png",
        "training_fixed": "train_fixed/curves.png",
    }
    for stage in ("sensitivity", "evaluate"):
        if "outcomes" not in results[stage]:
            raise SwarmjaxError(
                f"the {stage} stage in {root / stage} kept no per-episode outcomes for its intervals; "
                "remove that folder to run the stage again"
            )
    outside = results["evaluate"].get("outside_training_ranges")
    figures["test_scenarios"] = save_png(plot_test_scenarios(ev, outside or ()), root / "fig_test_scenarios.png",
                                         dpi=120)
    designs = {"co-design": fin["codesign"]["design"], "fixed design": fin["fixed"]["design"]}
    figures["quadcopters"] = save_png(plot_quadcopters(designs), root / "fig_quadcopters.png", dpi=130)
    replays = results["evaluate"].get("replays", {})
    figures.update({f"replay_{k}": replays[k] for k in ("codesign", "fixed") if k in replays})

    paths = _critical_paths(ev)
    if paths:
        figures["critical_path"] = save_png(plot_critical_path(paths), root / "fig_critical_path.png", dpi=120)
    figures["sensitivity"] = "sensitivity/fig_sensitivity.png"
    stages = ("pareto", "sensitivity", "train_codesign", "train_fixed", "finalize", "evaluate")
    timings = {k: float(results[k]["seconds"]) for k in stages}
    timings["total"] = float(sum(timings.values()))
    # A stage finished by an older swarmjax has no compile count.
    compiling = {k: results[k].get("compile_seconds") for k in stages}
    known = [v for v in compiling.values() if v is not None]
    compiling["total"] = float(sum(known)) if len(known) == len(stages) else None
    device = device_info()
    kept = ("selection", "figure", "outcomes", *BOOKKEEPING)
    sensitivity = {k: v for k, v in results["sensitivity"].items() if k not in kept}
    comparison = paired_comparison(ev, read_outcomes(results["evaluate"]["outcomes"]))
    report = {
        "codesign": ev["codesign"],
        "fixed": {**ev["fixed"], "selection": results["sensitivity"]["selection"]},
        "sensitivity": sensitivity,
        "comparison": comparison,
        "decisions_per_episode": {k: ev[k]["decisions_mean"] for k in ("codesign", "fixed")},
        "baselines": {"random": ev["random"], "greedy": ev["greedy"]},
        "talents": dict(zip(TALENT_NAMES, map(float, learned))),
        "fixed_talents": dict(zip(TALENT_NAMES, map(float, fixed))),
        "morphology": fin["codesign"]["design"],
        "fixed_morphology": fin["fixed"]["design"],
        "finalize_error": {k: fin[k]["error"] for k in fin},
        "timings_s": timings,
        "compile_s": compiling,
        "paper_timings_s": paper.STAGE_SECONDS,
        "training": {mode: _training_totals(root / f"train_{mode}") for mode in ("codesign", "fixed")},
        "figures": figures,
        "config": dataclasses.asdict(cfg),
        "device": device,
        "effect": effect_statement(ev["codesign"], ev["fixed"], comparison),
    }
    report["scenarios"] = scenario_split(ev, outside)
    # Only the paper's network makes the training rate a like-for-like comparison with the paper's.
    report["paper_network"] = cfg.train_config("codesign").network == PAPER.network
    report["against_paper"] = paper_comparison(report)
    if landscape is not None:
        from swarmjax.study.landscape import codesign_against_landscape, plot_landscape, read_landscape

        checked = codesign_against_landscape(landscape, cfg, results)
        trajectory = np.asarray(checked.pop("trajectory"))
        report.update(checked)
        figure = plot_landscape(read_landscape(landscape), trajectory)
        figures["landscape"] = save_png(figure, root / "fig_landscape.png", dpi=120)
    write_json(root / "report.json", report)
    write_text(root / "report.md", _markdown(report, results))
    return {"report": str(root / "report.json"), "figures": figures}


def landscape_markdown(r: dict) -> list[str]:
    """The report's section on the study against a trained landscape."""
    land, regret, over, dist = r["landscape"], r["regret"], r["codesign_minus_best_5km"], r["distance_to_oracle"]
    cell = lambda d: f"{d['difference']:+.3f} [{fmt(d['ci95'][0], 3)}, {fmt(d['ci95'][1], 3)}]"  # noqa: E731
    point = lambda p: (f"{p['name']} (y = {p['y'][0]:.2f}, {p['y'][1]:.2f}): {p['success']:.3f} "  # noqa: E731
                       f"[{fmt(p['ci95'][0], 3)}, {fmt(p['ci95'][1], 3)}]")
    return [
        "## Against the trained landscape",
        "",
        f"Every design of the landscape in `{land['folder']}` trained with this study's fixed-design settings; "
        "the oracle and the best 5 km point picked on training scenarios, scored on this study's test episodes. "
        f"Differences are paired over the {regret['seeds_compared']} seeds both have (95 % bootstrap intervals).",
        "",
        "| | test success or difference |",
        "|---|---|",
        f"| oracle | {point(land['oracle'])} |",
        f"| best 5 km point | {point(land['best_5km'])} |",
        f"| headroom (oracle minus best 5 km point) | {cell(land['headroom'])} |",
        f"| regret (oracle minus co-design) | {cell(regret)} |",
        f"| co-design minus best 5 km point | {cell(over)} |",
        f"| co-design's distance from the oracle (decoder square) | {dist['mean']:.3f} mean over seeds, "
        f"{dist['chosen']:.3f} for seed {dist['chosen_seed']} |",
        f"| the lattice's success at co-design's learned talents (bilinear) | "
        f"{r['landscape_at_learned']['mean']:.3f} mean over seeds |",
        "",
        *([] if r["same_decoder"] else
          ["The landscape decodes with another Pareto model file than this study's; decoder coordinates "
           "name nearly but not exactly the same talents.", ""]),
        "![landscape](fig_landscape.png)",
        "",
    ]  # fmt: skip


def _critical_paths(evaluations: dict[str, dict]) -> dict[str, dict]:
    """The trained policies' and the greedy commander's ``critical_path`` (none from an evaluation
    stage kept from a run without it)."""
    return {
        k: evaluations[k]["critical_path"] for k in ("codesign", "fixed", "greedy") if "critical_path" in evaluations[k]
    }


def _training_totals(run: Path) -> dict[str, int]:
    """Decisions taken and episodes ended in a training run, over all its seeds (its ``metrics.jsonl``)."""
    from swarmjax.train.progress import read_rows

    rows = read_rows(run / "metrics.jsonl")
    last_steps: dict[int, int] = {}
    for row in rows:
        last_steps[row["seed"]] = max(last_steps.get(row["seed"], 0), int(row["env_steps"]))
    return {"decisions": sum(last_steps.values()), "episodes": int(sum(row["episodes"] for row in rows))}


def _markdown(r: dict, results: dict) -> str:
    ev = {"codesign": r["codesign"], "fixed": r["fixed"], **r["baselines"]}
    lines = [
        "# swarmjax co-design study",
        "",
        f"Preset `{r['config']['preset']}`, {r['config']['seeds']} training seeds per policy, "
        f"{r['config']['episodes']} test episodes per seed, "
        f"map `{r['config']['map_path'] or 'embedded downtown Buffalo'}`. "
        f"Machine: {r['device']['summary']} ({platform.python_version()}).",
        *([f"Both trainings also set {', '.join(f'{k}={v}' for k, v in r['config']['overrides'])}."]
          if r["config"]["overrides"] else []),
        "",
        "## Result",
        "",
        r["effect"],
        "",
        "| policy | success rate | 95 % CI (seeds, scenarios, episodes) | reward | survival | completion time (s) |",
        "|---|---|---|---|---|---|",
    ]
    for name, e in ev.items():
        lines.append(f"| {name} | {result_cells(e)} |")
    t, ft = r["talents"], r["fixed_talents"]
    lines += [
        "",
        "![test results](fig_test_results.png)",
        "",
    ]
    split = r["scenarios"]
    ahead = lambda ids: f"{len(ids)} ({', '.join(map(str, ids))})" if ids else "0"  # noqa: E731
    lines += [
        f"Of the {split['scenarios']} test scenarios, both designs solve {split['solved_by_both']} and both "
        f"fail {split['failed_by_both']}. Co-design's success exceeds the fixed design's by more than "
        f"{DECIDING_GAP:.2f} on {ahead(split['codesign_ahead'])} and falls short by as much on "
        f"{ahead(split['fixed_ahead'])}: these scenarios decide the comparison."
        + ("" if "outside_training_ranges" not in split else
           " Scenarios with counts the training distribution never draws (marked * in the figure): "
           f"{ahead(split['outside_training_ranges'])}."),
        "",
        "![success per test scenario](fig_test_scenarios.png)",
        "",
    ]
    if "critical_path" in r["figures"]:
        lines += critical_path_markdown(_critical_paths(ev), r["figures"]["critical_path"])
    if "regret" in r:
        lines += landscape_markdown(r)
    sens, sel = r["sensitivity"], r["fixed"]["selection"]
    lo, hi = sens["ci95"]
    spread_lo, spread_hi = sens["along_5km_spread_ci95"]
    lines += [
        "## Can the design matter? (greedy commander, training scenarios, before training)",
        "",
        f"Success at {sens['long_range_m'] / 1000:g} km minus at {sens['range_m'] / 1000:g} km, search and cruise "
        f"held: {sens['range_15km_minus_5km']:+.3f} [{fmt(lo, 3)}, {fmt(hi, 3)}] ({sens['episodes']} paired episodes "
        f"per point); spread along the {sens['range_m'] / 1000:g} km curve: {sens['along_5km_spread']:.3f} "
        f"[{fmt(spread_lo, 3)}, {fmt(spread_hi, 3)}]. 95 % intervals: bootstrap over the training scenarios and "
        "their episodes, every point on the same resamples.",
        "",
        "| candidate fixed design | search | cruise (m/s) | range (km) | greedy success | greedy reward |",
        "|---|---|---|---|---|---|",
        *(
            f"| {i}{' (chosen)' if i == sel['chosen'] else ''} | {c['search_speed']:.2f} | "
            f"{c['cruise_speed_mps']:.1f} | {c['range_m'] / 1000:.2f} | {score:.3f} | {reward:.3f} |"
            for i, (c, score, reward) in enumerate(zip(sel["candidates"], sel["scores"], sel["rewards"]))
        ),
        "",
        f"Decisions per test episode: co-design {r['decisions_per_episode']['codesign']:.1f}, fixed "
        f"{r['decisions_per_episode']['fixed']:.1f} (the paper: about 55).",
        "",
        "![sensitivity](sensitivity/fig_sensitivity.png)",
        "",
    ]
    lines += [
        "## Talents and morphology",
        "",
        "| | search speed | cruise speed (m/s) | range (km) |",
        "|---|---|---|---|",
        *(
            f"| {label} | {x['search_speed']:.3f} | {x['cruise_speed_mps']:.2f} | {x['range_m'] / 1000:.2f} |"
            for label, x in (("co-design (learned)", t), ("fixed design (Pareto point)", ft))
        ),
        "",
        "Learned talents per training seed: "
        + "; ".join(
            f"seed {i}: {s['search_speed']:.2f} / {s['cruise_speed_mps']:.1f} m/s / {s['range_m'] / 1000:.2f} km"
            for i, s in enumerate(results["train_codesign"]["per_seed"])
        ),
        "",
        "![Pareto front](fig_pareto.png)",
        "",
        "| design variable | co-design | fixed design |",
        "|---|---|---|",
    ]
    for k, v in r["morphology"].items():
        lines.append(f"| {k} | {v:.4g} | {r['fixed_morphology'][k]:.4g} |")
    lines += [
        "",
        f"MDPSO talent error (normalised): co-design {r['finalize_error']['codesign']:.4f}, "
        f"fixed {r['finalize_error']['fixed']:.4f}.",
        "",
        "![quadcopters](fig_quadcopters.png)",
        "",
        "![MDPSO](fig_mdpso.png)",
        "",
        "## A hard test mission",
        "",
        f"Test scenario {results['evaluate']['replays']['scenario']}: {results['evaluate']['replays']['description']}",
        "",
        "![co-design replay](fig_replay_codesign.png) ![fixed replay](fig_replay_fixed.png)",
        "",
        "## Training",
        "",
        "![co-design training](train_codesign/curves.png)",
        "",
        "![fixed-design training](train_fixed/curves.png)",
        "",
        "## Cost",
        "",
        "| stage | swarmjax (this machine) | of which compiling | paper (workstation + RTX 3080 Ti) |",
        "|---|---|---|---|",
    ]
    ts, ps = r["timings_s"], r["paper_timings_s"]
    compiling = r.get("compile_s") or {}
    rows = (
        ("talent Pareto (NSGA-II + model)", "pareto", "pareto"),
        ("talent sensitivity (greedy)", "sensitivity", None),
        ("co-design training", "train_codesign", "train_codesign"),
        ("fixed-design training", "train_fixed", None),
        ("MDPSO finalisation", "finalize", "finalize"),
        ("evaluation", "evaluate", None),
        ("total", "total", "total"),
    )
    for label, ours, theirs in rows:
        theirs_text = duration_text(ps[theirs]) if theirs else "not reported"
        compiled = compiling.get(ours)
        compiled_text = "not counted" if compiled is None else duration_text(compiled)
        lines.append(f"| {label} | {duration_text(ts[ours])} | {compiled_text} | {theirs_text} |")
    lines += ["", "## Against the paper", "", "| | paper | swarmjax |", "|---|---|---|"]
    lines += [f"| {row['quantity']} | {row['paper']} | {row['swarmjax']} |" for row in r["against_paper"]]
    lines.append("")
    return "\n".join(lines)
