"""``swarmjax finalize RUN | --talents S,C,R``: the morphology for learned talents by MDPSO (step d)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from swarmjax.errors import SwarmjaxError
from swarmjax.io import dumps

TALENT_KEYS = ("search_speed", "cruise_speed_mps", "range_m")


def register(sub) -> None:
    p = sub.add_parser("finalize", help="find the quadcopter design for learned talents (MDPSO)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("run", nargs="?", help="a training run directory holding talents.json")
    src.add_argument("--talents", metavar="S,C,R", help="search speed, cruise speed (m/s), range (m)")
    p.add_argument("--out", help="where to write the design (default RUN/morphology.json; none with --talents)")
    p.add_argument("--pop", type=int, default=150, help="swarm size (default 150)")
    p.add_argument("--iters", type=int, default=80, help="iterations (default 80)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.set_defaults(func=_run)


def parse_talents(text: str) -> list[float]:
    """``S,C,R`` as three finite numbers."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise SwarmjaxError(f"--talents {text!r} must be three finite numbers: search speed, cruise m/s, range m")
    return values


def read_talents(run: Path) -> list[float]:
    """The learned talents in ``RUN/talents.json``."""
    path = run / "talents.json"
    try:
        data = json.loads(path.read_text())
        values = [float(data[k]) for k in TALENT_KEYS]
    except FileNotFoundError:
        raise SwarmjaxError(f"{path} does not exist; train a co-design policy into {run} first") from None
    except (ValueError, KeyError, TypeError) as err:
        raise SwarmjaxError(f"{path} must be a JSON object with numbers {list(TALENT_KEYS)} ({err})") from None
    if not all(math.isfinite(v) for v in values):
        raise SwarmjaxError(f"{path} holds non-finite talents {values}; the training run diverged")
    return values


def _run(args: argparse.Namespace) -> int:
    if args.pop < 2 or args.iters < 1:
        raise SwarmjaxError(f"need --pop >= 2 and --iters >= 1, got {args.pop} and {args.iters}")
    target = parse_talents(args.talents) if args.talents else read_talents(Path(args.run))
    out = args.out or (str(Path(args.run) / "morphology.json") if args.run else None)
    import jax

    from swarmjax.design import mdpso
    from swarmjax.io import write_json

    t0 = time.perf_counter()
    result = mdpso.finalize(target, key=jax.random.PRNGKey(args.seed), pop_size=args.pop, n_iter=args.iters)
    elapsed = time.perf_counter() - t0
    record = {
        "design": result.design,
        "talents": dict(zip(TALENT_KEYS, map(float, result.talents))),
        "target": dict(zip(TALENT_KEYS, target)),
        "error": result.error,
        "reached": bool(result.reached),
        "tolerance": mdpso.REACHED_TOLERANCE,
        "mdpso": {"pop": args.pop, "iters": args.iters, "seed": args.seed, "time_s": round(elapsed, 3)},
    }
    if out:
        write_json(out, record)
    if args.json:
        sys.stdout.write(dumps(record, indent=2) + "\n")
        return 0
    print(f"MDPSO pop {args.pop} x {args.iters} iterations: {elapsed:.2f} s (compilation included)")
    print("design:")
    for name, value in result.design.items():
        print(f"  {name:24s} {value:10.4g}")
    print(f"{'talent':24s} {'target':>10s} {'achieved':>10s}")
    for key, want, got in zip(TALENT_KEYS, target, result.talents):
        print(f"  {key:22s} {want:10.4g} {float(got):10.4g}")
    print(f"normalised talent error {result.error:.4g} (tolerance {mdpso.REACHED_TOLERANCE})")
    if not result.reached:
        print("target NOT reachable: no feasible design found has these talents; the design above is the "
              "closest feasible one")
    if out:
        print(f"wrote {out}")
    return 0
