"""A test's script run in a fresh process with two host CPU devices (the multi-device code paths;
the test process itself has started its one-device backend already)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

TESTS = Path(__file__).parent


def run_on_two_devices(body: str, timeout: int) -> dict:
    """Run ``body`` (dedented; the test modules importable) with two host devices and return the
    JSON object that its last line of output prints."""
    script = f"import sys\nsys.path.insert(0, {str(TESTS)!r})\n" + textwrap.dedent(body)
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])
