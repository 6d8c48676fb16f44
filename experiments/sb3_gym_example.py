"""Stable-Baselines3 PPO stepping swarmjax's Gymnasium adapter (the paper's original tool chain).

Needs the ``sb3`` extra (``pip install torch==2.13.0 stable-baselines3``; pin torch, an unpinned
one pulls several GB of CUDA). SB3's ``MultiInputPolicy`` reads the ``Dict`` observation; invalid
actions are replaced by the first valid one inside the environment (``sb3-contrib``'s
``MaskablePPO`` can use ``env.action_masks()`` instead).

    python experiments/sb3_gym_example.py --steps 2048
"""

from __future__ import annotations

import argparse
import time

from swarmjax.env.gym import SwarmGymEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2048, help="PPO timesteps")
    args = parser.parse_args()
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.logger import Logger
    except ImportError:
        raise SystemExit("error: this example needs `pip install torch==2.13.0 stable-baselines3`") from None

    env = SwarmGymEnv()
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=64, learning_rate=1e-3, verbose=0, seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # else SB3 leaves an empty SB3-<time> directory in /tmp
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    elapsed = time.perf_counter() - t0
    print(f"SB3 PPO: {args.steps} steps in {elapsed:.1f} s ({args.steps / elapsed:.0f} steps/s)")

    obs, _ = env.reset(seed=1)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, done, _, info = env.step(int(action))
        total += reward
    print(f"one greedy-decoded episode: return {total:.3f}, success {bool(info['success'])}")


if __name__ == "__main__":
    main()
