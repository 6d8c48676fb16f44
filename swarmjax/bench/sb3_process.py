"""Stable-Baselines3 PPO timed in a process of its own: the reference at its best.

``swarmjax bench train`` times swarmjax in a process that may ask JAX for several host devices
and compiles programs with its own XLA options; the Gymnasium adapter SB3 steps runs JAX too, and
in such a process it runs slower. So SB3 is timed here, in a plain Python process started for it,
and the benchmark talks to it over a pipe: one request line (``gcapcn`` or ``mlp``) times one
``learn()`` call and answers one JSON line, so the benchmark can still alternate SB3 with its
other contenders round by round.

Two networks: ``gcapcn``, the paper's GCAPCN encoders (:mod:`swarmjax.bench.sb3_gcapcn`) at the
preset's sizes with swarmjax's epochs and minibatch size, so that only the implementation differs;
``mlp``, SB3's defaults (a 64-64 MLP, 10 epochs of minibatches of 64).

    python -m swarmjax.bench.sb3_process --preset quick --steps 2048   # then type: gcapcn
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any, Callable

#: Requests the process answers, one per line, besides ``quit``.
NETWORKS = ("gcapcn", "mlp")

#: How to get SB3 where it is missing.
INSTALL = "pip install 'swarmjax[sb3]' (a CPU-only torch wheel avoids the CUDA downloads)"


def _model(config, steps: int, network: str):
    """An SB3 PPO learner on the Gymnasium adapter, built and run once, and its description."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    from swarmjax.env.gym import SwarmGymEnv

    n_steps = min(steps, 2048)
    if network == "gcapcn":
        from swarmjax.bench.sb3_gcapcn import GcapcnExtractor

        net = config.network
        sizes = {"width": net.width, "moments": net.moments, "hops": net.hops}
        extractor = {"features_extractor_class": GcapcnExtractor, "features_extractor_kwargs": sizes}
        kwargs = {
            "policy_kwargs": {**extractor, "net_arch": []},
            "n_epochs": config.update_epochs,
            "batch_size": min(config.minibatch_size, n_steps),
        }
        note = f"SB3 PPO, GCAPCN encoders h={net.width}, {config.update_epochs} epochs, one env, own process"
    else:
        kwargs = {"batch_size": 64}
        note = "SB3 PPO, default MultiInputPolicy (64-64 MLP), 10 epochs, one env, own process"
    model = PPO("MultiInputPolicy", SwarmGymEnv(), n_steps=n_steps, verbose=0, device="cpu", **kwargs)
    # Without a logger of its own, every learn() call makes SB3 create an empty SB3-<time> directory in /tmp.
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=64)  # builds everything once
    return model, note


def serve(preset_name: str, steps: int, answer: Callable[[dict], None], requests) -> None:
    """Build both learners, say ``{"notes": ...}``, then answer each request with its steps/s."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        answer({"error": f"stable-baselines3 not installed: {INSTALL}"})
        return
    from swarmjax.train.config import preset

    config = preset(preset_name)
    models = {network: _model(config, steps, network) for network in NETWORKS}
    answer({"notes": {network: note for network, (_, note) in models.items()}})
    for line in requests:
        network = line.strip()
        if network == "quit":
            return
        model = models[network][0]
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=True)
        answer({"steps_per_s": steps / (time.perf_counter() - t0)})


class Sb3Process:
    """The benchmark's side of the pipe: start the process, then one timer per network.

    The process builds its learners while the benchmark compiles its own programs; :meth:`ready`
    waits for it, after which ``notes`` describes each network and ``error`` says why SB3 could
    not be timed (then no timers).
    """

    def __init__(self, preset_name: str, steps: int):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "swarmjax.bench.sb3_process", "--preset", preset_name, "--steps", str(steps)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.error: str | None = None
        self.notes: dict[str, str] = {}

    def ready(self) -> Sb3Process:
        """Wait for the process's first answer: its notes, or why it cannot time SB3."""
        if not self.notes and self.error is None:
            first = self._read()
            self.error, self.notes = first.get("error"), first.get("notes", {})
        return self

    def _read(self) -> dict[str, Any]:
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the SB3 process ended without an answer (exit code {self.proc.wait()})")
        return json.loads(line)

    def timer(self, network: str) -> Callable[[], float]:
        def once() -> float:
            self.proc.stdin.write(network + "\n")
            self.proc.stdin.flush()
            return float(self._read()["steps_per_s"])

        return once

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except BrokenPipeError:
                pass
            self.proc.wait()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=("quick", "paper"), default="paper")
    parser.add_argument("--steps", type=int, default=2048, help="PPO timesteps per timed learn() call")
    args = parser.parse_args(argv)
    # Answers go to the real stdout alone; anything a library prints goes to stderr.
    out = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    sys.stdout = sys.stderr

    def answer(message: dict) -> None:
        out.write(json.dumps(message) + "\n")
        out.flush()

    serve(args.preset, args.steps, answer, sys.stdin)


if __name__ == "__main__":
    main()
