"""``swarmjax sensitivity --out DIR``: greedy success over talents on a map's training scenarios.

Before any training, this says whether the body can matter on the mission: success at the long
range minus the fixed design's range with search and cruise held, and the spread of success along
the fixed range's Pareto curve (:mod:`swarmjax.study.sensitivity`), with 95 % intervals over the
training scenarios and their episodes. Writes ``sensitivity.json``, the per-episode outcomes its
intervals come from (``outcomes.npz``) and ``fig_sensitivity.png``; prints a summary, or with
``--json`` the whole result.
"""

from __future__ import annotations

import argparse
import json
import sys

from swarmjax.commands import add_mission_argument
from swarmjax.errors import SwarmjaxError


def register(sub) -> None:
    p = sub.add_parser("sensitivity", help="greedy success over talents: can the design matter on this mission?")
    p.add_argument("--out", required=True, help="directory for sensitivity.json, outcomes.npz and fig_sensitivity.png")
    p.add_argument("--map", metavar="MAP", help="compiled MAP.npz or an embedded map name (default: the embedded one)")
    add_mission_argument(p)
    p.add_argument("--pareto", metavar="PARETO.npz", help="a saved Pareto model (default: the shipped one)")
    p.add_argument("--episodes", type=int, default=500, help="episodes per talent point (default 500)")
    p.add_argument("--points", type=int, default=5, help="points along the fixed range's curve (default 5)")
    p.add_argument("--range", type=float, default=5000.0, dest="range_m", help="the fixed range, m (default 5000)")
    p.add_argument("--long-range", type=float, default=15000.0, help="the long range, m (default 15000)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from swarmjax.study.sensitivity import SensitivityConfig, map_sensitivity, write_sensitivity

    cfg = SensitivityConfig(
        episodes=args.episodes,
        curve_points=args.points,
        range_m=args.range_m,
        long_range_m=args.long_range,
        seed=args.seed,
    )
    if args.pareto is not None and not args.pareto.endswith(".npz"):
        raise SwarmjaxError(f"--pareto wants a .npz file written by `swarmjax pareto`, got {args.pareto!r}")
    result, outcomes = map_sensitivity(args.map, cfg, args.pareto, mission=args.mission)
    write_sensitivity(args.out, result, outcomes)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    lo, hi = result["ci95"]
    km = cfg.range_m / 1000, cfg.long_range_m / 1000
    print(f"range {km[1]:g} km minus {km[0]:g} km (greedy, search and cruise held): "
          f"{result['range_15km_minus_5km']:+.3f} [{lo:+.3f}, {hi:+.3f}]")
    s_lo, s_hi = result["along_5km_spread_ci95"]
    print(f"along the {km[0]:g} km curve (spread {result['along_5km_spread']:.3f} [{s_lo:.3f}, {s_hi:.3f}]):")
    for point in result["along_5km_curve"]:
        t = point["talents"]
        print(f"  search {t['search_speed']:.2f}  cruise {t['cruise_speed_mps']:5.1f} m/s  "
              f"range {t['range_m'] / 1000:5.2f} km  success {point['success']:.3f} "
              f"[{point['ci95'][0]:.3f}, {point['ci95'][1]:.3f}]")
    print(f"wrote {args.out}/sensitivity.json, outcomes.npz and fig_sensitivity.png")
    return 0
