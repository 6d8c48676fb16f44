"""``swarmjax nested``: the nested co-optimisation baseline (paper section 5.E), run for real."""

from __future__ import annotations

import argparse
import sys

from swarmjax.cli import progress_line
from swarmjax.commands import add_preset_and_map_arguments


def _sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers such as 1,2,4,8, got {text!r}") from None
    if not sizes:
        raise argparse.ArgumentTypeError("give at least one population size")
    return sizes


def register(sub) -> None:
    p = sub.add_parser(
        "nested",
        help="run the nested baseline: NSGA-II (or a GA) over morphologies, PPO trained for every design (vmapped)",
    )
    add_preset_and_map_arguments(p, "study size (default quick)")
    p.add_argument("--optimizer", choices=("nsga2", "ga"), help="outer optimiser (default nsga2)")
    p.add_argument("--population", type=int, help="designs per generation, trained in one vmap")
    p.add_argument("--generations", type=int, help="generations (the initial population is the first)")
    p.add_argument("--steps", type=int, help="training decisions per design")
    p.add_argument("--fitness-episodes", type=int, help="greedy training-bank episodes scoring each design")
    p.add_argument("--seeds", type=int, help="fresh training seeds of the best design (default: the population)")
    p.add_argument("--episodes", type=int, help="test episodes per seed (default 250)")
    p.add_argument("--throughput", type=_sizes, help="population sizes to time in one vmap, e.g. 1,2,4,8")
    p.add_argument("--compare", action="store_true", help="also run co-design at equal compute and at its own budget")
    p.add_argument("--seed", type=int, help="base PRNG seed (default 0)")
    p.add_argument(
        "--devices", default="auto", metavar="N|auto",
        help="devices to split each population's designs over (default auto: every accelerator, "
        "on a CPU one host device per core, as many as divide the population)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--out", required=True, help="study folder; re-running with it reuses finished stages")
    p.add_argument("--json", action="store_true", help="print report.json on stdout (progress goes to stderr)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from swarmjax.devices import parse_devices
    from swarmjax.study.nested import nested_preset, run_nested

    cfg = nested_preset(
        args.preset,
        map_path=args.map_path,
        optimizer=args.optimizer,
        population=args.population,
        generations=args.generations,
        steps=args.steps,
        fitness_episodes=args.fitness_episodes,
        seeds=args.seeds,
        episodes=args.episodes,
        throughput=args.throughput,
        seed=args.seed,
    )
    cfg = cfg.replace(devices=parse_devices(args.devices, cfg.population))
    from swarmjax.io import dumps, io_errors

    with io_errors():
        if args.json:
            report = run_nested(args.out, cfg, compare=args.compare, progress=not args.no_progress, log=progress_line)
            sys.stdout.write(dumps(report, indent=2) + "\n")
            return 0
        report = run_nested(args.out, cfg, compare=args.compare, progress=not args.no_progress)
    print(report["effect"])
    cost = report["cost_model"]
    if cost.get("hours_this_machine") is not None:
        print(
            f"paper protocol (120 x 40 x 20,000 episodes) on this machine: {cost['hours_this_machine']:,.0f} h "
            f"(paper estimate {cost['paper_estimate_hours']:,.0f} h)"
        )
    return 0
