"""Nested co-optimisation vs co-design, and what the paper's nested protocol costs here.

Runs ``swarmjax nested`` with ``--compare`` (the nested search, its best design re-trained and
tested, the throughput table, and two co-design studies: one with the nested search's compute,
one with the co-design preset's own budget), then, optionally, times the paper's network (width
128, 8 heads, 20 environments per design) in one ``vmap`` of several designs and extrapolates the
paper's protocol (120 x 40 designs, 20,000 episodes each) with it. Writes ``OUT/comparison.md``.

    python experiments/nested_vs_codesign.py --out runs/nested_vs_codesign
    python experiments/nested_vs_codesign.py --out runs/nvc --paper-network 1,2,4   # + paper-network cost

Takes about three quick studies' time on a 2-core CPU (the nested one, and two co-design ones
with two trainings each).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swarmjax.io import write_json, write_text
from swarmjax.study.report import interval_percent


def _pct(e: dict) -> str:
    return f"{100 * e['success_rate']:.1f} % {interval_percent(e)}"


def paper_network_cost(sizes: list[int], decisions_per_episode: float, fitness_episodes: int, devices: int) -> dict:
    """Throughput of the paper's network in one vmap, and the paper protocol's hours at its best rate."""
    from swarmjax.study import nested, nested_report

    paper = nested.NESTED_PRESETS["paper"]
    programs = nested.population_programs(paper.train_config(), None, fitness_episodes, devices)
    rows = nested.measure_throughput(programs, sizes)
    fastest = max(rows, key=lambda r: r["steps_per_s"])
    return {
        "rows": rows,
        "cost": nested_report.paper_protocol_cost(fastest["steps_per_s"], fastest["population"], decisions_per_episode),
        "note": "PPO updates only (scoring excluded); decisions per episode from the nested run",
    }


def main() -> None:
    from swarmjax.devices import parse_devices
    from swarmjax.study.nested import nested_preset, run_nested

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="study folder (re-running reuses finished stages)")
    parser.add_argument("--preset", choices=("quick", "paper"), default="quick")
    parser.add_argument("--optimizer", choices=("nsga2", "ga"))
    parser.add_argument("--population", type=int)
    parser.add_argument("--generations", type=int)
    parser.add_argument("--steps", type=int, help="training decisions per design")
    parser.add_argument("--paper-network", help="also time the paper's network at these population sizes, e.g. 1,2,4")
    parser.add_argument("--devices", default="auto", help="devices to split each population over (as swarmjax nested)")
    args = parser.parse_args()

    cfg = nested_preset(args.preset, optimizer=args.optimizer, population=args.population,
                        generations=args.generations, steps=args.steps)  # fmt: skip
    cfg = cfg.replace(devices=parse_devices(args.devices, cfg.population))
    report = run_nested(args.out, cfg, compare=True)
    out = Path(args.out)
    lines = [
        "# Nested vs co-design",
        "",
        report["effect"],
        "",
        "| method | test success [95 % CI over seeds, scenarios, episodes] | training decisions | training time |",
        "|---|---|---|---|",
        f"| nested ({cfg.population} x {cfg.generations}) | {_pct(report['nested'])} | "
        f"{report['compute']['env_steps_search']:,} | {report['timings_s']['search'] / 60:.1f} min |",
    ]
    for name, c in report["comparison"].items():
        lines.append(
            f"| co-design ({name}) | {_pct(c['codesign'])} | {c['env_steps_codesign']:,} | "
            f"{c['timings_s']['train_codesign'] / 60:.1f} min |"
        )
        lines.append(f"| fixed design ({name}) | {_pct(c['fixed'])} | {c['env_steps_codesign']:,} | "
                     f"{c['timings_s']['train_fixed'] / 60:.1f} min |")  # fmt: skip
    cm = report["cost_model"]
    if cm.get("hours_this_machine") is not None:
        lines += [
            "",
            f"Paper protocol with this run's network: {cm['hours_this_machine']:,.0f} h on this machine "
            f"(paper: {cm['paper_estimate_hours']:,.0f} h), {cm['nested_over_codesign']:,.0f}x co-design's training.",
        ]
    if args.paper_network:
        sizes = [int(v) for v in args.paper_network.split(",")]
        measured = paper_network_cost(sizes, cm["decisions_per_episode"], cfg.fitness_episodes, cfg.devices)
        write_json(out / "paper_network_throughput.json", measured)
        pc, rows = measured["cost"], measured["rows"]
        lines += [
            "",
            "Paper network (width 128, 8 heads, 20 environments per design):",
            "",
            "| designs per vmap | decisions/s (all lanes) | per design |",
            "|---|---|---|",
            *[f"| {r['population']} | {r['steps_per_s']:,.0f} | {r['design_steps_per_s']:,.0f} |" for r in rows],
            "",
            f"Paper protocol with the paper's network: {pc['hours_this_machine']:,.0f} h on this machine "
            f"(paper: {pc['paper_estimate_hours']:,.0f} h).",
        ]
    write_text(out / "comparison.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(json.dumps({"comparison": str(out / "comparison.md")}))


if __name__ == "__main__":
    main()
