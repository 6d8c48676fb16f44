"""Talent-infused PPO in the PureJaxRL shape (paper Algorithm 1, SPEC §6).

``make_train(config, env, ...)`` returns a pure ``train(key)``: a ``lax.scan`` over updates, each a
``lax.scan`` rollout over the ``vmap``-ped auto-resetting environment, GAE, and minibatch epochs of
the clipped objective, all in one ``jit``. ``jax.vmap(train)`` runs several seeds at once.

The same update also comes in chunks (:class:`Trainer`): ``init(key)`` and
``update_chunk(state) -> (state, metrics)`` run exactly the update body that ``train`` scans over,
so a run that stops after any chunk (for a progress bar or a checkpoint) and goes on ends exactly
where an uninterrupted run ends.

Talents (``codesign`` mode). The talent head is state-independent, so the talents of an episode
can be drawn before the episode exists: every step draws a candidate for each environment and
passes it as the auto-reset's ``reset_params``; when an episode ends, the new episode starts with
that candidate and keeps it to its end. The candidate's log-density is recorded when it is drawn
(under the parameters that drew it, which matters at an update boundary) and enters the hybrid
log-probability of the new episode's first step only.

One program for both modes. Whether the talent head chooses the talents (``codesign``) or every
episode flies the state's ``design`` (``fixed``) is a traced flag of the :class:`TrainState`, not
a branch of the program: the network always has the head, and in fixed mode nothing it computes
reaches an environment, a log-probability or a loss, so its parameters get zero gradients and never
move. A study that trains both modes (same hyper-parameters otherwise) compiles its training once.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from swarmjax.env.types import EnvParams, Observation
from swarmjax.policy import (
    MASKED_LOGIT,
    ActorCritic,
    categorical_log_prob,
    decode_sample,
    hybrid_entropy,
    hybrid_log_prob,
)
from swarmjax.policy.actor_critic import greedy_orders
from swarmjax.policy.talent import TALENT_DIM, Decoder, TalentDistribution
from swarmjax.train.config import TrainConfig


@struct.dataclass
class Runner:
    """What the rollout carries from one step to the next, per environment (leading axis ``E``).

    Attributes:
        env_state: the environments' states.
        obs: :class:`Observation` to act on.
        first: ``bool[E]`` ``obs`` starts its episode.
        talent_y: ``f32[E, 2]`` unclipped talent sample of each running episode.
        talent_logp: ``f32[E]`` its log-density when it was drawn (0 in fixed mode, where the
            sample is not flown).
    """

    env_state: Any
    obs: Observation
    first: jnp.ndarray
    talent_y: jnp.ndarray
    talent_logp: jnp.ndarray


@struct.dataclass
class TrainState:
    """Everything a run needs to go on (what a checkpoint stores).

    Attributes:
        params: network parameters.
        opt_state: optimiser state.
        runner: :class:`Runner`.
        key: PRNG key.
        update: ``i32[]`` updates done.
        design: ``f32[3]`` the talents every episode flies with in ``fixed`` mode (traced, so
            one compiled program trains any design and ``vmap`` trains a population of them);
            unused in ``codesign`` mode.
        codesign: ``bool[]`` the mode: the talent head chooses each episode's talents (``True``)
            or every episode flies ``design`` (``False``).
    """

    params: Any
    opt_state: Any
    runner: Runner
    key: jax.Array
    update: jnp.ndarray
    design: jnp.ndarray
    codesign: jnp.ndarray


@struct.dataclass
class Transition:
    """One step of one environment in a rollout (stacked to ``[T, E, ...]``).

    ``undecided`` marks the steps that chose their episode's talents (co-design, first steps);
    ``logp`` is the hybrid log-probability of the step's action under the behaviour policy.
    """

    obs: Observation
    undecided: jnp.ndarray
    action: jnp.ndarray
    talent_y: jnp.ndarray
    logp: jnp.ndarray
    value: jnp.ndarray
    reward: jnp.ndarray
    cont: jnp.ndarray
    last: jnp.ndarray
    extras: dict


class Batch(NamedTuple):
    """Flattened rollout with its advantages and value targets (leading axis ``T * E``)."""

    transition: Transition
    advantage: jnp.ndarray
    target: jnp.ndarray


def gae(
    reward: jnp.ndarray, value: jnp.ndarray, last_value: jnp.ndarray, cont: jnp.ndarray, gamma: float, lam: float
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Generalised advantage estimation over a rollout.

    Args:
        reward: ``f32[T, ...]`` reward of step ``t``.
        value: ``f32[T, ...]`` ``V(s_t)``.
        last_value: ``f32[...]`` ``V(s_T)`` of the observation after the rollout.
        cont: ``f32[T, ...]`` 1 where ``s_{t+1}`` continues the episode of ``s_t``, else 0.
        gamma: discount.
        lam: GAE lambda.

    Returns:
        ``(advantage, target)``, both ``f32[T, ...]``; ``target = advantage + value``.
    """

    def backward(carry, step):
        next_adv, next_value = carry
        r, v, c = step
        delta = r + gamma * c * next_value - v
        adv = delta + gamma * lam * c * next_adv
        return (adv, v), adv

    _, adv = jax.lax.scan(backward, (jnp.zeros_like(last_value), last_value), (reward, value, cont), reverse=True)
    return adv, adv + value


def _mean_over(x: jnp.ndarray, where: jnp.ndarray, axis_name: str | None) -> jnp.ndarray:
    """Mean of ``x[..., *where.shape]`` over the entries where ``where`` holds, across devices too."""
    w = where.astype(jnp.float32)
    total = jnp.tensordot(x, w, axes=(tuple(range(x.ndim - w.ndim, x.ndim)), tuple(range(w.ndim))))
    count = w.sum()
    if axis_name is not None:
        total, count = jax.lax.psum((total, count), axis_name)
    return total / jnp.maximum(count, 1.0)


@dataclasses.dataclass(frozen=True)
class Trainer:
    """A run of PPO split into its pieces (all pure; ``jit`` and ``vmap`` them as needed).

    Attributes:
        config: the :class:`TrainConfig`.
        network: the :class:`ActorCritic`.
        init: ``(key, design=None, codesign=None) -> TrainState``: fresh parameters and reset
            environments; ``design`` (``f32[3]``) overrides the trainer's ``fixed_talents`` and
            ``codesign`` (``bool[]``, may be traced) the config's mode.
        update: ``TrainState -> (TrainState, metrics)``: one rollout and PPO update.
        talents_of: ``TrainState -> f32[3]`` the deterministic (testing-phase) talents.
        rollout: ``(TrainState, key) -> (Runner, Transition [T, E])``: the update's rollout.
        minibatch_step: ``((params, opt_state), Batch, teacher_weight) -> ((params, opt_state),
            stats)``: one clipped-PPO gradient and optimiser step, ``update_epochs x
            num_minibatches`` of which follow each rollout. With ``rollout`` these are the pieces
            whose arithmetic ``swarmjax bench train`` counts.
    """

    config: TrainConfig
    network: ActorCritic
    init: Callable[..., TrainState]
    update: Callable[[TrainState], tuple[TrainState, dict]]
    talents_of: Callable[[TrainState], jnp.ndarray]
    rollout: Callable[[TrainState, jax.Array], tuple[Runner, Transition]]
    minibatch_step: Callable[..., tuple[tuple[Any, Any], dict]]

    def update_chunk(self, state: TrainState, num_updates: int) -> tuple[TrainState, dict]:
        """``num_updates`` updates in one ``lax.scan``; metrics stacked on a leading axis."""
        return jax.lax.scan(lambda s, _: self.update(s), state, None, length=num_updates)

    def train(
        self, key: jax.Array, design: jnp.ndarray | None = None, codesign: jnp.ndarray | None = None
    ) -> tuple[TrainState, dict]:
        """The whole run: ``init`` then every update (metrics ``[num_updates, ...]``)."""
        return self.update_chunk(self.init(key, design, codesign), self.config.num_updates)


def make_network(config: TrainConfig) -> ActorCritic:
    """The :class:`ActorCritic` a config describes."""
    return ActorCritic(config.network)


def kickstart_weight(config: TrainConfig, update: jnp.ndarray) -> jnp.ndarray:
    """``f32[]`` weight of the loss towards the greedy commander at update ``update`` (0-based):
    ``config.kickstart_coef`` at the start, falling linearly to 0 after ``kickstart_fraction`` of
    the updates and staying there."""
    span = max(config.kickstart_fraction * config.num_updates, 1.0)
    return config.kickstart_coef * jnp.clip(1.0 - update / span, 0.0, 1.0)


def teacher_cross_entropy(logits: jnp.ndarray, obs: Observation) -> jnp.ndarray:
    """``f32[]`` mean ``-log pi(greedy order)`` over the observations whose greedy order the
    policy may give (a restricted action set, ``path_classes=1``, can rule it out)."""
    order = greedy_orders(obs)
    allowed = (jnp.take_along_axis(logits, order[..., None], -1)[..., 0] > MASKED_LOGIT / 2).astype(jnp.float32)
    nll = -categorical_log_prob(logits, order) * allowed
    return nll.sum() / jnp.maximum(allowed.sum(), 1.0)


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    """Adam with global-norm clipping; the talent head gets its own learning rate.

    Under Adam a parameter moves about one learning rate per step whatever its gradient's scale,
    so the talent head's two means can travel at most ``lr x optimiser steps``. SB3 in the paper
    took some 470k Adam steps over 3M decisions (2048-step rollouts, 10 epochs, minibatches of
    64); a batched PPO takes a few hundred to a few thousand, so the talents would barely leave
    their start at the behaviour's learning rate. ``config.talent_lr`` restores their reach.
    """
    steps = config.num_updates * config.update_epochs * config.num_minibatches

    def adam(rate: float) -> optax.GradientTransformation:
        schedule = optax.linear_schedule(rate, 0.0, steps) if config.anneal_lr else rate
        return optax.adam(schedule, eps=1e-5)

    def labels(params: Any) -> Any:
        in_talent_head = lambda path: any(getattr(k, "key", None) == "talent_head" for k in path)  # noqa: E731
        return jax.tree_util.tree_map_with_path(lambda path, _: "talent" if in_talent_head(path) else "policy", params)

    split = optax.multi_transform({"policy": adam(config.lr), "talent": adam(config.talent_lr)}, labels)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), split)


def make_trainer(
    config: TrainConfig,
    env: Any,
    *,
    decode: Decoder | None = None,
    fixed_talents: jnp.ndarray | None = None,
    num_envs: int | None = None,
    axis_name: str | None = None,
) -> Trainer:
    """Build the pieces of a PPO run.

    Args:
        config: hyper-parameters; ``config.mode`` is the mode ``init`` starts runs in by default.
        env: an auto-resetting environment (``swarmjax.env.AutoResetWrapper``): ``reset(key, params)``
            and ``step(state, action, reset_params) -> (state, TimeStep)`` on single environments.
        decode: the Pareto decoder ``f32[..., 2] -> f32[..., 3]``; needed to train in
            ``codesign`` mode, and to start runs of either mode from one program (``init``'s
            ``codesign`` argument). Without it the trainer trains fixed designs only.
        fixed_talents: the design's talents ``f32[3]`` that ``fixed`` mode flies by default.
        num_envs: environments this program steps (default ``config.num_envs``; a device of a
            data-parallel run steps its share).
        axis_name: the mapped device axis to average gradients and metrics over, if any.

    Returns:
        A :class:`Trainer`.
    """
    if config.codesign and decode is None:
        raise ValueError("codesign mode needs the Pareto decoder `decode`")
    default_design = jnp.zeros(3) if fixed_talents is None else jnp.asarray(fixed_talents, jnp.float32)
    n_env = config.num_envs if num_envs is None else num_envs
    if (n_env * config.num_steps) % config.num_minibatches:
        raise ValueError("each device's batch must split into num_minibatches")
    network = make_network(config)
    optimizer = make_optimizer(config)

    def draw_talents(
        dist: TalentDistribution, codesign: jnp.ndarray, design: jnp.ndarray, key: jax.Array
    ) -> tuple[jnp.ndarray, jnp.ndarray, EnvParams]:
        """Candidate talents for every environment's next episode: ``(y [E,2], logp [E], params)``."""
        y = dist.sample(key, (n_env,))
        logp = jnp.where(codesign, dist.log_prob(y), 0.0)
        talents = design if decode is None else jnp.where(codesign, decode_sample(decode, y), design)
        return y, logp, EnvParams(talents=jnp.broadcast_to(talents, (n_env, 3)))

    def talent_head(params: Any) -> TalentDistribution:
        return network.apply(params, method=lambda m: m.talent_head())

    def talents_of(state: TrainState) -> jnp.ndarray:
        if decode is None:
            return state.design
        return jnp.where(state.codesign, decode(talent_head(state.params).mode()), state.design)

    def init(key: jax.Array, design: jnp.ndarray | None = None, codesign: jnp.ndarray | None = None) -> TrainState:
        if codesign is not None and decode is None:
            raise ValueError("choosing the mode at init needs the Pareto decoder `decode`")
        codesign = jnp.asarray(config.codesign if codesign is None else codesign, bool)
        if not config.codesign and design is None and fixed_talents is None:
            raise ValueError("fixed mode needs `fixed_talents` or a `design` to init with")
        design = default_design if design is None else jnp.asarray(design, jnp.float32)
        k_net, k_tal, k_env, key = jax.random.split(key, 4)
        if axis_name is not None:
            # Same parameters on every device, different environments.
            k_tal, k_env = (jax.random.fold_in(k, jax.lax.axis_index(axis_name)) for k in (k_tal, k_env))
        env_keys = jax.random.split(k_env, n_env)
        # The network is initialised from zero observations of the right shapes: the first real
        # observations need talents, and talents need the network.
        shapes = jax.eval_shape(jax.vmap(env.reset), env_keys, EnvParams(talents=jnp.zeros((n_env, 3))))[1].observation
        first = jnp.ones(n_env, bool)
        params = network.init(k_net, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes), first)
        y, logp, env_params = draw_talents(talent_head(params), codesign, design, k_tal)
        env_state, ts = jax.vmap(env.reset)(env_keys, env_params)
        runner = Runner(env_state, ts.observation, first, y, logp)
        return TrainState(params, optimizer.init(params), runner, key, jnp.zeros((), jnp.int32), design, codesign)

    def rollout(state: TrainState, key: jax.Array) -> tuple[Runner, Transition]:
        def step(r: Runner, k: jax.Array) -> tuple[Runner, Transition]:
            k_act, k_tal = jax.random.split(k)
            undecided = r.first & state.codesign
            logits, value, dist = network.apply(state.params, r.obs, undecided)
            action = jax.random.categorical(k_act, logits)
            next_y, next_logp, reset_params = draw_talents(dist, state.codesign, state.design, k_tal)
            env_state, ts = jax.vmap(env.step)(r.env_state, action, reset_params)
            last = ts.last()
            transition = Transition(
                obs=r.obs,
                undecided=undecided,
                action=action,
                talent_y=r.talent_y,
                logp=categorical_log_prob(logits, action) + jnp.where(undecided, r.talent_logp, 0.0),
                value=value,
                reward=ts.reward,
                # With auto-reset, the observation after a last step belongs to the next episode:
                # never bootstrap through it, whatever the discount says.
                cont=ts.discount * (1.0 - last),
                last=last,
                # Only what the episode metrics read travels with the rollout (the rest is per-episode detail).
                extras={name: ts.extras[name] for name in EPISODE_EXTRAS},
            )
            keep = lambda new, old: jnp.where(last.reshape(-1, *[1] * (old.ndim - 1)), new, old)  # noqa: E731
            r = Runner(env_state, ts.observation, last, keep(next_y, r.talent_y), keep(next_logp, r.talent_logp))
            return r, transition

        return jax.lax.scan(step, state.runner, jax.random.split(key, config.num_steps))

    def loss_fn(params: Any, batch: Batch, teacher_weight: jnp.ndarray) -> tuple[jnp.ndarray, dict]:
        tr = batch.transition
        logits, value, dist = network.apply(params, tr.obs, tr.undecided)
        logp = hybrid_log_prob(logits, tr.action, dist, tr.talent_y, tr.undecided)
        ratio = jnp.exp(logp - tr.logp)
        adv = (batch.advantage - batch.advantage.mean()) / (batch.advantage.std() + 1e-8)
        clipped = jnp.clip(ratio, 1.0 - config.clip_eps, 1.0 + config.clip_eps)
        policy_loss = -jnp.minimum(ratio * adv, clipped * adv).mean()
        value_clipped = tr.value + jnp.clip(value - tr.value, -config.clip_eps, config.clip_eps)
        value_loss = 0.5 * jnp.maximum((value - batch.target) ** 2, (value_clipped - batch.target) ** 2).mean()
        entropy = hybrid_entropy(logits, dist, tr.undecided).mean()
        loss = policy_loss + config.vf_coef * value_loss - config.ent_coef * entropy
        stats = {
            "policy_loss": policy_loss,
            "value_loss": value_loss,
            "entropy": entropy,
            "approx_kl": ((ratio - 1.0) - jnp.log(ratio)).mean(),
            "clip_frac": (jnp.abs(ratio - 1.0) > config.clip_eps).mean(),
        }
        if config.kickstart_coef:
            stats["teacher_ce"] = teacher_cross_entropy(logits, tr.obs)
            loss = loss + teacher_weight * stats["teacher_ce"]
        return loss, stats

    def sgd_step(
        carry: tuple[Any, Any], batch: Batch, teacher_weight: jnp.ndarray
    ) -> tuple[tuple[Any, Any], dict]:
        params, opt_state = carry
        grads, stats = jax.grad(loss_fn, has_aux=True)(params, batch, teacher_weight)
        if axis_name is not None:
            # One all-reduce of every gradient laid end to end, not one per parameter array: between
            # processes each collective is a round trip, and there are ~40 arrays (same means).
            flat, unflatten = ravel_pytree(grads)
            grads = unflatten(jax.lax.pmean(flat, axis_name))
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), stats

    def epoch(
        carry: tuple[Any, Any], key: jax.Array, batch: Batch, teacher_weight: jnp.ndarray
    ) -> tuple[tuple[Any, Any], dict]:
        order = jax.random.permutation(key, n_env * config.num_steps)
        minibatches = jax.tree.map(lambda x: x[order].reshape(config.num_minibatches, -1, *x.shape[1:]), batch)
        return jax.lax.scan(functools.partial(sgd_step, teacher_weight=teacher_weight), carry, minibatches)

    def update(state: TrainState) -> tuple[TrainState, dict]:
        key, k_roll, k_epochs = jax.random.split(state.key, 3)
        if axis_name is not None:
            # Parameters stay replicated (same key, same averaged gradients); environments differ.
            k_roll = jax.random.fold_in(k_roll, jax.lax.axis_index(axis_name))
        runner, traj = rollout(state, k_roll)
        last_value = network.apply(state.params, runner.obs, runner.first & state.codesign)[1]
        advantage, target = gae(traj.reward, traj.value, last_value, traj.cont, config.gamma, config.gae_lambda)
        flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), Batch(traj, advantage, target))
        epoch_keys = jax.random.split(k_epochs, config.update_epochs)
        (params, opt_state), stats = jax.lax.scan(
            functools.partial(epoch, batch=flat, teacher_weight=kickstart_weight(config, state.update)),
            (state.params, state.opt_state),
            epoch_keys,
        )
        metrics = {name: value.mean() for name, value in stats.items()}
        if axis_name is not None:
            metrics = jax.lax.pmean(metrics, axis_name)
        new_state = state.replace(params=params, opt_state=opt_state, runner=runner, key=key, update=state.update + 1)
        metrics.update(episode_metrics(traj, new_state))
        return new_state, metrics

    def episode_metrics(traj: Transition, state: TrainState) -> dict:
        """Episodes that ended in the rollout, and where the talent head stands."""
        last = traj.last
        episodes = last.sum().astype(jnp.float32)
        if axis_name is not None:
            episodes = jax.lax.psum(episodes, axis_name)
        metrics = {name: _mean_over(traj.extras[name].astype(jnp.float32), last, axis_name) for name in EPISODE_EXTRAS}
        metrics["episodes"] = episodes
        metrics["talents"] = talents_of(state)
        if decode is None:
            metrics["episode_talents"] = metrics["talents"]
            metrics["talent_std"] = jnp.zeros(TALENT_DIM)
            return metrics
        sampled = decode_sample(decode, traj.talent_y)  # [T, E, 3]
        flown = _mean_over(jnp.moveaxis(sampled, -1, 0), last, axis_name)
        metrics["episode_talents"] = jnp.where(state.codesign, flown, metrics["talents"])
        metrics["talent_std"] = jnp.where(state.codesign, jnp.exp(talent_head(state.params).log_std), 0.0)
        return metrics

    return Trainer(
        config=config,
        network=network,
        init=init,
        update=update,
        talents_of=talents_of,
        rollout=rollout,
        minibatch_step=sgd_step,
    )


#: Episode facts the environment reports at a last step, averaged over the episodes that ended.
EPISODE_EXTRAS = ("return", "success", "survival", "time_s")


def make_train(config: TrainConfig, env: Any, **kwargs: Any) -> Callable[[jax.Array], tuple[TrainState, dict]]:
    """PureJaxRL entry point: a pure ``train(key) -> (final TrainState, metrics per update)``.

    Keyword arguments go to :func:`make_trainer` (``decode`` or ``fixed_talents``). ``jax.jit`` it,
    and ``jax.vmap`` it over keys for several seeds (and, in fixed mode, over a second argument
    ``design f32[3]`` for a population of designs; a third, ``codesign bool[]``, picks the mode).
    """
    return make_trainer(config, env, **kwargs).train
