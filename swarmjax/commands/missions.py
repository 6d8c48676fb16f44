"""``swarmjax missions --out DIR``: the map of missions, where the body can matter, before any training.

For each mission of the family around ``sourced`` (:func:`swarmjax.scenario.missions.mission_family`),
the greedy commander's spread of success along the 5 km Pareto curve and its range gain (15 km minus
5 km), each with its interval, and the critical-path split (:mod:`swarmjax.study.mission_map`).
Writes ``missions.json``, each mission's per-episode ``outcomes/*.npz`` and ``fig_missions.png``;
prints a table, or with ``--json`` the whole result.
"""

from __future__ import annotations

import argparse
import json
import sys


def register(sub) -> None:
    p = sub.add_parser("missions", help="the map of missions: where the body can matter, before any training")
    p.add_argument("--out", required=True, help="directory for missions.json and fig_missions.png")
    p.add_argument("--map", metavar="MAP", help="compiled MAP.npz or an embedded map name (default: the embedded one)")
    p.add_argument("--episodes", type=int, default=500, help="greedy episodes per talent point (default 500)")
    p.add_argument("--points", type=int, default=5, help="points along the 5 km curve (default 5)")
    p.add_argument("--grid", type=int, default=3, help="the decoder-square grid is GRID x GRID points (default 3)")
    p.add_argument(
        "--mission", dest="missions", action="append", metavar="NAME",
        help="measure only this member of the family (repeatable; default: every member)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import time

    from tqdm.auto import tqdm

    from swarmjax.bench.common import device_info
    from swarmjax.cli import progress_line
    from swarmjax.io import check_output_dir
    from swarmjax.errors import SwarmjaxError
    from swarmjax.scenario.missions import mission_family
    from swarmjax.study.mission_map import mission_map, write_mission_map
    from swarmjax.study.sensitivity import SensitivityConfig

    cfg = SensitivityConfig(episodes=args.episodes, curve_points=args.points, grid=args.grid)
    check_output_dir(args.out, ("missions.json", "fig_missions.png"), ("outcomes",))
    family = mission_family()
    if args.missions:
        unknown = sorted(set(args.missions) - {m.name for m in family})
        if unknown:
            raise SwarmjaxError(f"not a member of the family: {', '.join(unknown)}; members: "
                                f"{', '.join(m.name for m in family)}")
        family = tuple(m for m in family if m.name in args.missions)
    bar = tqdm(total=len(family), unit="mission", dynamic_ncols=True, disable=args.json)

    def progress(row: dict) -> None:
        bar.set_postfix_str(f"{row['mission']}: spread {row['spread']:.3f}, range {row['range_gain']:+.3f}")
        bar.update()
        if args.json:
            progress_line(f"{row['mission']}: spread {row['spread']:.3f}, range gain {row['range_gain']:+.3f}")

    started = time.perf_counter()
    result, outcomes = mission_map(args.map, cfg, family, progress=progress)
    bar.close()
    result |= {"command": args.command_line, "device": device_info(), "elapsed_s": time.perf_counter() - started}
    write_mission_map(args.out, result, outcomes)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"{'mission':28} {'greedy 5 km':>11} {'spread [95 % CI]':>24} {'15 km - 5 km [95 % CI]':>26}")
    for r in result["missions"]:
        print(f"{r['mission']:28} {r['greedy_success_5km']:11.3f} {_with_interval(r['spread'], r['spread_ci95']):>24} "
              f"{_with_interval(r['range_gain'], r['range_gain_ci95']):>26}")
    matters = ", ".join(result["where_the_body_matters"]) or "none"
    print(f"the body matters (>= 0.05, interval above 0): {matters}; most: {result['most_sensitive']}")
    print(f"wrote {args.out}/missions.json and fig_missions.png")
    return 0


def _with_interval(value: float, ci: list) -> str:
    lo, hi = ci
    return f"{value:+.3f}" if lo is None else f"{value:+.3f} [{lo:+.3f}, {hi:+.3f}]"
