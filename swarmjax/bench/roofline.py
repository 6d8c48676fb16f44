"""How close PPO training runs to the machine's limit: the update's arithmetic and a matmul peak.

The network's share of an update is arithmetic: every env step costs one forward pass of the
network in the rollout, and every transition enters ``update_epochs`` minibatch gradients. XLA's
cost analysis counts the floating-point operations of a compiled program, but it counts the body
of a ``lax.scan`` once whatever its length, so the update is counted piece by piece on programs
without loops, then multiplied out:

* one forward pass of the network over the ``E`` environments of the batch (the rollout runs
  ``T`` of them, and one more for the value of the last observation);
* one minibatch gradient with its optimiser step (``update_epochs x num_minibatches`` of them).

Per env step that is ``forward (T + 1) / (E T) + gradient epochs minibatches / (E T)``. The
simulator's arithmetic is not in the count (its work is lookups and comparisons on small tables,
not floating-point products), so the fraction of the peak below is the network's.

The peak is the rate a large float32 matmul (``size x size``, best of several) reaches on this
machine, against which the network's products are measured: measured in the same process (on
one device and on all of them at once) and in a plain process of its own (:func:`machine_peak`).
A process that asks JAX for several host devices gets less out of one product than a plain
process does, so the higher of the two is the peak: the fraction of it is not flattered by
the benchmark's own configuration.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import subprocess
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from swarmjax._compile import cpu_tuned_jit
from swarmjax.bench.common import block

#: The steps of the paper's training run (paper §5.B: 3M decisions).
PAPER_STEPS = 3_000_000


def program_flops(fn, *args: Any) -> float:
    """Floating-point operations XLA's cost analysis counts in ``jax.jit(fn)(*args)``.

    ``args`` may be arrays or ``jax.ShapeDtypeStruct``: nothing runs. A ``lax.scan`` or
    ``while_loop`` in ``fn`` is counted once, not once per iteration.
    """
    cost = jax.jit(fn).lower(*args).compile().cost_analysis()
    if isinstance(cost, (list, tuple)):  # one entry per program in some jax versions
        cost = cost[0] if cost else None
    flops = (cost or {}).get("flops")
    if not flops or flops < 0:
        raise RuntimeError(f"XLA reports no FLOP count on the {jax.default_backend()} backend")
    return float(flops)


def matmul_peak(size: int = 2048, repeat: int = 5) -> dict[str, Any]:
    """Best float32 matmul rate of this process's devices.

    A ``size x size`` product on one device, and one on each device at once (a batched matmul
    sharded over the devices: no communication), ``repeat`` times each after a warm-up; the
    faster of the two ways is the peak. Host devices share the CPU's cores, so either can be the
    faster. On a CPU each is compiled both ways swarmjax compiles (XLA's defaults and
    :func:`~swarmjax._compile.cpu_tuned_jit`'s options) and the faster kept.

    Returns:
        ``{"flops": FLOP/s, "size", "devices": how many devices the best way used, "seconds"}``.
    """
    product = lambda x, y: jnp.einsum("dij,djk->dik", x, y)  # noqa: E731
    k_a, k_b = jax.random.split(jax.random.PRNGKey(0))
    best = {"flops": 0.0}
    for devices in {1, len(jax.devices())}:
        mesh = Mesh(np.array(jax.devices()[:devices]), ("d",))
        sharding = NamedSharding(mesh, PartitionSpec("d"))
        shape = (devices, size, size)
        a = jax.device_put(jax.random.normal(k_a, shape, jnp.float32), sharding)
        b = jax.device_put(jax.random.normal(k_b, shape, jnp.float32), sharding)
        for compiled in (jax.jit(product, out_shardings=sharding), cpu_tuned_jit(product, out_shardings=sharding)):
            block(compiled(a, b))
            for _ in range(repeat):
                t0 = time.perf_counter()
                block(compiled(a, b))
                seconds = time.perf_counter() - t0
                flops = 2.0 * size**3 * devices / seconds
                if flops > best["flops"]:
                    best = {"flops": flops, "size": size, "devices": devices, "seconds": seconds}
    return best


def machine_peak(size: int = 2048, repeat: int = 5) -> dict[str, Any]:
    """:func:`matmul_peak` here and in a plain Python process started for it; the higher is the peak.

    Returns:
        ``{"flops": the peak, "in_process": matmul_peak(), "plain_process": its FLOP/s}``.
    """
    here = matmul_peak(size, repeat)
    command = [sys.executable, "-m", "swarmjax.bench.roofline", str(size), str(repeat)]
    plain = json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout)
    return {"flops": max(here["flops"], plain["flops"]), "in_process": here, "plain_process": plain["flops"]}


@dataclasses.dataclass(frozen=True)
class UpdateArithmetic:
    """FLOPs of one PPO update's network work, counted by XLA (module docstring).

    Attributes:
        forward_flops: one forward pass over the batch's ``num_envs`` observations.
        gradient_flops: one minibatch gradient and optimiser step.
        forward_passes: forward passes per update (``num_steps + 1``).
        gradient_steps: minibatch steps per update (``update_epochs x num_minibatches``).
        steps: env steps per update (``num_envs x num_steps``).
    """

    forward_flops: float
    gradient_flops: float
    forward_passes: int
    gradient_steps: int
    steps: int

    @property
    def rollout_per_step(self) -> float:
        """Forward-pass FLOPs per env step."""
        return self.forward_flops * self.forward_passes / self.steps

    @property
    def gradient_per_step(self) -> float:
        """Gradient FLOPs per env step."""
        return self.gradient_flops * self.gradient_steps / self.steps

    @property
    def per_step(self) -> float:
        """The network's FLOPs per env step of training."""
        return self.rollout_per_step + self.gradient_per_step


def rollout_minibatches(trainer, state, key: jax.Array):
    """One rollout from one seed's ``state`` with its advantages, split as an epoch splits it: a
    :class:`~swarmjax.train.ppo.Batch` with leading axes ``[num_minibatches, minibatch]``."""
    from swarmjax.train.ppo import Batch, gae

    config = trainer.config
    _, traj = jax.jit(trainer.rollout)(state, key)
    advantage, target = gae(traj.reward, traj.value, traj.value[-1], traj.cont, config.gamma, config.gae_lambda)
    flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), Batch(traj, advantage, target))
    return jax.tree.map(lambda x: x.reshape(config.num_minibatches, -1, *x.shape[1:]), flat)


def update_arithmetic(trainer, state, key: jax.Array) -> UpdateArithmetic:
    """Count the network's FLOPs in one update of ``trainer`` (one seed's ``state``); only shapes
    are traced, nothing runs."""
    config = trainer.config
    split = jax.eval_shape(functools.partial(rollout_minibatches, trainer), state, key)
    batch = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), split)
    undecided = state.runner.first & state.codesign

    def forward(params, obs, undecided):
        logits, value, _ = trainer.network.apply(params, obs, undecided)
        return logits, value

    def gradient(carry, batch):
        return trainer.minibatch_step(carry, batch, jnp.zeros(()))

    return UpdateArithmetic(
        forward_flops=program_flops(forward, state.params, state.runner.obs, undecided),
        gradient_flops=program_flops(gradient, (state.params, state.opt_state), batch),
        forward_passes=config.num_steps + 1,
        gradient_steps=config.update_epochs * config.num_minibatches,
        steps=config.num_envs * config.num_steps,
    )


class GradientTimer:
    """One timed call = the minibatch steps of one update (``update_epochs`` passes over a real
    rollout's minibatches), compiled as training compiles its chunk; returns env steps/s as if an
    update were its gradients alone (the update's env steps over the call's seconds).

    Times :attr:`UpdateArithmetic.gradient_per_step` gives the gradient part's FLOP/s.
    """

    def __init__(self, trainer, state, key: jax.Array):
        minibatches = rollout_minibatches(trainer, state, key)
        epochs = trainer.config.update_epochs

        def steps(carry, minibatches):
            def epoch(carry, _):
                return jax.lax.scan(lambda c, b: trainer.minibatch_step(c, b, jnp.zeros(())), carry, minibatches)

            return jax.lax.scan(epoch, carry, None, length=epochs)[0]

        self.program = cpu_tuned_jit(steps)
        self.minibatches = minibatches
        self.steps = trainer.config.num_envs * trainer.config.num_steps
        self.carry = block(self.program((state.params, state.opt_state), minibatches))  # compiles

    def __call__(self) -> float:
        t0 = time.perf_counter()
        self.carry = block(self.program(self.carry, self.minibatches))
        return self.steps / (time.perf_counter() - t0)


if __name__ == "__main__":  # the plain process of machine_peak
    print(json.dumps(matmul_peak(int(sys.argv[1]), int(sys.argv[2]))))
