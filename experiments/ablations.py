"""The ablations of issue 6 and the transfer tests, each variant trained and tested for real.

Writes ``OUT/ablations.json``, ``OUT/ablations.md`` and ``OUT/fig_ablations.png`` (see
:mod:`swarmjax.study.ablations`); re-running with the same ``--out`` reuses finished variants.

    python experiments/ablations.py --preset quick --seeds 3 --out results/ablations
    python experiments/ablations.py --variants codesign,mlp_encoder --transfers kotka --out /tmp/abl
    python experiments/ablations.py --variants codesign --transfers '' --set num_steps=16 --out /tmp/sweep
    python experiments/ablations.py --variants codesign --variant low_lr:lr=5e-4,anneal_lr=false --out /tmp/lr
"""

from __future__ import annotations

import argparse
import sys

from swarmjax.devices import parse_devices
from swarmjax.errors import SwarmjaxError
from swarmjax.study.ablations import TRANSFERS, VARIANTS, AblationConfig, parse_variant, run_ablations
from swarmjax.train.config import parse_overrides, preset


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="quick", help="training preset of every variant (quick|paper)")
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated built-in variants")
    parser.add_argument(
        "--variant", dest="custom", action="append", default=[], metavar="NAME:FIELD=VALUE,...",
        help="one more variant, the TrainConfig fields it changes (repeatable), e.g. --variant low_lr:lr=5e-4",
    )
    parser.add_argument("--transfers", default=",".join(TRANSFERS), help="comma-separated transfer tests ('' for none)")
    parser.add_argument("--map", dest="map_path", help="training map: MAP.npz or an embedded name")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=250)
    parser.add_argument("--steps", type=int, help="training decisions per seed (default: the preset's)")
    parser.add_argument("--seed", type=int, default=0, help="base PRNG seed")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
        help="a TrainConfig field for every variant (repeatable), e.g. --set lr=5e-4",
    )
    parser.add_argument("--devices", default="auto", help="devices per training: N or auto (one per CPU core)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    split = lambda text: tuple(v for v in text.split(",") if v)  # noqa: E731
    try:
        overrides = parse_overrides(args.overrides, {"mode": "the variants set it", "total_steps": "use --steps"})
        cfg = AblationConfig(
            preset=args.preset, variants=split(args.variants), custom=tuple(map(parse_variant, args.custom)),
            transfers=split(args.transfers),
            map_path=args.map_path, seeds=args.seeds, episodes=args.episodes, steps=args.steps,
            overrides=overrides, seed=args.seed,
            devices=parse_devices(args.devices, preset(args.preset, **dict(overrides)).num_envs),
        )
        table = run_ablations(args.out, cfg)
    except SwarmjaxError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for name, row in table.items():
        print(f"{name:28s} success {row['success_rate']:.3f}  ci95 {row['ci95']['success_rate']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
