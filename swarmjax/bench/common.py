"""Shared helpers for the benchmarks: what machine ran them, and honest timing of jitted code."""

from __future__ import annotations

import os
import platform
import statistics
import time
from typing import Any, Callable

import jax


def cpu_model() -> str:
    """The host CPU's name, with its family and model numbers where the OS gives them: a virtual
    machine may name every generation alike (``AMD EPYC``), and the numbers tell them apart."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
                if not line.strip():
                    break  # the first processor is enough
    except OSError:
        pass
    name = fields.get("model name") or platform.processor() or platform.machine()
    if "cpu family" in fields and "model" in fields:
        name += f" (family {fields['cpu family']}, model {fields['model']})"
    return name


def device_info() -> dict[str, Any]:
    """The JAX backend and devices, and the host CPU, for the benchmark record."""
    devices = jax.devices()
    return {
        "backend": jax.default_backend(),
        "devices": [d.device_kind for d in devices],
        "n_devices": len(devices),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "summary": f"{jax.default_backend()}: {len(devices)} x {devices[0].device_kind} on {cpu_model()}",
    }


def block(x: Any) -> Any:
    """Wait for every array in ``x`` (JAX dispatch is asynchronous)."""
    return jax.block_until_ready(x)


def timed(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    """Best wall time of ``repeat`` calls of ``fn`` (after which its result is ready) and the result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = block(fn())
        best = min(best, time.perf_counter() - t0)
    return best, out


def interleave(timers: dict[str, Callable[[], float]], rounds: int) -> dict[str, list[float]]:
    """Call every timer once per round, in turn, and collect what each returns (a rate).

    A machine whose speed drifts during a benchmark then slows every contender of a round alike,
    so a ratio taken within a round (:func:`paired_ratios`) compares like with like.
    """
    rates: dict[str, list[float]] = {name: [] for name in timers}
    for _ in range(rounds):
        for name, timer in timers.items():
            rates[name].append(timer())
    return rates


def paired_ratios(numerator: list[float], denominator: list[float]) -> dict[str, Any]:
    """Round-by-round ratios of two :func:`interleave` series: their median, range and values."""
    if len(numerator) != len(denominator) or not numerator:
        raise ValueError("paired_ratios needs two series of the same, non-zero length")
    ratios = [n / d for n, d in zip(numerator, denominator)]
    return {"median": statistics.median(ratios), "min": min(ratios), "max": max(ratios), "per_round": ratios}
