"""``swarmjax evaluate (RUN | --policy random|greedy)``: success, reward, survival, completion time.

Prints a short table, or with ``--json`` one JSON object with the SPEC section 7 keys and the
``critical_path`` (how the mission time splits, successes and failures apart, and why the
failures failed: :func:`swarmjax.study.critical_path.critical_path_summary`). A RUN is
tested as in the paper's testing phase: deterministic actions and talents, every training seed,
95 % intervals from a bootstrap over the seeds, the bank's scenarios and their episodes.
``--talents S,C,R`` flies a baseline commander with that design instead of the environment's
default: a policy-free check of how much the body matters on a bank (if the greedy commander's
success does not move with the talents, no co-design can gain there).
``--replay`` draws one episode of the first bank scenario to a PNG, or animates it decision by
decision as a GIF (or an MP4 where ffmpeg is installed).

A RUN is tested on the map it was trained on; ``--map`` naming another one needs ``--transfer``,
and the JSON then says ``"transfer": true``.
"""

from __future__ import annotations

import argparse
import sys

from swarmjax.commands import add_mission_argument
from swarmjax.errors import SwarmjaxError


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a policy on the train or test scenarios")
    p.add_argument("run", nargs="?", metavar="RUN", help="a training run directory (swarmjax train --out RUN)")
    p.add_argument("--policy", choices=("random", "greedy"), help="a baseline policy instead of a RUN")
    p.add_argument(
        "--map", metavar="MAP",
        help="compiled MAP.npz or an embedded map: buffalo, helsinki, kotka (default: a RUN's own map, else buffalo)",
    )
    p.add_argument("--transfer", action="store_true", help="test a RUN on another --map than it was trained on")
    add_mission_argument(p)
    p.add_argument("--scenarios", choices=("test", "train"), default="test")
    p.add_argument(
        "--talents", metavar="S,C,R", help="with --policy: the design it flies (search speed, cruise m/s, range m)"
    )
    p.add_argument("--episodes", type=int, default=250, help="episodes per seed (default 250)")
    p.add_argument(
        "--seeds", type=int, default=5, help="independent seeds, resampled by the 95%% intervals (default 5)"
    )
    p.add_argument("--seed", type=int, default=0, help="base PRNG seed")
    p.add_argument(
        "--replay", metavar="OUT.png|OUT.gif|OUT.mp4",
        help="also draw one episode of the first scenario: a picture (.png), an animation (.gif; .mp4 with ffmpeg)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if (args.run is None) == (args.policy is None):
        raise SwarmjaxError("give either a RUN directory or --policy random|greedy")
    if args.episodes < 1 or args.seeds < 1:
        raise SwarmjaxError("--episodes and --seeds must be at least 1")
    if args.replay and not args.replay.lower().endswith((".png", ".gif", ".mp4")):
        raise SwarmjaxError(f"--replay {args.replay!r} must end in .png, .gif or .mp4")
    if args.talents is not None and args.run is not None:
        raise SwarmjaxError("--talents is for --policy; a RUN flies the talents it learned")
    if args.transfer and args.run is None:
        raise SwarmjaxError("--transfer is for a RUN (tested on another map than its own)")
    from swarmjax.io import io_errors

    with io_errors():
        return _evaluate(args)


def _evaluate(args: argparse.Namespace) -> int:
    import jax

    from swarmjax.env import SwarmEnv, greedy_policy, random_policy
    from swarmjax.env.types import TALENT_NAMES
    from swarmjax.maps import DEFAULT_MAP, open_map
    from swarmjax.io import check_output_file, dumps
    from swarmjax.scenario.missions import get_mission, mission_bank
    from swarmjax.study.evaluate import evaluate

    if args.replay:
        check_output_file(args.replay)  # before the evaluation, whose results a bad path would lose
    map_spec, transfer = args.map, False
    if args.run is not None:
        from swarmjax.train.run import evaluation_map

        map_spec, transfer = evaluation_map(args.run, args.map, args.transfer)
    mission = args.mission
    if args.run is not None:
        from swarmjax.train.run import run_mission

        mission = run_mission(args.run, args.mission)
    city, bank = mission_bank(open_map(map_spec)[0], mission, args.scenarios)
    config = get_mission(mission).config
    env = SwarmEnv(city, config, bank.generator())
    key = jax.random.key(args.seed)
    # A replay is episode 0 of the (chosen) seed: scenario 0, recorded by the evaluation itself.
    replay = 0 if args.replay else None
    if args.run is not None:
        from swarmjax.study.trained import evaluate_run

        result = evaluate_run(args.run, env, bank.generator(), episodes=args.episodes, key=key, replay=replay)
        name = f"trained ({result['mode']})"
    else:
        from swarmjax.commands.finalize import parse_talents

        name = args.policy
        policy = {"random": random_policy, "greedy": greedy_policy}[args.policy]
        talents = None if args.talents is None else parse_talents(args.talents)
        params = env.default_params() if talents is None else env.make_params(talents)
        result = evaluate(
            env,
            policy,
            scenarios=bank,
            episodes=args.episodes,
            seeds=args.seeds,
            key=key,
            params_fn=lambda _k: params,
            replay=None if replay is None else (0, replay),
        )
        result["talents"] = dict(zip(TALENT_NAMES, map(float, params.talents)))
    result |= {
        "policy": name, "mission": get_mission(mission).name, "scenarios": args.scenarios, "bank": bank.source,
        "map": map_spec or DEFAULT_MAP,
    }
    if args.run is not None:
        result["transfer"] = transfer
    if args.replay:
        from swarmjax.env.render import animate, plot_replay
        from swarmjax.figures import save_png

        title, episode = f"{name} on {args.scenarios} scenario 0", result.pop("replay")
        if args.replay.lower().endswith(".png"):
            save_png(plot_replay(city, episode, title=title), args.replay)
        else:
            animate(args.replay, city, episode, title=title)
        result["replay"] = args.replay
    if args.json:
        sys.stdout.write(dumps(result, indent=2) + "\n")
    else:
        fmt = lambda v: "n/a" if v is None else f"{v:.3f}"  # noqa: E731
        sys.stdout.write(f"{name} policy, {result['episodes']} episodes on the {args.scenarios} bank "
                         "(95% CI: bootstrap over seeds, scenarios and episodes; seeds: t over the seeds' means)\n")
        for name in ("success_rate", "reward_mean", "survival_rate", "completion_time_s"):
            (lo, hi), (seeds_lo, seeds_hi) = result["ci95"][name], result["ci95_seeds"][name]
            sys.stdout.write(f"  {name:18s} {fmt(result[name]):>9s}  95% CI [{fmt(lo)}, {fmt(hi)}]  "
                             f"seeds [{fmt(seeds_lo)}, {fmt(seeds_hi)}]\n")
        path = result["critical_path"]
        for group in ("successful", "failed"):
            split = path[group]["split_s"] or {}
            parts = ", ".join(f"{part} {seconds:.1f}" for part, seconds in split.items())
            sys.stdout.write(f"  critical path, {group} ({path[group]['episodes']}): {parts or 'none'} s\n")
        causes = ", ".join(f"{cause} {c['count']}" for cause, c in path["failure_causes"].items() if c["count"])
        sys.stdout.write(f"  failure causes: {causes or 'none'}\n")
    return 0
