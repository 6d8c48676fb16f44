"""``swarmjax codesign``: the whole co-design study (paper section 5) in one resumable command."""

from __future__ import annotations

import argparse
import sys

from swarmjax.cli import progress_line
from swarmjax.commands import add_mission_argument, add_preset_and_map_arguments


def register(sub) -> None:
    p = sub.add_parser(
        "codesign", help="run the co-design study: Pareto, training, baseline, MDPSO, evaluation, report"
    )
    add_preset_and_map_arguments(p)
    add_mission_argument(p)
    p.add_argument("--seeds", type=int, default=3, help="training seeds per policy (default 3)")
    p.add_argument("--episodes", type=int, default=250, help="test episodes per seed and policy (default 250)")
    p.add_argument("--steps", type=int, help="training decisions per seed (default: the preset's)")
    p.add_argument("--seed", type=int, default=0, help="base PRNG seed")
    p.add_argument(
        "--devices", default="auto", metavar="N|auto",
        help="devices to split each training's environments over (default auto: every accelerator, "
        "or one host device per CPU core)",
    )
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
        help="a TrainConfig field for both trainings (repeatable), e.g. --set greedy_prior=6",
    )
    p.add_argument(
        "--landscape", metavar="DIR",
        help="a finished `swarmjax landscape` folder of this mission: adds regret against its oracle to the report",
    )
    p.add_argument("--out", required=True, help="study folder; re-running with it reuses finished stages")
    p.add_argument("--json", action="store_true", help="print report.json on stdout (progress goes to stderr)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from swarmjax.devices import parse_devices
    from swarmjax.io import dumps, io_errors
    from swarmjax.scenario.missions import get_mission
    from swarmjax.study.codesign import STUDY_SETS, StudyConfig, run_codesign
    from swarmjax.study.report import comparison_text
    from swarmjax.train.config import parse_overrides

    cfg = StudyConfig(
        preset=args.preset, map_path=args.map_path, seeds=args.seeds, episodes=args.episodes,
        steps=args.steps, seed=args.seed, overrides=parse_overrides(args.overrides, STUDY_SETS),
        **({} if args.mission is None else {"mission": get_mission(args.mission).name}),
    )
    cfg = dataclasses.replace(cfg, devices=parse_devices(args.devices, cfg.train_config("codesign").num_envs))
    with io_errors():
        if args.json:
            report = run_codesign(args.out, cfg, log=progress_line, landscape=args.landscape)
            sys.stdout.write(dumps(report, indent=2) + "\n")
            return 0
        report = run_codesign(args.out, cfg, landscape=args.landscape)
    print(report["effect"])
    if "regret" in report:
        regret, lo, hi = report["regret"]["difference"], *report["regret"]["ci95"]
        headroom = report["landscape"]["headroom"]["difference"]
        print(f"against the landscape: headroom {headroom:+.3f}, regret {regret:+.3f} [{lo:+.3f}, {hi:+.3f}]")
    print(comparison_text(report["against_paper"]))
    print(f"report: {args.out}/report.md")
    return 0
