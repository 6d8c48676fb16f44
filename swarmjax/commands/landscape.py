"""``swarmjax landscape --out DIR``: a trained design landscape and its oracle.

Every point of the decoder lattice and of the 5 km curve trained as a fixed design (all as lanes of
one training run), tested on the test bank with the co-design study's keys; the oracle and the best
5 km point are picked on training-scenario episodes (:mod:`swarmjax.study.landscape`). Resumable:
re-running with the same ``--out`` reuses finished stages and resumes training from its checkpoint.
Writes ``landscape.json`` and ``fig_landscape.png``; ``swarmjax codesign --landscape DIR`` compares a
co-design study with it.
"""

from __future__ import annotations

import argparse
import sys

from swarmjax.cli import progress_line
from swarmjax.commands import add_mission_argument, add_preset_and_map_arguments


def register(sub) -> None:
    p = sub.add_parser("landscape", help="train every design of a grid (one vmapped run) and find the oracle")
    add_preset_and_map_arguments(p)
    add_mission_argument(p)
    p.add_argument("--grid", type=int, default=4, help="the decoder lattice is GRID x GRID points (default 4)")
    p.add_argument("--points", type=int, default=5, help="points along the 5 km curve (default 5)")
    p.add_argument("--seeds", type=int, default=2, help="training seeds per point (default 2)")
    p.add_argument("--episodes", type=int, default=250, help="test episodes per seed and point (default 250)")
    p.add_argument(
        "--selection-episodes", type=int, default=250,
        help="training-scenario episodes per seed and point that pick the oracle (default 250)",
    )
    p.add_argument("--steps", type=int, help="training decisions per seed and point (default: the preset's)")
    p.add_argument("--seed", type=int, default=0, help="base PRNG seed (the co-design study's, default 0)")
    p.add_argument("--pareto-model", metavar="NPZ", help="saved Pareto model (default: the shipped one)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
        help="a TrainConfig field for every point's training (repeatable), as codesign --set",
    )
    p.add_argument(
        "--devices", default="auto", metavar="N|auto",
        help="devices to split each update's environments over (default auto)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="landscape folder; re-running with it resumes")
    p.add_argument("--json", action="store_true", help="print landscape.json on stdout (progress goes to stderr)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from swarmjax.devices import parse_devices
    from swarmjax.io import dumps, io_errors
    from swarmjax.scenario.missions import get_mission
    from swarmjax.study.codesign import STUDY_SETS
    from swarmjax.study.landscape import LandscapeConfig, run_landscape
    from swarmjax.train.config import parse_overrides

    cfg = LandscapeConfig(
        preset=args.preset, map_path=args.map_path, grid=args.grid, curve_points=args.points, seeds=args.seeds,
        episodes=args.episodes, selection_episodes=args.selection_episodes, steps=args.steps, seed=args.seed,
        pareto_model=args.pareto_model, overrides=parse_overrides(args.overrides, STUDY_SETS),
        **({} if args.mission is None else {"mission": get_mission(args.mission).name}),
    )  # fmt: skip
    cfg = dataclasses.replace(cfg, devices=parse_devices(args.devices, cfg.train_config().num_envs))
    log = progress_line if args.json else print
    with io_errors():
        summary = run_landscape(args.out, cfg, log=log, progress=not args.no_progress)
    if args.json:
        sys.stdout.write(dumps(summary, indent=2) + "\n")
        return 0
    o, b, h = summary["oracle"], summary["best_5km"], summary["headroom"]
    lo, hi = h["ci95"]
    print(f"oracle {o['name']} (y = {o['y'][0]:.2f}, {o['y'][1]:.2f}): test success {o['success']:.3f}")
    print(f"best {cfg.range_m / 1000:g} km point {b['name']}: test success {b['success']:.3f}")
    print(f"headroom {h['difference']:+.3f} [{lo:+.3f}, {hi:+.3f}] (picked on training scenarios, paired over seeds)")
    print(f"wrote {args.out}/landscape.json and fig_landscape.png")
    return 0
