"""Every order a trained policy and the greedy commander give on one test scenario, side by side.

A test-bank mean says which commander rescues more often; this says how they differ where they
do. Both fly the chosen seed's learned talents through the same episodes (same keys) of test
scenario ``--scenario``, and every order is logged: mission time, platoon, path class, suspect,
whether it is the victim's building, whether the victim was located yet, and the street node the
platoon left from. Prints each commander's outcome, its most frequent kinds of order, and when
and from where its UGVs were sent to the victim; ``--out`` also writes the log as JSON:

    python experiments/scenario_orders.py runs/quick/train_codesign --scenario 1
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

#: Path class names by action index // B.
CLASSES = ("aggressive", "normal", "cautious")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a training run directory (swarmjax train --out RUN)")
    parser.add_argument("--scenario", type=int, required=True, help="test-bank scenario index")
    parser.add_argument("--episodes", type=int, default=25, help="episodes per commander")
    parser.add_argument("--seed-index", type=int, default=0, help="which of the run's training seeds")
    parser.add_argument("--out", help="JSON file for the order log")
    args = parser.parse_args()
    from swarmjax.errors import SwarmjaxError
    from swarmjax.train.run import read_meta

    try:
        if args.episodes < 1:
            raise SwarmjaxError("--episodes must be at least 1")
        meta = read_meta(args.run)
        seeds = int(meta.get("seeds", 1))
        if not 0 <= args.seed_index < seeds:
            raise SwarmjaxError(f"--seed-index must be in 0..{seeds - 1}, got {args.seed_index}")
    except SwarmjaxError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    import jax
    import jax.numpy as jnp
    import numpy as np

    from swarmjax.env import greedy_policy
    from swarmjax.env.types import EnvParams
    from swarmjax.io import write_json
    from swarmjax.scenario.banks import scenario_bank
    from swarmjax.train.config import TrainConfig
    from swarmjax.train.run import load_policy, training_env

    env = training_env(TrainConfig.from_dict(meta["train"]), meta["map"]).env
    bank = scenario_bank(env.city, env.config, "test")
    if not 0 <= args.scenario < len(bank):
        print(f"error: --scenario must be in 0..{len(bank) - 1}, got {args.scenario}", file=sys.stderr)
        return 2
    learned, talents = load_policy(args.run, args.seed_index)
    scenario = jax.tree.map(lambda x: x[args.scenario], bank.scenarios)
    n_bld, n_uav, goal = env.config.n_bld, env.config.n_uav, int(scenario.goal)
    reset = jax.jit(lambda key: env.reset_to(key, EnvParams(talents=jnp.asarray(talents)), scenario))
    step = jax.jit(env.step)
    commanders = {"learned": learned, "greedy": jax.jit(greedy_policy)}

    def play(policy, episode: int) -> dict:
        state, ts = reset(jax.random.key(episode))
        orders = []
        while not bool(state.done):
            obs = ts.observation
            action, me = int(policy(None, obs)), int(state.acting)
            orders.append({
                "time_s": round(float(state.time), 1),
                "platoon": ("UAV" if me < n_uav else "UGV") + str(me if me < n_uav else me - n_uav),
                "path_class": CLASSES[action // n_bld],
                "suspect": action % n_bld,
                "to_victim": action % n_bld == goal,
                "victim_located": bool(np.max(np.asarray(obs.buildings[:, 2])) > 0.999),
                "from_node": int(state.platoons.node[me]),
            })
            state, ts = step(state, action)
        return {"rescued": bool(state.search.rescued), "end_s": round(float(state.time), 1), "orders": orders}

    log = {name: [play(policy, e) for e in range(args.episodes)] for name, policy in commanders.items()}
    print(f"scenario {args.scenario}: {bank.descriptions[args.scenario]}")
    for name, episodes in log.items():
        rescued = sum(e["rescued"] for e in episodes)
        kinds = Counter(
            (o["platoon"][:3], o["path_class"], "victim" if o["to_victim"] else "other")
            for e in episodes for o in e["orders"]
        )
        print(f"{name}: rescued {rescued} of {len(episodes)}, missions over at "
              f"{np.mean([e['end_s'] for e in episodes]):.0f} s on average; orders: "
              + ", ".join(f"{' '.join(k)} x{n}" for k, n in kinds.most_common(6)))
        sent = [o for e in episodes for o in e["orders"] if o["platoon"].startswith("UGV") and o["to_victim"]]
        if sent:
            print(f"  UGVs sent to the victim: {len(sent)} orders, at {np.median([o['time_s'] for o in sent]):.0f} s "
                  f"(median), {sum(not o['victim_located'] for o in sent)} before it was located; from nodes "
                  + ", ".join(f"{node} x{n}" for node, n in Counter(o["from_node"] for o in sent).most_common(4)))
    if args.out:
        write_json(Path(args.out), {"run": str(args.run), "scenario": args.scenario,
                                    "seed_index": args.seed_index, "episodes": log})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
