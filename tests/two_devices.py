"""A test's script run in fresh processes with two CPU devices between them: one process with two
host devices, or two processes with one each joined through ``jax.distributed`` (the
multi-device and multi-process code paths; the test process itself has started its one-device
backend already)."""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

TESTS = Path(__file__).parent


def _script(body: str, prologue: str = "") -> list[str]:
    text = f"import sys\nsys.path.insert(0, {str(TESTS)!r})\n{prologue}" + textwrap.dedent(body)
    return [sys.executable, "-c", text]


def _result(proc: subprocess.CompletedProcess) -> dict:
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_on_two_devices(body: str, timeout: int) -> dict:
    """Run ``body`` (dedented; the test modules importable) with two host devices and return the
    JSON object that its last line of output prints."""
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    return _result(subprocess.run(_script(body), env=env, capture_output=True, text=True, timeout=timeout))


def run_in_two_processes(body: str, timeout: int) -> list[dict]:
    """Run ``body`` in two processes of one host CPU device each, joined through
    ``jax.distributed`` before the body starts; returns what each prints last (as above), in
    process order."""
    with socket.socket() as s:  # a free port for the coordinator (process 0)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"} | {"JAX_PLATFORMS": "cpu"}
    # Output goes to files, not pipes: the loop below reads nothing until both have ended.
    logs = [(tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")) for _ in range(2)]
    join = "from swarmjax.devices import join_processes\njoin_processes('127.0.0.1:{port}', 2, {rank})\n"
    procs = [
        subprocess.Popen(
            _script(body, join.format(port=port, rank=rank)), env=env, stdout=out, stderr=err, text=True
        )
        for rank, (out, err) in enumerate(logs)
    ]
    # A process that fails leaves the other waiting at its next collective: stop both then.
    deadline = time.monotonic() + timeout
    try:
        while any(p.poll() is None for p in procs) and all(p.poll() in (None, 0) for p in procs):
            assert time.monotonic() < deadline, f"the two processes ran past {timeout} s"
            time.sleep(0.5)
    finally:
        for p in procs:
            p.kill()
    done = []
    for p, (out, err) in zip(procs, logs):
        out.seek(0)
        err.seek(0)
        done.append(subprocess.CompletedProcess(p.args, p.wait(), out.read(), err.read()))
    # The process that failed first tells why, not the one stopped for it.
    for proc in sorted(done, key=lambda proc: proc.returncode == -signal.SIGKILL):
        _result(proc)
    return [_result(proc) for proc in done]
