"""XLA options for swarmjax's big programs on a CPU, where compiling them is a large share of a run.

XLA's CPU backend optimises the code it generates at LLVM level 3 by default. Measured on a 2-core
AMD EPYC with jax 0.10, quick preset, 3 seeds on 2 host devices, levels alternated in fresh processes:

- :data:`FAST_COMPILE` (level 2), for programs that run many times (the update chunk, the
  evaluation): the chunk compiles in about the same time (33.7 against 30.9 s once, 35.6-35.9 s
  both twice) and an update runs no slower (3.74-3.76 s against 3.78-3.84 s at level 3). Level 1
  compiled the chunk no faster (29.3 s both) and ran updates slower (3.76 against 3.55 s); level 0
  made the evaluation slower (21.3 against 19.3 s).
- :data:`RUN_ONCE` (level 0), for programs that run once (the training init): it compiled in
  23.5-24.7 s at level 3 against 17.7-19.1 s at level 2; a later A/B (30-scenario bank) gave
  13.1-13.5 s at level 2 against 8.3-9.7 s at level 0, and 0.07 s instead of 0.03 s to run.
- :data:`YNNPACK_FUSIONS` in :data:`FAST_COMPILE`: XLA hands the dots, elementwise ops and
  reductions that YNNPACK supports to that library. An update ran 4-14 % faster (1.89 against
  2.09 s, 1.93 against 2.25 s and 1.68 against 1.75 s: medians of 5-6 chunks of the two programs
  alternated in one process, three processes) and compiled no slower; its losses equal the
  default program's to float rounding.

The options apply to the programs built with :func:`cpu_tuned_jit`, never to the rest of a process.
Other backends compile without them. An XLA that no longer knows an option compiles without it from
then on.
"""

from __future__ import annotations

from typing import Any, Callable

import jax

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
