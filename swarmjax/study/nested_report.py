"""The nested study's report: the paper protocol's cost at the measured rate, plain words on the
result, ``report.json``, ``report.md`` and the figures (see :mod:`swarmjax.study.nested`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from swarmjax.io import write_json, write_text
from swarmjax.figures import panels, save_png
from swarmjax.study import paper
from swarmjax.study.report import (
    duration_text,
    fmt,
    interval_errors,
    interval_percent,
    finish_talent_plane,
    result_cells,
    talent_plane,
)


def paper_protocol_cost(
    steps_per_s: float, side_by_side: int, decisions_per_episode: float, other_s_per_design: float = 0.0
) -> dict:
    """The paper's nested protocol (120 x 40 designs, 20,000 episodes each) at a measured rate.

    Args:
        steps_per_s: training decisions per second of the whole machine, all lanes together.
        side_by_side: designs that train at once at that rate (the lanes of one population).
        decisions_per_episode: measured decisions per training episode.
        other_s_per_design: machine time per design besides the PPO updates (initialising, scoring).

    Returns:
        ``design_latency_s`` (one design's training from start to end, ``side_by_side`` of them
        at once), ``seconds_per_design`` (machine time per design), ``hours_per_generation``,
        ``hours_this_machine`` (the whole run), the same with the paper's episode length
        (``hours_this_machine_paper_decisions``: its 3M steps made 55,000 episodes, about 55
        decisions each, where episodes here are shorter), ``codesign_training_hours_this_machine``
        (3M decisions at the same decisions per second) and the ratios, next to the paper's 2333 h.
    """
    designs = paper.NESTED_PROTOCOL["population"] * paper.NESTED_PROTOCOL["generations"]
    decisions = paper.NESTED_PROTOCOL["episodes_per_design"] * decisions_per_episode
    paper_decisions = paper.NESTED_PROTOCOL["episodes_per_design"] * paper.CODESIGN_STEPS / paper.CODESIGN_EPISODES
    design_steps_per_s = steps_per_s / side_by_side
    per_design_s = decisions / steps_per_s + other_s_per_design
    nested_h = designs * per_design_s / 3600.0
    codesign_h = paper.CODESIGN_STEPS / steps_per_s / 3600.0
    return {
        "decisions_per_episode": decisions_per_episode,
        "steps_per_s": steps_per_s,
        "side_by_side": side_by_side,
        "design_steps_per_s": design_steps_per_s,
        "paper_protocol": {
            **paper.NESTED_PROTOCOL, "designs": designs, "decisions_per_design": decisions,
            "paper_decisions_per_design": paper_decisions,
        },
        "design_latency_s": decisions / design_steps_per_s + side_by_side * other_s_per_design,
        "seconds_per_design": per_design_s,
        "hours_per_generation": paper.NESTED_PROTOCOL["population"] * per_design_s / 3600.0,
        "hours_this_machine": nested_h,
        "hours_this_machine_paper_decisions": designs
        * (paper_decisions / steps_per_s + other_s_per_design)
        / 3600.0,
        "paper_estimate_hours": paper.NESTED_HOURS,
        "paper_seconds_per_episode": paper.SECONDS_PER_EPISODE,
        "codesign_training_hours_this_machine": codesign_h,
        "nested_over_codesign": nested_h / codesign_h,
        "paper_nested_over_codesign": paper.NESTED_HOURS / paper.CODESIGN_HOURS,
    }


def cost_model(results: dict, train_config: dict) -> dict:
    """The measured per-design cost extrapolated to the paper's protocol on this machine.

    A design's training under the paper's protocol is 20,000 episodes of the measured decisions
    per episode; the designs train side by side as the fastest measured population size does, at
    its rate over all lanes, plus each design's share of initialising and scoring; 120 x 40 such
    designs are the nested run. ``train_config`` is each design's :class:`TrainConfig` as a dict.
    """
    rows = results["throughput"]["rows"]
    fastest = max(rows, key=lambda r: r["steps_per_s"])
    dpe = results["search"]["decisions_per_episode"]
    if dpe is None:
        return {"decisions_per_episode": None, "note": "no training episode finished; raise --steps"}
    return {
        **paper_protocol_cost(
            fastest["steps_per_s"], fastest["population"], dpe, results["throughput"]["other_s_per_design"]
        ),
        "network": {k: train_config[k] for k in ("width", "heads", "moments", "hops", "layers")},
        "measured_population": fastest["population"],
    }


def comparison_statement(nested: dict, comparison: dict | None) -> str:
    """Plain words on the nested result, and against co-design when the comparison ran."""
    head = (
        f"Nested best design: test success {100 * nested['success_rate']:.1f} % {interval_percent(nested)} "
        f"over {nested['seeds']} seeds."
    )
    if not comparison:
        return head + " (Run with --compare for co-design at equal compute.)"
    parts = [head]
    for name, c in comparison.items():
        cd = c["codesign"]
        n_lo, n_hi = nested["ci95"]["success_rate"]
        c_lo, c_hi = cd["ci95"]["success_rate"]
        if None in (n_lo, n_hi, c_lo, c_hi):
            verdict = "intervals unavailable"
        elif c_lo > n_hi:
            verdict = "co-design ahead, intervals do not overlap"
        elif n_lo > c_hi:
            verdict = "nested ahead, intervals do not overlap"
        else:
            verdict = "intervals overlap"
        parts.append(
            f"Co-design at {name} budget ({c['env_steps_codesign']:,} decisions): {100 * cd['success_rate']:.1f} % "
            f"{interval_percent(cd)} ({verdict})."
        )
    return " ".join(parts)


def write_report(root: Path, config: dict, train_config: dict, results: dict[str, Any], *, wall_s: float) -> dict:
    """Write ``report.json``, ``report.md`` and the figures into ``root``; returns the report.

    ``config`` is the study's :class:`~swarmjax.study.nested.NestedConfig` and ``train_config`` each
    design's :class:`~swarmjax.train.config.TrainConfig`, both as dicts.
    """
    from swarmjax.bench.common import device_info

    history = json.loads(Path(results["search"]["history"]).read_text())
    comparison = results.get("compare")
    if comparison is not None:
        # The co-design studies' random and greedy baselines: the floor and the heuristic to beat.
        comparison = {
            k: {**v, "baselines": json.loads(Path(v["report"]).with_name("report.json").read_text())["baselines"]}
            for k, v in comparison.items()
            if k in ("equal", "natural")
        }
    nested = results["evaluate"]["nested"]
    figures = {
        "fitness": save_png(plot_fitness(history), root / "fig_fitness.png", dpi=120),
        "designs": save_png(plot_designs(history, results["search"]["best"]), root / "fig_designs.png", dpi=120),
        "throughput": save_png(plot_throughput(results["throughput"]["rows"]), root / "fig_throughput.png", dpi=120),
        "training_final": "final/curves.png",
    }
    if comparison:
        figures["compare"] = save_png(plot_compare(nested, comparison), root / "fig_compare.png", dpi=120)
    stage_s = {k: float(results[k]["seconds"]) for k in results}
    search = results["search"]
    report = {
        "nested": nested,
        "design": search["best"],
        "talents": search["best"]["talents"],
        "morphology": search["best"]["design"],
        "final_train_bank": results["final"]["train_bank"],
        "compute": {
            "designs_evaluated": search["designs_evaluated"],
            "designs_trained": search["designs_trained"],
            "designs_masked": search["designs_evaluated"] - search["designs_trained"],
            "env_steps_search": search["env_steps"],
            "env_steps_final": results["final"]["env_steps"],
            "seconds_by_part": search["seconds_by_part"],
            "generation_seconds": search["generation_seconds"],
        },
        "throughput": results["throughput"]["rows"],
        "cost_model": cost_model(results, train_config),
        "comparison": comparison,
        "timings_s": {**stage_s, "total": float(sum(stage_s.values())), "this_run": wall_s},
        "figures": figures,
        "config": config,
        "train_config": train_config,
        "device": device_info(),
        "effect": comparison_statement(nested, comparison),
    }
    write_json(root / "report.json", report)
    write_text(root / "report.md", _markdown(report, history))
    return report


def plot_fitness(history: list[dict], *, ax=None):
    """Training-bank success rate and reward of every trained design per generation, best line on top."""
    fig, axes = panels(ax, 1, 2, figsize=(10, 3.6))
    for ax, key, label in ((axes[0], "success_rate", "success rate"), (axes[1], "reward_mean", "reward")):
        best = []
        for h in history:
            vals = [v for v in h[key] if v is not None]
            ax.scatter([h["generation"]] * len(vals), vals, s=14, color="0.5", alpha=0.7)
            best.append(max(vals) if vals else np.nan)
        generations = [h["generation"] for h in history]
        ax.plot(generations, best, "o-", color="tab:green", label="best of generation")
        ax.set_xticks(generations)
        ax.set_xlabel("generation")
        ax.set_ylabel(f"training-bank {label}")
        ax.legend(fontsize=8)
    fig.suptitle("Nested search: fitness of every trained design")
    return fig


def plot_designs(history: list[dict], best: dict, *, ax=None):
    """Talents of every evaluated design in the search-cruise plane, coloured by training-bank
    success, over the talent Pareto's Q05-Q95 cruise band; infeasible designs as crosses."""
    from swarmjax.design.pareto import default_pareto

    fig, ax = talent_plane(default_pareto(), "talent Pareto: Q05-Q95 cruise band", ax)
    t = np.asarray([x for h in history for x in h["talents"]])
    ok = np.asarray([x for h in history for x in h["feasible"]])
    success = np.asarray([np.nan if v is None else v for h in history for v in h["success_rate"]], float)
    if (~ok).any():
        ax.scatter(t[~ok, 0], t[~ok, 1], marker="x", color="0.6", s=18, label="infeasible (not trained)")
    sc = ax.scatter(t[ok, 0], t[ok, 1], c=success[ok], cmap="viridis", vmin=0, vmax=1, s=24, label="trained")
    bt = best["talents"]
    ax.scatter([bt["search_speed"]], [bt["cruise_speed_mps"]], marker="*", s=320, color="tab:red", edgecolors="k",
               zorder=5, label=f"best: {bt['range_m'] / 1000:.1f} km")  # fmt: skip
    return finish_talent_plane(fig, ax, sc, "training-bank success rate", "Designs the nested search trained")


def plot_throughput(rows: list[dict], *, ax=None):
    """Decisions per second (all lanes) and designs trained per hour against the designs in one ``vmap``."""
    fig, axes = panels(ax, 1, 2, figsize=(9, 3.6))
    p = [r["population"] for r in rows]
    for ax, key, label, color in (
        (axes[0], "steps_per_s", "decisions per second (all lanes)", "tab:blue"),
        (axes[1], "designs_per_hour", "designs trained per hour", "tab:green"),
    ):
        ax.plot(p, [r[key] for r in rows], "o-", color=color)
        ax.set_xscale("log", base=2)
        ax.set_xticks(p, [str(v) for v in p])
        ax.set_xlabel("designs in one vmap")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
    fig.suptitle("Population training throughput")
    return fig


def plot_compare(nested: dict, comparison: dict, *, ax=None):
    """Test success rate with 95 % intervals: nested vs co-design (and fixed) at each budget, with the
    random and greedy baselines as lines."""
    entries = [("nested", nested, "tab:red")]
    for name, c in comparison.items():
        entries.append((f"co-design\n({name})", c["codesign"], "tab:green"))
        entries.append((f"fixed\n({name})", c["fixed"], "tab:orange"))
    fig, ax = panels(ax, figsize=(1.6 * len(entries) + 1, 3.8))
    heights = [e["success_rate"] for _, e, _ in entries]
    errors = interval_errors([e for _, e, _ in entries])
    ax.bar([n for n, _, _ in entries], heights, yerr=errors, capsize=4, color=[c for _, _, c in entries])
    baselines = next(iter(comparison.values()))["baselines"]
    for name, style in (("random", ":"), ("greedy", "--")):
        ax.axhline(baselines[name]["success_rate"], color="0.3", ls=style, lw=1, label=f"{name} policy")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_ylabel("test success rate")
    ax.set_title("Test bank, 95 % intervals over training seeds, scenarios and episodes")
    return fig


def _markdown(r: dict, history: list[dict]) -> str:
    c, n, cm = r["config"], r["nested"], r["cost_model"]
    tc = r["train_config"]
    per_design = tc["total_steps"] // (tc["num_envs"] * tc["num_steps"]) * tc["num_envs"] * tc["num_steps"]
    lines = [
        "# swarmjax nested co-optimisation",
        "",
        f"Preset `{c['preset']}`: {c['optimizer']} over the morphology, {c['population']} designs x "
        f"{c['generations']} generations, {per_design:,} PPO decisions per design ({tc['num_envs']} envs x "
        f"{tc['num_steps']} steps per update, network width {tc['width']}), fitness from {c['fitness_episodes']} "
        f"greedy training-bank episodes. Map `{c['map_path'] or 'embedded downtown Buffalo'}`. "
        f"Machine: {r['device']['summary']}.",
        "",
        "## Result",
        "",
        r["effect"],
        "",
        "| policy | success rate | 95 % CI (seeds, scenarios, episodes) | reward | survival | completion time (s) "
        "| training decisions |",
        "|---|---|---|---|---|---|---|",
        f"| nested best design | {result_cells(n)} | {r['compute']['env_steps_search']:,} (search) + "
        f"{r['compute']['env_steps_final']:,} (re-training) |",
    ]
    for name, cmp in (r["comparison"] or {}).items():
        for label, key in (("co-design", "codesign"), ("fixed design", "fixed")):
            e = cmp[key]
            lines.append(f"| {label} ({name} budget) | {result_cells(e)} | {cmp['env_steps_codesign']:,} |")
    if r["comparison"]:
        for name, e in next(iter(r["comparison"].values()))["baselines"].items():
            lines.append(f"| {name} policy | {result_cells(e)} | - |")
        lines += ["", "![comparison](fig_compare.png)"]
    d, t = r["design"], r["talents"]
    lines += [
        "",
        f"The nested intervals resample {n['seeds']} fresh training seeds of the best design (not the search's own "
        "lane, whose score is inflated by being the maximum of many noisy ones): training-bank success of the "
        f"re-trained seeds {fmt(float(np.mean(r['final_train_bank']['success_rate'])))} vs "
        f"{fmt(d['fitness']['success_rate'])} when the search picked it.",
        "",
        "## Best design",
        "",
        f"Found in generation {d['generation']}: search speed {t['search_speed']:.3f}, cruise "
        f"{t['cruise_speed_mps']:.2f} m/s, range {t['range_m'] / 1000:.2f} km.",
        "",
        "| design variable | value |",
        "|---|---|",
        *[f"| {k} | {v:.4g} |" for k, v in r["morphology"].items()],
        "",
        "![designs](fig_designs.png)",
        "",
        "## Search",
        "",
        "| generation | feasible | best success | mean success | best reward | time |",
        "|---|---|---|---|---|---|",
    ]
    for h in history:
        s = [v for v in h["success_rate"] if v is not None]
        w = [v for v in h["reward_mean"] if v is not None]
        sec = h["seconds"]
        lines.append(
            f"| {h['generation']} | {sum(h['feasible'])}/{len(h['feasible'])} | {fmt(max(s, default=None))} | "
            f"{fmt(float(np.mean(s)) if s else None)} | {fmt(max(w, default=None))} | "
            f"{duration_text(sec['init'] + sec['train'] + sec['score'])} (+{duration_text(sec['compile'])} compiling) |"
        )
    comp = r["compute"]
    lines += [
        "",
        "![fitness](fig_fitness.png)",
        "",
        f"{comp['designs_evaluated']} designs evaluated, {comp['designs_trained']} trained, {comp['designs_masked']} "
        "infeasible (their lanes ran on placeholder talents and were ignored, the compiled shape being fixed).",
        "",
        "## Throughput: designs in one vmap",
        "",
        "| designs per vmap | devices | decisions/s (all lanes) | per design | designs trained per hour | compile |",
        "|---|---|---|---|---|---|",
        *[
            f"| {row['population']} | {row['devices']} | {row['steps_per_s']:,.0f} | "
            f"{row['design_steps_per_s']:,.0f} | "
            f"{row['designs_per_hour']:,.1f} | "
            f"{duration_text(row['compile_s']) if row['compile_s'] > 0.5 else 'reused'} |"
            for row in r["throughput"]
        ],
        "",
        f"Designs per hour at this run's {per_design:,} decisions per design, scoring included.",
        "",
        "![throughput](fig_throughput.png)",
        "",
        "## Cost model: the paper's nested protocol on this machine",
        "",
    ]
    if cm.get("decisions_per_episode") is None:
        lines.append(cm.get("note", "not available"))
    else:
        pp = cm["paper_protocol"]
        # The paper counts one design's training as its generation's wall time (all 120 in parallel).
        paper_generation_s = pp["episodes_per_design"] * paper.SECONDS_PER_EPISODE
        lines += [
            f"Measured: {cm['decisions_per_episode']:.1f} decisions per training episode; "
            f"{cm['steps_per_s']:,.0f} decisions/s with {cm['measured_population']} designs per vmap, "
            f"{cm['design_steps_per_s']:,.0f} per design "
            f"(network width {cm['network']['width']}, {cm['network']['heads']} heads).",
            "",
            "| | this machine | paper (estimate) |",
            "|---|---|---|",
            f"| one design: {pp['episodes_per_design']:,} episodes ({pp['decisions_per_design']:,.0f} decisions), "
            f"{cm['side_by_side']} at a time | "
            f"{duration_text(cm['design_latency_s'])} | {duration_text(paper_generation_s)} |",
            f"| one generation ({pp['population']} designs) | {duration_text(3600 * cm['hours_per_generation'])} | "
            f"{duration_text(paper_generation_s)} (all 120 in parallel, 240 threads) |",
            f"| one nested run ({pp['population']} x {pp['generations']}) | **{cm['hours_this_machine']:,.0f} h** | "
            f"**{paper.NESTED_HOURS:,.0f} h** |",
            f"| the same at the paper's episode length ({pp['paper_decisions_per_design']:,.0f} decisions/design) | "
            f"{cm['hours_this_machine_paper_decisions']:,.0f} h | {paper.NESTED_HOURS:,.0f} h |",
            f"| co-design training (3M decisions), same decisions/s | "
            f"{duration_text(3600 * cm['codesign_training_hours_this_machine'])} "
            f"| {paper.CODESIGN_HOURS:.0f} h (whole study) |",
            f"| nested / co-design | {cm['nested_over_codesign']:,.0f}x | {cm['paper_nested_over_codesign']:.1f}x |",
            "",
            "The paper's 2333 h assumes the 120 trainings of a generation run side by side on 240 threads; the "
            "figure here is what this machine measurably does, all designs of a generation sharing its cores.",
        ]
    ts = r["timings_s"]
    lines += [
        "",
        "## Time",
        "",
        "| stage | time |",
        "|---|---|",
        *[f"| {'this run (reused stages excluded)' if k == 'this_run' else k} | {duration_text(v)} |"
          for k, v in ts.items()],
        "",
        "![training of the best design](final/curves.png)",
        "",
    ]
    return "\n".join(lines)
