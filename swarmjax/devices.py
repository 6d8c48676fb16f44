"""How many devices a command trains on, making CPU host devices before JAX starts, and joining
a run of several processes (hosts).

On a CPU, XLA runs one program on one thread pool; splitting the environment batch over one
host device per core (``jax_num_cpu_devices``) runs the shards side by side, which trains faster
than one device (``swarmjax bench train --devices N`` measures it). This only works before anything
has started a JAX backend, so commands call these first.

Several processes (``swarmjax train --coordinator ...``) join through ``jax.distributed``: every
process runs the same program, ``jax.devices()`` then lists the devices of all of them, and a
device count means all processes' devices together. That too must happen before JAX starts.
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


def join_processes(coordinator: str | None, num_processes: int | None = None, process_id: int | None = None) -> int:
    """Join a run of several processes through ``jax.distributed``; returns how many there are.

    Args:
        coordinator: ``HOST:PORT`` of process 0 (every process names the same one), ``"auto"`` to
            let JAX read the cluster's environment (SLURM, Open MPI, Kubernetes), or ``None``: a
            run of this process alone.
        num_processes: how many processes the run has (with ``HOST:PORT``).
        process_id: this process's rank, ``0 .. num_processes - 1`` (with ``HOST:PORT``).
    """
    if coordinator is None:
        if num_processes is not None or process_id is not None:
            raise SwarmjaxError("--num-processes and --process-id need --coordinator HOST:PORT")
        return 1
    if coordinator == "auto":
        if num_processes is not None or process_id is not None:
            raise SwarmjaxError("--coordinator auto reads the process count and rank from the cluster; drop them")
        kwargs = {}
    else:
        host, sep, port = coordinator.rpartition(":")
        if not (sep and host and port.isdigit()):
            raise SwarmjaxError(f"--coordinator wants HOST:PORT (or auto), got {coordinator!r}")
        if num_processes is None or process_id is None:
            raise SwarmjaxError("--coordinator HOST:PORT needs --num-processes and --process-id")
        if num_processes < 1 or not 0 <= process_id < num_processes:
            raise SwarmjaxError(
                f"--process-id must lie in 0..{num_processes - 1} and --num-processes be at least 1, "
                f"got {process_id} of {num_processes}"
            )
        kwargs = {"coordinator_address": coordinator, "num_processes": num_processes, "process_id": process_id}
    try:
        jax.distributed.initialize(**kwargs)
    except Exception as err:  # JAX raises RuntimeError or ValueError, with multi-line messages
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise SwarmjaxError(f"could not join the processes at {coordinator}: {first}") from None
    # The count is known without starting the backend, which would fix the CPU devices at one per
    # process; only a cluster's own count needs the backend (its CPU processes get one device each).
    return num_processes if num_processes is not None else jax.process_count()


def use_devices(n: int, processes: int = 1) -> list:
    """``n`` devices of the default backend; on a CPU, ask for ``n`` host devices (``n /
    processes`` in each of ``processes`` processes) if JAX has not started yet.

    A run of several processes trains on every device of every process: a process whose devices
    sat out would have no part in the program the others run.
    """
    if n % processes:
        raise SwarmjaxError(f"--devices {n} does not split over {processes} processes; give a multiple of {processes}")
    if n > 1:
        _ask_cpu_devices(n // processes)
    devices = jax.devices()
    if processes > 1 and len(devices) != n:
        raise SwarmjaxError(
            f"--devices {n}: the {processes} processes have {len(devices)} devices together, and a run of "
            f"several processes trains on all of them; pass --devices {len(devices)} (or auto)"
        )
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


def auto_devices(num_envs: int, processes: int = 1) -> int:
    """``--devices auto``: every accelerator, or on a CPU one host device per core (at most
    :data:`MAX_AUTO_CPU_DEVICES`); the largest such count that divides ``num_envs``. With several
    processes, all their devices, which must divide ``num_envs``."""
    _ask_cpu_devices(max(1, min(os.cpu_count() or 1, MAX_AUTO_CPU_DEVICES) // processes))
    if processes == 1:
        return divisor_at_most(num_envs, len(jax.devices()))
    n = len(jax.devices())
    if num_envs % n:
        raise SwarmjaxError(
            f"the {processes} processes have {n} devices together, which do not divide num_envs ({num_envs})"
        )
    return n


def parse_devices(text: str, num_envs: int, processes: int = 1) -> int:
    """The value of a ``--devices`` option: a positive count, or ``auto`` (over ``processes``
    processes that :func:`join_processes` joined, all their devices together)."""
    if text == "auto":
        return auto_devices(num_envs, processes)
    try:
        n = int(text)
    except ValueError:
        raise SwarmjaxError(f"--devices must be a positive count or 'auto', got {text!r}") from None
    if n < 1:
        raise SwarmjaxError(f"--devices must be at least 1, got {n}")
    use_devices(n, processes)
    return n
