"""The talent head finds the best talents of a task where they are known in closed form.

A one-decision task on the small procedural city: each episode ends after the first order and its
reward is ``1 - |(talents - target) / span|^2``, the squared distance of the flown talents from a
target on the Pareto surface, scaled by the talent bounds. The best talents are the target's, so
co-design PPO (the talent head, the Pareto decoder, the hybrid log-probability) must bring its
deterministic talents to them from the decoder's centre.
"""

import jax
import jax.numpy as jnp
import numpy as np

from adapter_env import small_env_setup
from swarmjax.design.pareto import decode, default_pareto, encode, talent_bounds
from swarmjax.env import AutoResetWrapper, SwarmEnv
from swarmjax.env.types import LAST
from swarmjax.train import config as train_config
from swarmjax.train.ppo import make_trainer

#: Where the best talents lie in the decoder's square (away from its centre and its edges).
TARGET_Y = (0.8, 0.25)


class TalentBandit:
    """:class:`SwarmEnv` cut to one decision, scored by the flown talents' distance from ``target``."""

    def __init__(self, env: SwarmEnv, target: jnp.ndarray, span: jnp.ndarray):
        self.env, self.target, self.span = env, target, span

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key, params):
        return self.env.reset(key, params)

    def step(self, state, action):
        state, ts = self.env.step(state, action)
        reward = 1.0 - jnp.sum(((state.talents - self.target) / self.span) ** 2)
        extras = dict(ts.extras, **{"return": reward, "success": reward > 0.99})
        last = jnp.asarray(LAST, ts.step_type.dtype)
        return state, ts.replace(step_type=last, reward=reward, discount=jnp.zeros_like(ts.discount), extras=extras)


def test_the_talent_head_converges_to_the_closed_form_best_talents():
    model = default_pareto()
    target = decode(model, jnp.asarray(TARGET_Y))
    lo, hi = talent_bounds(model)
    setup = small_env_setup()
    env = AutoResetWrapper(TalentBandit(SwarmEnv(setup["city"], setup["config"], setup["generator"]), target, hi - lo))
    config = train_config.QUICK.replace(
        mode="codesign", num_envs=32, num_steps=4, num_minibatches=2, update_epochs=2, width=8, moments=1, hops=1,
        heads=2, total_steps=32 * 4 * 80,
    )  # fmt: skip
    trainer = make_trainer(config, env, decode=lambda y: decode(model, y))
    state, metrics = jax.jit(trainer.train)(jax.random.PRNGKey(0))
    learned = np.asarray(encode(model, trainer.talents_of(state)))
    start = np.asarray(encode(model, metrics["talents"][0]))
    # From the decoder's centre to within 0.03 of the target in both coordinates.
    assert np.linalg.norm(start - TARGET_Y) > 0.3
    np.testing.assert_allclose(learned, TARGET_Y, atol=0.03)
    # The reward the episodes earned rose with it.
    assert float(metrics["return"][-5:].mean()) > float(metrics["return"][:5].mean())
