"""Stable-Baselines3 PPO stepping swarmjax's Gymnasium adapters (the paper's original tool chain).

Needs the ``sb3`` extra: ``pip install 'swarmjax[sb3]'`` (on a machine without a GPU, install
torch's CPU build first, ``pip install torch --index-url https://download.pytorch.org/whl/cpu``,
which skips several GB of CUDA wheels). SB3's ``MultiInputPolicy`` reads the ``Dict``
observation; invalid actions are replaced by the first valid one inside the environment
(``sb3-contrib``'s ``MaskablePPO`` can use ``env.action_masks()`` instead).

``--envs 1`` trains on one ``SwarmGymEnv``, one jitted call per step; ``--envs N`` on N
environments stepped as one ``vmap``-ped batch (``swarmjax.env.sb3.SwarmSB3VecEnv``).

    python experiments/sb3_gym_example.py --steps 2048 --envs 8
"""

from __future__ import annotations

import argparse
import time

from swarmjax.env.gym import SwarmGymEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2048, help="PPO timesteps, all environments together")
    parser.add_argument("--envs", type=int, default=1, help="environments: 1 a single env, more a vmapped batch")
    args = parser.parse_args()
    if args.envs < 1:
        parser.error(f"--envs must be at least 1, got {args.envs}")
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.logger import Logger
    except ImportError:
        raise SystemExit("error: this example needs the sb3 extra: pip install 'swarmjax[sb3]'") from None

    if args.envs == 1:
        env = SwarmGymEnv()
    else:
        from stable_baselines3.common.vec_env import VecMonitor

        from swarmjax.env.sb3 import SwarmSB3VecEnv

        env = VecMonitor(SwarmSB3VecEnv(args.envs))  # episode returns in SB3's log, as Monitor does for one env
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=64, learning_rate=1e-3, verbose=0, seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # else SB3 leaves an empty SB3-<time> directory in /tmp
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    elapsed = time.perf_counter() - t0
    steps = model.num_timesteps
    print(f"SB3 PPO, {args.envs} env(s): {steps} steps in {elapsed:.1f} s ({steps / elapsed:.0f} steps/s)")

    single = env if args.envs == 1 else SwarmGymEnv()
    obs, _ = single.reset(seed=1)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, done, _, info = single.step(int(action))
        total += reward
    print(f"one greedy-decoded episode: return {total:.3f}, success {bool(info['success'])}")


if __name__ == "__main__":
    main()
