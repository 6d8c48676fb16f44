"""``swarmjax train``: talent-infused PPO (or the fixed-design baseline) on a map, with checkpoints.

    swarmjax train --mode codesign|fixed [--map MAP.npz] [--pareto MODEL.npz] [--preset quick|paper] [--steps N]
                   [--train-scenarios S] [--seeds K] [--devices N|auto] [--set FIELD=VALUE ...]
                   [--coordinator HOST:PORT|auto --num-processes P --process-id I] --out RUN [--resume]

Several processes (one per host, say) train one run together: start the same command in each,
with the same ``--coordinator`` (process 0's address) and ``--out`` (a directory they share);
``--devices`` then counts the devices of all of them.
"""

from __future__ import annotations

import argparse
import sys

from swarmjax.commands import add_mission_argument
from swarmjax.train.config import MODES, PRESETS


def register(sub) -> None:
    p = sub.add_parser("train", help="train the talent-infused policy (or the fixed-design baseline)")
    p.add_argument("--mode", choices=MODES, required=True, help="codesign: learn talents too; fixed: the 5 km baseline")
    p.add_argument(
        "--map", metavar="MAP", help="compiled MAP.npz or an embedded map: buffalo (default), helsinki, kotka"
    )
    p.add_argument(
        "--pareto", metavar="MODEL.npz",
        help="talent Pareto model from `swarmjax pareto` (decoder and fixed design; default: the shipped one)",
    )
    p.add_argument("--preset", choices=tuple(PRESETS), default="quick", help="hyper-parameters (default: quick)")
    p.add_argument("--steps", type=int, metavar="N", help="environment decisions per seed (default: the preset's)")
    p.add_argument(
        "--train-scenarios", type=int, metavar="S",
        help="training bank size, 1-1000 (default: the preset's: quick 1,000, paper the paper's 30)",
    )
    p.add_argument("--seeds", type=int, default=1, metavar="K", help="independent seeds trained together (vmap)")
    p.add_argument("--seed", type=int, default=0, help="base PRNG seed")
    p.add_argument(
        "--devices", default="1", metavar="N|auto",
        help="shard the environment batch over N devices (auto: every accelerator, or one host device per CPU core)",
    )
    p.add_argument(
        "--coordinator", metavar="HOST:PORT|auto",
        help="train together with other processes (hosts) through jax.distributed: process 0's address, "
        "the same in every process (auto: read it from the cluster, e.g. SLURM)",
    )
    p.add_argument("--num-processes", type=int, metavar="P", help="processes in the run (with --coordinator HOST:PORT)")
    p.add_argument(
        "--process-id", type=int, metavar="I", help="this process's rank, 0..P-1 (with --coordinator HOST:PORT)"
    )
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
        help="any other TrainConfig field (repeatable), e.g. --set lr=5e-4 --set greedy_prior=6",
    )
    add_mission_argument(p)
    p.add_argument("--out", required=True, metavar="RUN", help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    p.add_argument(
        "--checkpoint-every", type=float, default=60.0, metavar="SECONDS", help="seconds between checkpoints"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the learned talents as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import jax

    from swarmjax.devices import join_processes, parse_devices
    from swarmjax.env.types import TALENT_NAMES
    from swarmjax.errors import SwarmjaxError
    from swarmjax.io import dumps, io_errors
    from swarmjax.train.config import parse_overrides, preset
    from swarmjax.train.run import train_run

    if args.seeds < 1:
        raise SwarmjaxError("--seeds must be at least 1")
    flags = {
        "mode": "use --mode", "total_steps": "use --steps", "train_scenarios": "use --train-scenarios",
        "mission": "use --mission",
    }
    overrides = dict(parse_overrides(args.overrides, flags), mode=args.mode)
    if args.steps is not None:
        overrides["total_steps"] = args.steps
    if args.train_scenarios is not None:
        overrides["train_scenarios"] = args.train_scenarios
    if args.mission is not None:
        overrides["mission"] = args.mission
    config = preset(args.preset, **overrides)
    processes = join_processes(args.coordinator, args.num_processes, args.process_id)
    devices = parse_devices(args.devices, config.num_envs, processes)
    with io_errors():
        talents = train_run(
            args.out,
            config,
            map_path=args.map,
            pareto_model=args.pareto,
            seeds=args.seeds,
            devices=devices,
            seed=args.seed,
            resume=args.resume,
            checkpoint_every_s=args.checkpoint_every,
            progress=not args.no_progress,
        )
    if jax.process_index() != 0:
        return 0
    if args.json:
        sys.stdout.write(dumps(talents, indent=2) + "\n")
    else:
        learned = ", ".join(f"{name} {talents[name]:.4g}" for name in TALENT_NAMES)
        sys.stdout.write(f"{talents['mode']} run, seed {talents['seed']}: {learned} ({args.out}/talents.json)\n")
    return 0
