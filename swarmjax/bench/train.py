"""Training throughput: env steps/s of full PPO training (rollout + update), both modes, vs SB3.

swarmjax's number counts everything one ``update`` does: the ``vmap``-ped rollout, GAE and the
minibatch epochs, measured after compilation on an already-running batch of environments. The env
share is the time of the same rollout with random actions and no network, over the time of a
whole update. Stable-Baselines3 PPO (the paper's library) trains on the Gymnasium adapter, one
environment in a Python loop, in a process of its own (:mod:`swarmjax.bench.sb3_process`), twice:
with the paper's GCAPCN encoders at the preset's sizes and swarmjax's epochs and minibatch size
(the like-for-like ratio), and with SB3's default MLP. The headline ratio,
``speedup_best_vs_best``, takes each side in its own best configuration: swarmjax on one device or
``--devices``, whichever trains faster in the round, against SB3 in its plain process.

The roofline (:mod:`swarmjax.bench.roofline`): XLA's count of the network's FLOPs per env step
(rollout forward passes and minibatch gradients), a float32 matmul peak measured in this process
on its devices, the fraction of that peak training reaches (and its gradients alone reach), and
the time 3M env steps could not go under at the peak.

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
from swarmjax.bench.roofline import PAPER_STEPS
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


def run(args) -> dict:
    from swarmjax.bench.roofline import GradientTimer, machine_peak, update_arithmetic
    from swarmjax.bench.sb3_process import Sb3Process
    from swarmjax.train.config import preset
    from swarmjax.train.run import build_env, talent_space

    if args.devices < 1 or args.updates < 1 or args.sb3_steps < 1 or args.rounds < 1:
        raise SwarmjaxError("--devices, --updates, --sb3-steps and --rounds must be at least 1")
    use_devices(args.devices)  # before anything starts JAX
    # SB3 first, so that its process is built while this one compiles (and its JAX sees none of ours).
    sb3 = Sb3Process(args.preset, args.sb3_steps)
    try:
        env = build_env(None)
        timers: dict[str, Callable[[], float]] = {}
        configs = {mode: preset(args.preset, mode=mode) for mode in ("codesign", "fixed")}
        configs = {mode: c.replace(total_steps=c.batch_size * args.updates) for mode, c in configs.items()}
        for mode, config in configs.items():
            timers[mode] = _TrainingTimer(config, env, talent_space(config), args.updates)
        training = timers["codesign"]
        one_seed = jax.tree.map(lambda x: x[0], training.state)
        arithmetic = update_arithmetic(training.compiled.trainer, one_seed, jax.random.PRNGKey(1))
        timers["env_only"] = _RolloutTimer(env, configs["codesign"], training.state)
        timers["gradients_only"] = GradientTimer(training.compiled.trainer, one_seed, jax.random.PRNGKey(1))
        multi = f"codesign_{args.devices}_devices"
        if args.devices > 1:
            config = configs["codesign"]
            timers[multi] = _TrainingTimer(config, env, talent_space(config), args.updates, args.devices)
        if sb3.ready().error is None:
            timers["sb3"], timers["sb3_mlp"] = sb3.timer("gcapcn"), sb3.timer("mlp")
        peak = machine_peak()
        rates = interleave(timers, args.rounds)
    finally:
        sb3.close()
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
    result["paper_3M_steps_s"] = PAPER_STEPS / result["swarmjax_steps_per_s"]
    result.update(_roofline(arithmetic, peak, result))
    result["sb3_error"] = sb3.error
    for name, network in (("sb3", "gcapcn"), ("sb3_mlp", "mlp")):
        result[f"{name}_note"] = sb3.notes.get(network, sb3.error)
        result.setdefault(f"{name}_steps_per_s", None)
    # The headline: each side in its own best configuration and process. Beside it, one device
    # against SB3, and the ratio to SB3's default (cheaper) network.
    for key, ours, theirs in (
        ("speedup_best_vs_best", best, "sb3"),
        ("speedup_one_device", rates["codesign"], "sb3"),
        ("speedup_vs_mlp", best, "sb3_mlp"),
    ):
        ratios = paired_ratios(ours, rates[theirs]) if theirs in rates else None
        result[key] = None if ratios is None else ratios["median"]
        result[f"{key}_range"] = None if ratios is None else [ratios["min"], ratios["max"]]
    result["device"] = device_info()
    if not args.json:
        _print(result)
    return result


def _roofline(arithmetic, peak: dict, result: dict) -> dict[str, Any]:
    """The update's arithmetic against the measured peak (:mod:`swarmjax.bench.roofline`)."""
    achieved = arithmetic.per_step * result["swarmjax_steps_per_s"]
    gradients = arithmetic.gradient_per_step * result["gradients_only_steps_per_s"]
    return {
        "flops_per_step": arithmetic.per_step,
        "flops_per_step_rollout": arithmetic.rollout_per_step,
        "flops_per_step_gradients": arithmetic.gradient_per_step,
        "flops_forward_pass": arithmetic.forward_flops,
        "flops_minibatch_gradient": arithmetic.gradient_flops,
        "peak_flops": peak["flops"],
        "peak_flops_in_process": peak["in_process"]["flops"],
        "peak_flops_plain_process": peak["plain_process"],
        "peak_note": f"float32 {peak['in_process']['size']}^2 matmul, the best of this process and a plain one",
        "achieved_flops": achieved,
        "fraction_of_peak": achieved / peak["flops"],
        "gradient_flops_per_s": gradients,
        "gradient_fraction_of_peak": gradients / peak["flops"],
        "paper_3M_steps_floor_s": PAPER_STEPS * arithmetic.per_step / peak["flops"],
    }


def _print(result: dict) -> None:
    for name, values in result["per_round_steps_per_s"].items():
        rounds = " / ".join(f"{v:,.0f}" for v in values)
        print(f"{name + '_steps_per_s':>32}: {result[name + '_steps_per_s']:,.0f}  (rounds: {rounds})")
    for name in ("sb3", "sb3_mlp"):
        if result[f"{name}_steps_per_s"] is None:
            print(f"{name + '_steps_per_s':>32}: n/a")
    print(f"{'env share of time':>32}: {result['env_fraction']:.0%}")
    keys = ("flops_per_step", "flops_per_step_rollout", "flops_per_step_gradients")
    mflops = {key: result[key] / 1e6 for key in keys}
    print(
        f"{'network FLOPs per env step':>32}: {mflops['flops_per_step']:,.2f} M (rollout "
        f"{mflops['flops_per_step_rollout']:,.2f} M, gradients {mflops['flops_per_step_gradients']:,.2f} M)"
    )
    print(f"{'measured peak':>32}: {result['peak_flops'] / 1e9:,.0f} GFLOP/s ({result['peak_note']})")
    print(f"{'training':>32}: {result['achieved_flops'] / 1e9:,.1f} GFLOP/s, {result['fraction_of_peak']:.0%} of peak")
    print(f"{'gradients alone':>32}: {result['gradient_flops_per_s'] / 1e9:,.1f} GFLOP/s, "
          f"{result['gradient_fraction_of_peak']:.0%} of peak")
    print(f"{'paper 3M steps':>32}: {result['paper_3M_steps_s'] / 60:.1f} min "
          f"(at peak: {result['paper_3M_steps_floor_s'] / 60:.1f} min; paper: 160 h)")
    labels = (
        ("speedup_best_vs_best", "sb3_note", "vs SB3, each at its best"),
        ("speedup_one_device", "sb3_note", "vs SB3, one device"),
        ("speedup_vs_mlp", "sb3_mlp_note", "vs SB3 (its MLP)"),
    )
    for key, note_key, label in labels:
        value, span = result[key], result[f"{key}_range"]
        text = f"n/a ({result[note_key]})" if value is None else f"{value:.0f}x (rounds {span[0]:.0f}-{span[1]:.0f}x)"
        print(f"{label:>32}: {text}")
