"""Training throughput: env steps/s of full PPO training (rollout + update), both modes, vs SB3.

swarmjax's number counts everything one ``update`` does: the ``vmap``-ped rollout, GAE and the
minibatch epochs, measured after compilation on an already-running batch of environments. The env
share is the time of the same rollout with random actions and no network, over the time of a
whole update. Stable-Baselines3 PPO (the paper's library) trains on the Gymnasium adapter, one
environment in a Python loop, twice: with the paper's GCAPCN encoders at the preset's sizes and
swarmjax's epochs and minibatch size (the like-for-like ratio), and with SB3's default MLP.
"""

from __future__ import annotations

import time
from typing import Any

import jax

from swarmjax.bench.common import block, device_info
from swarmjax.devices import use_devices
from swarmjax.errors import SwarmjaxError


def add_arguments(parser) -> None:
    parser.add_argument("--preset", choices=("quick", "paper"), default="paper", help="network and batch sizes")
    parser.add_argument("--updates", type=int, default=3, help="PPO updates timed per mode")
    parser.add_argument("--sb3-steps", type=int, default=2048, help="SB3 PPO timesteps timed (one rollout + update)")
    parser.add_argument(
        "--devices", type=int, default=1,
        help="also time training with the env batch split over this many devices (CPU: one per core)",
    )


def _swarmjax_rate(config, env, talents, updates: int, devices: int = 1) -> tuple[float, Any]:
    from swarmjax.train.run import Compiled

    compiled = Compiled(config, env, seeds=1, devices=devices, chunk=updates, decode=talents["decode"])
    state = block(compiled.start(0, codesign=config.codesign, design=talents["fixed_talents"]))
    state, _ = block(compiled.chunk(state))  # compiles, and gets the environments going
    t0 = time.perf_counter()
    state, _ = block(compiled.chunk(state))
    seconds = time.perf_counter() - t0
    return updates * config.batch_size / seconds, state


def _env_rate(env, config, state) -> float:
    """Steps/s of the rollout alone: the same batch and length, random valid actions."""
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

    carry, _ = block(rollout(runner.env_state, runner.obs, jax.random.PRNGKey(0)))
    t0 = time.perf_counter()
    block(rollout(*carry, jax.random.PRNGKey(1)))
    return config.batch_size / (time.perf_counter() - t0)


def _sb3_rate(config, steps: int, network: str) -> tuple[float | None, str]:
    """SB3 PPO steps/s on the Gymnasium adapter.

    ``network="gcapcn"``: the paper's GCAPCN encoders (:mod:`swarmjax.bench.sb3_gcapcn`) at the
    preset's sizes, with swarmjax's epochs and minibatch size, so that only the implementation
    differs. ``"mlp"``: SB3's defaults (a 64-64 MLP, 10 epochs of minibatches of 64).
    """
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        return None, "stable-baselines3 not installed: pip install 'swarmjax[sb3]' (torch==2.13.0)"
    try:
        from swarmjax.env.gym import SwarmGymEnv
    except ImportError as err:
        return None, f"the Gymnasium adapter is not available: {err}"
    from stable_baselines3 import PPO

    n_steps = min(steps, 2048)
    if network == "gcapcn":
        from swarmjax.bench.sb3_gcapcn import GcapcnExtractor

        sizes = {"width": config.width, "moments": config.moments, "hops": config.hops}
        kwargs = {
            "policy_kwargs": {
                "features_extractor_class": GcapcnExtractor, "features_extractor_kwargs": sizes, "net_arch": []
            },
            "n_epochs": config.update_epochs,
            "batch_size": min(config.minibatch_size, n_steps),
        }
        note = (
            f"SB3 PPO, GCAPCN encoders h={config.width}, {config.update_epochs} epochs, one env (the Gymnasium adapter)"
        )
    else:
        kwargs = {"batch_size": 64}
        note = "SB3 PPO, default MultiInputPolicy (64-64 MLP), 10 epochs, one env (the Gymnasium adapter)"
    model = PPO("MultiInputPolicy", SwarmGymEnv(), n_steps=n_steps, verbose=0, device="cpu", **kwargs)
    model.learn(total_timesteps=64)  # builds everything once
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=True)
    return steps / (time.perf_counter() - t0), note


def run(args) -> dict:
    from swarmjax.train.config import preset
    from swarmjax.train.run import build_env, talent_space

    if args.devices < 1 or args.updates < 1 or args.sb3_steps < 1:
        raise SwarmjaxError("--devices, --updates and --sb3-steps must be at least 1")
    use_devices(args.devices)  # before anything starts JAX
    env = build_env(None)
    result: dict[str, Any] = {"preset": args.preset}
    for mode in ("codesign", "fixed"):
        config = preset(args.preset, mode=mode)
        config = config.replace(total_steps=config.batch_size * args.updates)
        rate, state = _swarmjax_rate(config, env, talent_space(config), args.updates)
        result[f"{mode}_steps_per_s"] = rate
        if mode == "codesign":
            env_rate = _env_rate(env, config, state)
            result["env_only_steps_per_s"] = env_rate
            result["env_fraction"] = rate / env_rate
            result["network_fraction"] = 1.0 - rate / env_rate
            result["batch"] = {"num_envs": config.num_envs, "num_steps": config.num_steps}
    result["swarmjax_steps_per_s"] = result["codesign_steps_per_s"]
    if args.devices > 1:
        config = preset(args.preset)
        config = config.replace(total_steps=config.batch_size * args.updates)
        rate, _ = _swarmjax_rate(config, env, talent_space(config), args.updates, args.devices)
        result[f"codesign_{args.devices}_devices_steps_per_s"] = rate
        result["swarmjax_steps_per_s"] = max(rate, result["codesign_steps_per_s"])
    result["paper_3M_steps_s"] = 3_000_000 / result["swarmjax_steps_per_s"]
    config = preset(args.preset)
    sb3, note = _sb3_rate(config, args.sb3_steps, "gcapcn")
    result["sb3_steps_per_s"], result["sb3_note"] = sb3, note
    result["speedup"] = None if sb3 is None else result["swarmjax_steps_per_s"] / sb3
    sb3_mlp, note = _sb3_rate(config, args.sb3_steps, "mlp")
    result["sb3_mlp_steps_per_s"], result["sb3_mlp_note"] = sb3_mlp, note
    result["speedup_vs_mlp"] = None if sb3_mlp is None else result["swarmjax_steps_per_s"] / sb3_mlp
    result["device"] = device_info()
    if not args.json:
        rates = [k for k in result if k.endswith("steps_per_s") and k != "swarmjax_steps_per_s"]
        for key in rates:
            value = result[key]
            print(f"{key:>32}: {'n/a' if value is None else f'{value:,.0f}'}")
        print(f"{'env share of time':>32}: {result['env_fraction']:.0%}")
        print(f"{'paper 3M steps':>32}: {result['paper_3M_steps_s'] / 60:.1f} min (paper: 160 h)")
        labels = (
            ("speedup", "sb3_note", "vs SB3 (same network)"), ("speedup_vs_mlp", "sb3_mlp_note", "vs SB3 (its MLP)")
        )
        for key, note_key, label in labels:
            value = result[key]
            print(f"{label:>32}: {'n/a (' + result[note_key] + ')' if value is None else f'{value:.0f}x'}")
    return result
