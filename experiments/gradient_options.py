"""Options for the speed of the minibatch gradients, timed in alternated rounds in one process.

Each option is a variant of the committed program: another way of computing the GCAPCN capsule
layer (the same function), other XLA options, or another minibatch split (a recipe change). Each
is compiled once; then every round times one epoch of minibatch gradients of each option in turn,
on a real rollout (``swarmjax.bench.roofline.GradientTimer``), and the ratio to the committed
program is taken within the round. The profile of the committed program (its time per kind of
XLA kernel) closes the run. ``docs/training.md`` holds the table these runs gave.

    python experiments/gradient_options.py --preset paper --rounds 3 --out runs/paper_gradient_options.json
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import re
import statistics
import tempfile

import flax.linen as nn
import jax
import jax.numpy as jnp

import swarmjax.bench.roofline as roofline
import swarmjax.policy.gcapcn as gcapcn
from swarmjax._compile import FAST_COMPILE, RUN_ONCE, cpu_tuned_jit
from swarmjax.policy.dense import project
from swarmjax.train.config import preset
from swarmjax.train.ppo import make_trainer
from swarmjax.train.run import talent_space, training_env

COMMITTED = gcapcn._Capsules


def _capsule_kernels(module: nn.Module) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The committed layer's parameters (same names, shapes and initialisation)."""
    h, n_p, n_k = module.width, module.moments, module.hops + 1
    kernel = module.param("kernel", nn.initializers.lecun_normal(), (n_p * n_k * h, h))
    bias = module.param("bias", nn.initializers.zeros, (h,))
    return kernel.reshape(n_p, n_k, h, h).transpose(0, 2, 1, 3), bias  # [p, h_in, k, h_out]


def _horner(g: jnp.ndarray, lap: jnp.ndarray, width: int, hops: int, bias: jnp.ndarray) -> jnp.ndarray:
    out = g[..., hops * width :]
    for k in range(hops - 1, -1, -1):
        out = g[..., k * width : (k + 1) * width] + lap @ out
    return out + bias


class _CapsuleVariant(nn.Module):
    """The committed layer's attributes; a variant computes the same function its own way."""

    width: int
    moments: int
    hops: int


class MomentsApart(_CapsuleVariant):
    """``G = sum_p F^p W_p``: one product per moment instead of one over their concatenation."""

    @nn.compact
    def __call__(self, f: jnp.ndarray, lap: jnp.ndarray) -> jnp.ndarray:
        w, bias = _capsule_kernels(self)
        w = w.reshape(self.moments, self.width, -1)
        g = sum(project(f**p, w[p - 1]) for p in range(1, self.moments + 1))
        return _horner(g, lap, self.width, self.hops, bias)


class Bfloat16Products(_CapsuleVariant):
    """The committed layer with its product in bfloat16 (float32 accumulation)."""

    @nn.compact
    def __call__(self, f: jnp.ndarray, lap: jnp.ndarray) -> jnp.ndarray:
        w, bias = _capsule_kernels(self)
        x = jnp.concatenate([f**p for p in range(1, self.moments + 1)], -1).astype(jnp.bfloat16)
        w = w.reshape(self.moments * self.width, -1).astype(jnp.bfloat16)
        g = jnp.matmul(x, w, preferred_element_type=jnp.float32)
        return _horner(g, lap, self.width, self.hops, bias)


#: XLA's defaults but LLVM level 2: no YNNPACK fusions.
NO_YNNPACK = {"xla_backend_optimization_level": 2}

#: Option name -> (capsule layer, compile options, TrainConfig changes).
OPTIONS = {
    "committed": (COMMITTED, FAST_COMPILE, {}),
    "no_ynnpack": (COMMITTED, NO_YNNPACK, {}),
    "moments_apart": (MomentsApart, FAST_COMPILE, {}),
    "bfloat16_no_ynnpack": (Bfloat16Products, NO_YNNPACK, {}),
    "minibatches_4": (COMMITTED, FAST_COMPILE, {"num_minibatches": 4}),
}


def _timer(config, capsules, options):
    """A compiled gradient timer of one option, and its gradient FLOPs per env step."""
    gcapcn._Capsules = capsules
    try:
        trainer = make_trainer(config, training_env(config, None), decode=talent_space(config)["decode"])
        state = jax.block_until_ready(cpu_tuned_jit(trainer.init, RUN_ONCE)(jax.random.PRNGKey(0)))
        default_jit = roofline.cpu_tuned_jit
        roofline.cpu_tuned_jit = lambda fn: cpu_tuned_jit(fn, options)
        try:
            timer = roofline.GradientTimer(trainer, state, jax.random.PRNGKey(1))
        finally:
            roofline.cpu_tuned_jit = default_jit
        return timer, roofline.update_arithmetic(trainer, state, jax.random.PRNGKey(1)).gradient_per_step
    finally:
        gcapcn._Capsules = COMMITTED


def _profile(timer) -> dict[str, float]:
    """Share of kernel time per kind of XLA kernel in one call of ``timer``."""
    folder = tempfile.mkdtemp(prefix="gradient-profile-")
    jax.profiler.start_trace(folder, create_perfetto_trace=True)
    timer()
    jax.profiler.stop_trace()
    (trace,) = glob.glob(f"{folder}/**/*perfetto_trace.json.gz", recursive=True)
    events = json.load(gzip.open(trace))
    events = events["traceEvents"] if isinstance(events, dict) else events
    kinds: collections.Counter = collections.Counter()
    for event in events:
        name = event.get("name", "")
        if event.get("ph") == "X" and not name.startswith(("ThunkExecutor", "$", "SlinkyThreadPool", "PjitFunction")):
            kinds[re.sub(r"[.\d]+$", "", name)] += event.get("dur", 0)
    total = sum(kinds.values())
    return {kind: duration / total for kind, duration in kinds.most_common(10)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=("quick", "paper"), default="paper")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--options", default=",".join(OPTIONS), help=f"comma-separated, of {', '.join(OPTIONS)}")
    parser.add_argument("--out", help="JSON file for the rounds, ratios and profile")
    args = parser.parse_args()
    names = ["committed", *(n for n in args.options.split(",") if n != "committed")]
    unknown = [n for n in names if n not in OPTIONS]
    if unknown:
        raise SystemExit(f"error: unknown option(s) {', '.join(unknown)}; choose from {', '.join(OPTIONS)}")
    base = preset(args.preset).replace(update_epochs=1)  # one epoch per timed call
    timers = {}
    for name in names:
        capsules, options, changes = OPTIONS[name]
        timers[name] = _timer(base.replace(**changes), capsules, options)
    peak = roofline.machine_peak()["flops"]
    rounds: dict[str, list[float]] = {name: [] for name in names}
    for r in range(args.rounds):
        for name, (timer, flops_per_step) in timers.items():
            rounds[name].append(timer() * flops_per_step / 1e9)
        print(f"round {r}: " + ", ".join(f"{n} {v[-1]:.1f}" for n, v in rounds.items()) + " GFLOP/s", flush=True)
    result = {"preset": args.preset, "peak_gflops": peak / 1e9, "options": {}}
    for name, values in rounds.items():
        ratio = statistics.median(a / b for a, b in zip(values, rounds["committed"]))
        median = statistics.median(values)
        fraction = median * 1e9 / peak
        result["options"][name] = {"gflops": values, "median_ratio_to_committed": ratio, "fraction_of_peak": fraction}
        print(f"{name:>22}: {median:6.1f} GFLOP/s, {fraction:.0%} of peak, x{ratio:.2f} paired")
    result["profile_of_committed"] = _profile(timers["committed"][0])
    print("profile of the committed program:", {k: f"{v:.0%}" for k, v in result["profile_of_committed"].items()})
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
