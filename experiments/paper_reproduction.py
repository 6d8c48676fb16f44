"""The paper's case study (section 5) at the paper's scale, set beside the paper's numbers.

Runs the ``paper`` preset's whole co-design study (:func:`swarmjax.study.codesign.run_codesign`:
the paper's network, 3M decisions per training seed, the paper's 30 training scenarios, the 5 km
fixed design, MDPSO, the 40-scenario test bank) and prints its "Against the paper" table: test
success of both designs, which way the learned talents moved, the training cost per episode and
per decision, and the whole study's time. Everything lands in ``OUT`` (``report.md``,
``report.json``'s ``against_paper``, the figures); re-running with the same ``OUT`` reuses the
finished stages, so a killed run resumes.

    python experiments/paper_reproduction.py --seeds 1 --out runs/paper1   # 2.6 h on a 2-core CPU
    python experiments/paper_reproduction.py --out runs/paper3             # 3 seeds: about 7.8 h there
"""

from __future__ import annotations

import argparse
import sys

from swarmjax.devices import parse_devices
from swarmjax.errors import SwarmjaxError
from swarmjax.study.codesign import StudyConfig, run_codesign
from swarmjax.train.config import preset


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="training seeds per policy (default 3)")
    parser.add_argument("--episodes", type=int, default=250, help="test episodes per seed and policy")
    parser.add_argument("--steps", type=int, help="training decisions per seed (default: the paper's 3M)")
    parser.add_argument("--seed", type=int, default=0, help="base PRNG seed")
    # On a 2-core CPU the paper's network trained faster on one host device than on two
    # (677 against 564 decisions/s, README); on an accelerator, 1 is the one GPU.
    parser.add_argument("--devices", default="1", metavar="N|auto", help="devices per training (default 1)")
    parser.add_argument("--out", required=True, help="study folder; re-running with it resumes")
    args = parser.parse_args()
    try:
        cfg = StudyConfig(
            preset="paper", seeds=args.seeds, episodes=args.episodes, steps=args.steps, seed=args.seed,
            devices=parse_devices(args.devices, preset("paper").num_envs),
        )
        report = run_codesign(args.out, cfg)
    except SwarmjaxError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    width = max(len(row["quantity"]) for row in report["against_paper"])
    print(f"{'':{width}s}  {'paper':>16s}  swarmjax")
    for row in report["against_paper"]:
        print(f"{row['quantity']:{width}s}  {row['paper']:>16s}  {row['swarmjax']}")
    print(f"report: {args.out}/report.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
