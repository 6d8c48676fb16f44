"""Test-session set-up shared by every test module.

XLA compilation dominates this suite on a 2-core CPU. One persistent compilation cache for the
session lets the CLI tests' subprocesses (and pytest-xdist workers) reuse what another process
already compiled; it never changes results, only skips identical compilations.
"""

import os
import tempfile

_cache = os.environ.setdefault("SWARMJAX_CACHE_DIR", os.path.join(tempfile.gettempdir(), "swarmjax-test-jax-cache"))
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _cache)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
