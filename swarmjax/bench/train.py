"""Training throughput: env steps/s of full PPO training (rollout + update), both modes, vs SB3.

swarmjax's number counts everything one ``update`` does: the ``vmap``-ped rollout, GAE and the
minibatch epochs, measured after compilation on an already-running batch of environments. The env
share is the time of the same rollout with random actions and no network, over the time of a
whole update. Stable-Baselines3 PPO (the paper's library) trains on the Gymnasium adapter, one
environment in a Python loop, twice: with the paper's GCAPCN encoders at the preset's sizes and
swarmjax's epochs and minibatch size (the like-for-like ratio), and with SB3's default MLP.

Every contender is timed once per round, in turn, for ``--rounds`` rounds: this machine's speed
drifts by up to 2x over minutes, so a ratio is taken within a round and the median over rounds
reported, with its range. A rate is the median over the rounds.
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Callable

import jax

from swarmjax.bench.common import block, device_info, interleave, paired_ratios
from swarmjax.devices import use_devices
from swarmjax.errors import SwarmjaxError


def add_arguments(parser) -> None:
    parser.add_argument("--preset", choices=("quick", "paper"), default="paper", help="network and batch sizes")
    parser.add_argument("--updates", type=int, default=3, help="PPO updates timed per mode")
    parser.add_argument("--sb3-steps", type=int, default=2048, help="SB3 PPO timesteps timed (one rollout + update)")
    parser.add_argument(
        "--rounds", type=int, default=3,
        help="timed rounds; each times every contender once, in turn, and ratios are taken within a round",
    )
    parser.add_argument(
        "--devices", type=int, default=1,
        help="also time training with the env batch split over this many devices (CPU: one per core)",
    )


class _TrainingTimer:
    """One timed call = one compiled chunk of ``updates`` PPO updates; returns env steps/s.

    Built compiled and warmed up (the first chunk compiles and gets the environments going), and
    each call continues from where the last one ended, as training does.
    """

    def __init__(self, config, env, talents, updates: int, devices: int = 1):
        from swarmjax.train.run import Compiled

        self.compiled = Compiled(config, env, seeds=1, devices=devices, chunk=updates, decode=talents["decode"])
        self.steps = updates * config.batch_size
        self.state = block(self.compiled.start(0, codesign=config.codesign, design=talents["fixed_talents"]))
        self.state, _ = block(self.compiled.chunk(self.state))

    def __call__(self) -> float:
        t0 = time.perf_counter()
        self.state, _ = block(self.compiled.chunk(self.state))
        return self.steps / (time.perf_counter() - t0)


class _RolloutTimer:
    """One timed call = the same batch and rollout length with random valid actions and no
    network, continuing from where the last call ended; returns env steps/s."""

    def __init__(self, env, config, state):
        from swarmjax.env import random_policy
        from swarmjax.env.types import EnvParams

        runner = jax.tree.map(lambda x: x[0], state.runner)  # seed 0
        params = EnvParams(talents=runner.env_state.talents)

        @jax.jit
        def rollout(env_state, obs, key):
            def step(carry, k):
                env_state, obs = carry
                action = jax.vmap(random_policy)(jax.random.split(k, config.num_envs), obs)
                env_state, ts = jax.vmap(env.step)(env_state, action, params)
                return (env_state, ts.observation), ts.reward

            return jax.lax.scan(step, (env_state, obs), jax.random.split(key, config.num_steps))

        self.rollout, self.steps = rollout, config.batch_size
        self.key, first = jax.random.split(jax.random.PRNGKey(0))
        self.carry, _ = block(rollout(runner.env_state, runner.obs, first))  # compiles

    def __call__(self) -> float:
        self.key, key = jax.random.split(self.key)
        t0 = time.perf_counter()
        self.carry, _ = block(self.rollout(*self.carry, key))
        return self.steps / (time.perf_counter() - t0)


def _sb3_timer(config, steps: int, network: str) -> tuple[Callable[[], float] | None, str]:
    """A timer of SB3 PPO steps/s on the Gymnasium adapter (one call: ``steps`` timesteps), and its note.

    ``network="gcapcn"``: the paper's GCAPCN encoders (:mod:`swarmjax.bench.sb3_gcapcn`) at the
    preset's sizes, with swarmjax's epochs and minibatch size, so that only the implementation
    differs. ``"mlp"``: SB3's defaults (a 64-64 MLP, 10 epochs of minibatches of 64).
    """
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        return None, "stable-baselines3 not installed: pip install 'swarmjax[sb3]' (torch's CPU wheel skips CUDA)"
    try:
        from swarmjax.env.gym import SwarmGymEnv
    except ImportError as err:
        return None, f"the Gymnasium adapter is not available: {err}"
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    n_steps = min(steps, 2048)
    if network == "gcapcn":
        from swarmjax.bench.sb3_gcapcn import GcapcnExtractor

        net = config.network
        sizes = {"width": net.width, "moments": net.moments, "hops": net.hops}
        kwargs = {
            "policy_kwargs": {
                "features_extractor_class": GcapcnExtractor, "features_extractor_kwargs": sizes, "net_arch": []
            },
            "n_epochs": config.update_epochs,
            "batch_size": min(config.minibatch_size, n_steps),
        }
        note = (
            f"SB3 PPO, GCAPCN encoders h={net.width}, {config.update_epochs} epochs, one env (the Gymnasium adapter)"
        )
    else:
        kwargs = {"batch_size": 64}
        note = "SB3 PPO, default MultiInputPolicy (64-64 MLP), 10 epochs, one env (the Gymnasium adapter)"
    model = PPO("MultiInputPolicy", SwarmGymEnv(), n_steps=n_steps, verbose=0, device="cpu", **kwargs)
    # Without a logger of its own, every learn() call makes SB3 create an empty SB3-<time> directory in /tmp.
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=64)  # builds everything once

    def once() -> float:
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=True)
        return steps / (time.perf_counter() - t0)

    return once, note


def run(args) -> dict:
    from swarmjax.train.config import preset
    from swarmjax.train.run import build_env, talent_space

    if args.devices < 1 or args.updates < 1 or args.sb3_steps < 1 or args.rounds < 1:
        raise SwarmjaxError("--devices, --updates, --sb3-steps and --rounds must be at least 1")
    use_devices(args.devices)  # before anything starts JAX
    env = build_env(None)
    timers: dict[str, Callable[[], float]] = {}
    configs = {mode: preset(args.preset, mode=mode) for mode in ("codesign", "fixed")}
    configs = {mode: c.replace(total_steps=c.batch_size * args.updates) for mode, c in configs.items()}
    for mode, config in configs.items():
        timers[mode] = _TrainingTimer(config, env, talent_space(config), args.updates)
    timers["env_only"] = _RolloutTimer(env, configs["codesign"], timers["codesign"].state)
    multi = f"codesign_{args.devices}_devices"
    if args.devices > 1:
        config = configs["codesign"]
        timers[multi] = _TrainingTimer(config, env, talent_space(config), args.updates, args.devices)
    notes = {}
    for name, network in (("sb3", "gcapcn"), ("sb3_mlp", "mlp")):
        timer, notes[name] = _sb3_timer(preset(args.preset), args.sb3_steps, network)
        if timer is not None:
            timers[name] = timer
    rates = interleave(timers, args.rounds)
    # Per round, swarmjax's rate is its best way of training (one device or several).
    best = [max(pair) for pair in zip(rates["codesign"], rates.get(multi, rates["codesign"]))]
    config = configs["codesign"]
    result: dict[str, Any] = {
        "preset": args.preset,
        "rounds": args.rounds,
        "batch": {"num_envs": config.num_envs, "num_steps": config.num_steps},
        **{f"{name}_steps_per_s": statistics.median(values) for name, values in rates.items()},
        "swarmjax_steps_per_s": statistics.median(best),
        "per_round_steps_per_s": rates,
    }
    env_share = paired_ratios(rates["codesign"], rates["env_only"])
    result["env_fraction"] = env_share["median"]
    result["network_fraction"] = 1.0 - env_share["median"]
    result["paper_3M_steps_s"] = 3_000_000 / result["swarmjax_steps_per_s"]
    for name, key in (("sb3", "speedup"), ("sb3_mlp", "speedup_vs_mlp")):
        result[f"{name}_note"] = notes[name]
        ratios = paired_ratios(best, rates[name]) if name in rates else None
        result[key] = None if ratios is None else ratios["median"]
        result[f"{key}_range"] = None if ratios is None else [ratios["min"], ratios["max"]]
        result.setdefault(f"{name}_steps_per_s", None)
    result["device"] = device_info()
    if not args.json:
        _print(result)
    return result


def _print(result: dict) -> None:
    for name, values in result["per_round_steps_per_s"].items():
        rounds = " / ".join(f"{v:,.0f}" for v in values)
        print(f"{name + '_steps_per_s':>32}: {result[name + '_steps_per_s']:,.0f}  (rounds: {rounds})")
    for name in ("sb3", "sb3_mlp"):
        if result[f"{name}_steps_per_s"] is None:
            print(f"{name + '_steps_per_s':>32}: n/a")
    print(f"{'env share of time':>32}: {result['env_fraction']:.0%}")
    print(f"{'paper 3M steps':>32}: {result['paper_3M_steps_s'] / 60:.1f} min (paper: 160 h)")
    labels = (("speedup", "sb3_note", "vs SB3 (same network)"), ("speedup_vs_mlp", "sb3_mlp_note", "vs SB3 (its MLP)"))
    for key, note_key, label in labels:
        value, span = result[key], result[f"{key}_range"]
        text = f"n/a ({result[note_key]})" if value is None else f"{value:.0f}x (rounds {span[0]:.0f}-{span[1]:.0f}x)"
        print(f"{label:>32}: {text}")
