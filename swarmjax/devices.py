"""How many devices a command trains on, and making CPU host devices before JAX starts.

On a CPU, XLA runs one program on one thread pool; splitting the environment batch over one
host device per core (``jax_num_cpu_devices``) runs the shards side by side, which measured
1.4x faster training on a 2-core CPU (``README``, Benchmarks). This only works before anything
has started a JAX backend, so commands call these first.
"""

from __future__ import annotations

import os

import jax

from swarmjax.errors import SwarmjaxError

#: Host devices asked for at most by ``--devices auto`` (more shards than this stop paying off).
MAX_AUTO_CPU_DEVICES = 8


def _ask_cpu_devices(n: int) -> None:
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except Exception:  # the backend is already up (or an older JAX): take what is there
        pass


def use_devices(n: int) -> list:
    """``n`` devices of the default backend; on a CPU, ask for ``n`` host devices if JAX has not started yet."""
    if n > 1:
        _ask_cpu_devices(n)
    devices = jax.devices()
    if len(devices) < n:
        raise SwarmjaxError(
            f"--devices {n}: JAX sees {len(devices)} device(s); on a CPU start with "
            f"XLA_FLAGS=--xla_force_host_platform_device_count={n}"
        )
    return devices[:n]


def divisor_at_most(n: int, cap: int) -> int:
    """The largest divisor of ``n`` not above ``cap`` (1 at least): how many devices split a batch
    of ``n`` evenly, or how long a chunk of ``n`` updates can be."""
    return max(d for d in range(1, min(n, cap) + 1) if n % d == 0)


def auto_devices(num_envs: int) -> int:
    """``--devices auto``: every accelerator, or on a CPU one host device per core (at most
    :data:`MAX_AUTO_CPU_DEVICES`); the largest such count that divides ``num_envs``."""
    _ask_cpu_devices(min(os.cpu_count() or 1, MAX_AUTO_CPU_DEVICES))
    return divisor_at_most(num_envs, len(jax.devices()))


def parse_devices(text: str, num_envs: int) -> int:
    """The value of a ``--devices`` option: a positive count, or ``auto``."""
    if text == "auto":
        return auto_devices(num_envs)
    try:
        n = int(text)
    except ValueError:
        raise SwarmjaxError(f"--devices must be a positive count or 'auto', got {text!r}") from None
    if n < 1:
        raise SwarmjaxError(f"--devices must be at least 1, got {n}")
    use_devices(n)
    return n
