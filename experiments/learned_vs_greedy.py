"""A trained run's policies against the greedy commander, flown with the same talents: on the
test bank scenario by scenario, and on the run's own training distribution.

Each training seed's policy and greedy fly that seed's learned talents, so the body is the same
and only the tactics differ. Both are scored on success and on the paper's reward (Eq. 12), the
quantity PPO maximises. Writes ``OUT`` (JSON) and prints one line per seed and the test scenarios
where the two differ most:

    python experiments/learned_vs_greedy.py runs/quick/train_codesign --out runs/quick/learned_vs_greedy.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a training run directory (swarmjax train --out RUN)")
    parser.add_argument("--test-episodes", type=int, default=25, help="episodes per test scenario and seed")
    parser.add_argument("--train-episodes", type=int, default=2000, help="training-distribution episodes per seed")
    parser.add_argument("--seed", type=int, default=100, help="PRNG seed of the episodes")
    parser.add_argument("--out", required=True, help="JSON file to write")
    args = parser.parse_args()
    from swarmjax.errors import SwarmjaxError
    from swarmjax.train.run import read_meta

    try:
        if args.test_episodes < 1 or args.train_episodes < 1:
            raise SwarmjaxError("--test-episodes and --train-episodes must be at least 1")
        meta = read_meta(args.run)
    except SwarmjaxError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    import jax
    import numpy as np

    from swarmjax.env import greedy_policy
    from swarmjax.io import write_json
    from swarmjax.scenario.banks import outside_ranges, scenario_bank
    from swarmjax.study.evaluate import Entrant, evaluate_entrants
    from swarmjax.study.trained import run_entrant
    from swarmjax.train.config import TrainConfig
    from swarmjax.train.run import training_env

    train_env = training_env(TrainConfig.from_dict(meta["train"]), meta["map"])
    env = train_env.env
    test_bank = scenario_bank(env.city, env.config, "test")
    banks = {"test": test_bank, "train": train_env.env.generator}
    episodes = {"test": args.test_episodes * len(test_bank), "train": args.train_episodes}
    learned, _ = run_entrant(args.run)
    # Greedy flies each seed's learned talents; tested in one program with the run, every seed of
    # both meets the same episodes.
    greedy = Entrant(lambda _p, k, obs: greedy_policy(k, obs), seeds=learned.seeds, talents=learned.talents)
    entrants = {"learned": learned, "greedy": greedy}
    results = {
        split: evaluate_entrants(env, entrants, scenarios=bank, episodes=episodes[split], key=jax.random.key(args.seed))
        for split, bank in banks.items()
    }
    rows = [
        {"seed": seed, "talents": np.asarray(learned.talents[seed]).tolist()}
        | {f"{split}_{name}{suffix}": result[name]["per_seed"][seed][metric]
           for split, result in results.items() for name in entrants
           for suffix, metric in (("", "success_rate"), ("_reward", "reward_mean"))}
        for seed in range(learned.seeds)
    ]
    for row in rows:
        print(f"seed {row['seed']}: test bank learned {row['test_learned']:.3f} greedy {row['test_greedy']:.3f} "
              f"(reward {row['test_learned_reward']:.3f} / {row['test_greedy_reward']:.3f}); training distribution "
              f"learned {row['train_learned']:.3f} greedy {row['train_greedy']:.3f} "
              f"(reward {row['train_learned_reward']:.3f} / {row['train_greedy_reward']:.3f})")
    per_scenario = {name: np.asarray(results["test"][name]["per_scenario_success"]) for name in entrants}
    gap = per_scenario["learned"] - per_scenario["greedy"]
    summary = {split: {name: results[split][name]["success_rate"] for name in entrants} for split in banks}
    # The paper's reward (Eq. 12) is what PPO maximises; success is one of its terms.
    summary["reward"] = {split: {name: results[split][name]["reward_mean"] for name in entrants} for split in banks}
    summary["test_scenarios_equal"] = int((np.abs(gap) < 0.05).sum())
    # Test scenarios with counts the training distribution never draws, met out of distribution.
    outside = np.array([bool(o) for o in outside_ranges(test_bank, env.config)])
    for where, pick in (("test_inside_training_ranges", ~outside), ("test_outside_training_ranges", outside)):
        summary[where] = {"scenarios": int(pick.sum())} | {
            name: float(rates[pick].mean()) for name, rates in per_scenario.items()
        }
    summary["test_per_scenario"] = {name: rates.tolist() for name, rates in per_scenario.items()}
    write_json(Path(args.out), {"run": str(args.run), "episodes": episodes, "summary": summary, "per_seed": rows})
    for split, label in (("test", "test bank"), ("train", "training distribution")):
        success, reward = summary[split], summary["reward"][split]
        print(f"mean, {label}: success learned {success['learned']:.3f} greedy {success['greedy']:.3f}; "
              f"reward learned {reward['learned']:.3f} greedy {reward['greedy']:.3f}")
    for where in ("test_inside_training_ranges", "test_outside_training_ranges"):
        part = summary[where]
        print(f"{where.replace('_', ' ')} ({part['scenarios']} scenarios): learned {part['learned']:.3f} "
              f"greedy {part['greedy']:.3f}")
    print(f"{summary['test_scenarios_equal']} of {gap.size} test scenarios within 0.05; the largest gaps "
          "(learned minus greedy): " + ", ".join(f"{i}: {gap[i]:+.2f}" for i in np.argsort(-np.abs(gap))[:8]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
