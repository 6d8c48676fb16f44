"""XLA options for swarmjax's big programs on a CPU, where compiling them is a large share of a run.

XLA's CPU backend optimises the code it generates at LLVM level 3 by default; these options trade
that for compile time where a program's compilation costs more than its run:

- :data:`FAST_COMPILE` (level 2), for programs that run many times (the update chunk, the
  evaluation): the chunk compiles in about the same time as at level 3 and an update runs no
  slower; level 1 ran updates slower and level 0 made the evaluation slower.
- :data:`RUN_ONCE` (level 0), for programs that run once (the training init): it compiles in
  about half the time of level 3 and runs in a fraction of a second either way.
- :data:`YNNPACK_FUSIONS` in :data:`FAST_COMPILE`: XLA hands the dots, elementwise ops and
  reductions that YNNPACK supports to that library; an update runs faster, compiles no slower,
  and its losses equal the default program's to float rounding.

``swarmjax bench train`` re-measures an update and its compilation; ``docs/history.md`` keeps the
measurements behind each choice. The options apply to the programs built with
:func:`cpu_tuned_jit`, never to the rest of a process. Other backends compile without them. An XLA
that does not know an option compiles without it from then on.

:func:`compile_seconds` counts the time this process has spent turning Python into programs
(tracing, lowering and XLA's compilation), which is how a study splits each stage's time into
compiling and running. :func:`device_array` moves host data to the device without compiling,
for the bookkeeping between programs.
"""

from __future__ import annotations

import threading
from typing import Any, Callable

import jax
import numpy as np

#: XLA's YNNPACK library for the matmuls, elementwise ops and reductions it supports (off by default).
YNNPACK_FUSIONS = ",".join(f"LIBRARY_FUSION_TYPE_{kind}" for kind in ("DOT", "ELTWISE", "REDUCE"))

#: What programs that run many times (training updates, evaluation) compile with on a CPU.
FAST_COMPILE = {"xla_backend_optimization_level": 2, "xla_cpu_experimental_ynn_fusion_type": YNNPACK_FUSIONS}

#: What programs that run once per job (the training init) compile with on a CPU.
RUN_ONCE = {"xla_backend_optimization_level": 0}


#: What XLA says when it does not know an option, or one of an option's values.
UNKNOWN_OPTION = ("No such compile option", "While setting option")


class cpu_tuned_jit:  # noqa: N801 - used like the jax.jit it wraps
    """``jax.jit(fn, **jit_kwargs)``, compiled with ``cpu_options`` when the default backend is the
    CPU. The backend is looked up at the first call, so building one never starts JAX."""

    def __init__(self, fn: Callable, cpu_options: dict[str, Any] = FAST_COMPILE, **jit_kwargs: Any):
        self._plain = jax.jit(fn, **jit_kwargs)
        self._tuned: Callable | None = jax.jit(fn, compiler_options=cpu_options, **jit_kwargs)

    def _jitted(self, *args: Any, **kwargs: Any) -> Callable:
        # Inside another trace (jax.eval_shape, an outer jit) nothing compiles on its own, and JAX
        # refuses compiler options there.
        traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves((args, kwargs)))
        tuned = self._tuned is not None and not traced and jax.default_backend() == "cpu"
        return self._tuned if tuned else self._plain

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        jitted = self._jitted(*args, **kwargs)
        try:
            return jitted(*args, **kwargs)
        except Exception as err:
            if jitted is not self._tuned or not any(text in str(err) for text in UNKNOWN_OPTION):
                raise
            self._tuned = None
            return self._plain(*args, **kwargs)

    def lower(self, *args: Any, **kwargs: Any) -> Any:
        """The program lowered for the default backend (``.compile()`` it), options included."""
        return self._jitted(*args, **kwargs).lower(*args, **kwargs)


#: JAX's monitoring events for the three steps from a Python function to an executable: tracing
#: it to a jaxpr (recorded for top-level traces only, so nested ones are not counted twice),
#: lowering that to an MLIR module, and XLA's compilation (or a persistent-cache read).
COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)

_compiling = {"seconds": 0.0, "listening": False}
_compiling_lock = threading.Lock()


def _count_compile_event(event: str, duration_s: float, **_: Any) -> None:
    if event in COMPILE_EVENTS:
        with _compiling_lock:
            _compiling["seconds"] += duration_s


def compile_seconds() -> float:
    """Seconds this process has spent tracing, lowering and compiling since the first call.

    The first call starts the count (a listener on JAX's monitoring events), so take a reading
    before and after the work to be split: the difference is its compile time, the rest of its
    wall time is running.
    """
    with _compiling_lock:
        if not _compiling["listening"]:
            jax.monitoring.register_event_duration_secs_listener(_count_compile_event)
            _compiling["listening"] = True
        return _compiling["seconds"]


def device_array(x: Any, dtype: Any = None) -> jax.Array:
    """Host data ``x`` as an uncommitted array on the default device, compiling nothing.

    ``jnp.asarray`` of a NumPy array compiles a small copy program for every new shape and dtype
    (tens of milliseconds each, hundreds of them in a study's bookkeeping); ``jax.device_put`` of
    the NumPy array transfers it as it is. For host code only: under ``jit`` use ``jnp.asarray``.
    """
    return jax.device_put(np.asarray(x, dtype))
