"""Policy evaluation on a scenario bank: the metrics of the paper's Table/Fig. (success, reward,
survival, completion time) with 95 % intervals: a stratified bootstrap over seeds, test scenarios and
episodes (:mod:`swarmjax.study.intervals`), and beside it the Student-t interval over the seeds' means.

A policy is any pure function ``policy(key, observation) -> action`` on one observation; it is
``vmap``ped over the episodes, so a trained network (``lambda k, o: net.apply(params, k, o)``)
plugs in as it is. All episodes of all seeds run as one batch, and so do several policies tested
together (:func:`evaluate_entrants`): one program for the policies, and the simulator's reset and
step compiled once per map and config for the whole process (:func:`play_in_blocks`), so a study's
sensitivity map and its test stage share them. :func:`play` is the same batch as one
``lax.while_loop``, for use inside ``jit``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
from typing import Any, Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax._compile import cpu_tuned_jit, device_array
from swarmjax.env.env import SwarmEnv
from swarmjax.env.render import MAX_ORDERS, record_orders, trajectory
from swarmjax.env.timeline import episode_facts
from swarmjax.env.types import EnvParams, Observation
from swarmjax.errors import SwarmjaxError
from swarmjax.scenario.banks import ScenarioBank
from swarmjax.scenario.generator import BankGenerator
from swarmjax.study.critical_path import critical_path_summary
from swarmjax.study.intervals import StratifiedBootstrap, episode_layout

Policy = Callable[[jax.Array, Observation], jnp.ndarray]
#: Each metric as the mean of a per-episode field over the episodes where another field holds (``None``: all).
METRIC_FIELDS = {
    "success_rate": ("success", None),
    "reward_mean": ("reward", None),
    "survival_rate": ("survival", None),
    "completion_time_s": ("time_s", "success"),
}
METRICS = tuple(METRIC_FIELDS)
#: Metrics whose outcomes lie in [0, 1]: their interval keeps a width where every outcome is the same.
RATES = ("success_rate", "survival_rate")

# Two-sided 97.5 % Student-t quantiles by degrees of freedom (normal beyond the table).
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


@dataclasses.dataclass(frozen=True)
class Entrant:
    """A policy under test: ``seeds`` independent repetitions of the same episodes.

    Attributes:
        policy: ``policy(policy_params, key, observation) -> action`` on one observation.
        seeds: repetitions; each has its own key, and its own ``policy_params`` if given.
        policy_params: a pytree with a leading seed axis (a trained run's parameters), or ``None``.
        talents: ``f32[seeds, 3]`` the talents each seed flies with, or ``None``.
        params_fn: ``params_fn(key) -> EnvParams`` drawn per episode, or ``None``; with neither,
            episodes fly ``env.default_params()``.
    """

    policy: Callable[[Any, jax.Array, Observation], jnp.ndarray]
    seeds: int
    policy_params: Any = None
    talents: jnp.ndarray | None = None
    params_fn: Callable[[jax.Array], EnvParams] | None = None


#: Episodes per call of the simulator's reset and step programs when :func:`play_in_blocks` runs
#: a batch from the host. Those two programs are compiled once per map and config and shared by
#: every batch of at least this many episodes (a study's sensitivity map and its test stage); a
#: smaller batch is one block of its size rounded up to :data:`BLOCK_QUANTUM` episodes, so small
#: batches of about one size share theirs too.
EPISODE_BLOCK = 512
BLOCK_QUANTUM = 64


def _episode_inputs(
    env: SwarmEnv, entrants: Sequence[Entrant], keys: Sequence[jax.Array], episodes: int
) -> tuple[jax.Array, EnvParams, list[jax.Array]]:
    """Every episode of the flat batch (entrant by entrant, seed by seed, episode by episode): its
    reset key and ``EnvParams``; and per entrant its seeds' acting keys ``[seeds]``."""
    split3 = jax.vmap(lambda k: jax.random.split(k, 3))
    per_episode = jax.vmap(lambda k: jax.random.split(k, episodes))
    reset_keys, params, act_keys = [], [], []
    for entrant, k in zip(entrants, keys):
        k_reset, k_params, k_act = jnp.moveaxis(split3(k), 1, 0)
        if entrant.params_fn is not None:
            drawn = jax.vmap(jax.vmap(entrant.params_fn))(per_episode(k_params))
        else:
            talents = env.default_params().talents if entrant.talents is None else entrant.talents
            talents = jnp.broadcast_to(jnp.asarray(talents)[..., None, :], (entrant.seeds, episodes, 3))
            drawn = EnvParams(talents=talents)
        reset_keys.append(per_episode(k_reset))
        params.append(drawn)
        act_keys.append(k_act)

    def flat(trees: list) -> Any:
        return jax.tree.map(lambda *xs: jnp.concatenate([x.reshape(-1, *x.shape[2:]) for x in xs]), *trees)

    return flat(reset_keys), flat(params), act_keys


def _scenario_index(entrants: Sequence[Entrant], episodes: int, num_scenarios: int) -> np.ndarray:
    """``i32[N]`` the bank scenario of every episode of the flat batch: episode ``i`` of every seed
    plays scenario ``i mod S``."""
    return np.tile(np.arange(episodes, dtype=np.int32) % num_scenarios, sum(e.seeds for e in entrants))


def _actor(entrants: Sequence[Entrant], episodes: int) -> Callable:
    """``act(observations, keys) -> (actions, keys)`` for the flat batch, ``keys`` one array per
    policy group (:func:`_group_keys`).

    Consecutive entrants of one policy function (two trained runs of one network, say) act as one
    batch, so a program holds that policy once: its size and its compile time follow the policies,
    not the entrants. Each seed keeps its own keys and parameters.
    """
    per_episode = jax.vmap(lambda k: jax.random.split(k, episodes))
    bounds = np.cumsum([0] + [e.seeds * episodes for e in entrants])
    acting = []
    for g in _policy_groups(entrants):
        members = [entrants[i] for i in g]
        group_params = None if members[0].policy_params is None else jax.tree.map(
            lambda *xs: jnp.concatenate(xs), *[e.policy_params for e in members]
        )
        seeds = sum(e.seeds for e in members)
        acting.append((members[0].policy, group_params, seeds, bounds[g[0]], bounds[g[-1] + 1]))

    def act(obs: Observation, keys: list[jax.Array]) -> tuple[jnp.ndarray, list[jax.Array]]:
        actions, next_keys = [], []
        for (policy, policy_params, seeds, lo, hi), k in zip(acting, keys):
            k, sub = jnp.moveaxis(jax.vmap(jax.random.split)(k), 1, 0)
            mine = jax.tree.map(lambda x: x[lo:hi].reshape(seeds, episodes, *x.shape[1:]), obs)
            one_seed = lambda pp, ks, os, f=policy: jax.vmap(lambda kk, o: f(pp, kk, o))(ks, os)  # noqa: E731
            in_axes = (None if policy_params is None else 0, 0, 0)
            chosen = jax.vmap(one_seed, in_axes=in_axes)(policy_params, per_episode(sub), mine)
            actions.append(chosen.reshape(-1))
            next_keys.append(k)
        return jnp.concatenate(actions), next_keys

    return act


def _group_keys(entrants: Sequence[Entrant], act_keys: list[jax.Array]) -> list[jax.Array]:
    """The acting keys of :func:`_actor`'s policy groups, from each entrant's."""
    return [jnp.concatenate([act_keys[i] for i in g]) for g in _policy_groups(entrants)]


def _flat_episodes(entrants: Sequence[Entrant], episodes: int, record: Sequence[tuple[int, int, int]]) -> list[int]:
    """Where each recorded ``(entrant, seed, episode)`` sits in the flat batch."""
    bounds = np.cumsum([0] + [e.seeds * episodes for e in entrants])
    return [int(bounds[e] + s * episodes + i) for e, s, i in record]


def _outcomes(env: SwarmEnv, entrants: Sequence[Entrant], episodes: int, state) -> list[dict]:
    """The per-episode outcomes of the flat batch's final ``state``, one dict per entrant of
    ``[seeds, episodes, ...]`` arrays."""
    out = {
        "success": state.search.rescued,
        "reward": jax.vmap(env.final_reward)(state),
        "survival": jax.vmap(env.survival)(state),
        "time_s": state.time,
        "decisions": state.steps,
        **jax.vmap(functools.partial(episode_facts, env.config))(state),
    }
    bounds = np.cumsum([0] + [e.seeds * episodes for e in entrants])
    return [
        {name: v[lo:hi].reshape(e.seeds, episodes, *v.shape[1:]) for name, v in out.items()}
        for e, lo, hi in zip(entrants, bounds[:-1], bounds[1:])
    ]


def play(
    env: SwarmEnv,
    bank: BankGenerator,
    entrants: Sequence[Entrant],
    keys: Sequence[jax.Array],
    episodes: int,
    record: Sequence[tuple[int, int, int]] = (),
) -> tuple[list[dict], tuple[jnp.ndarray, Any]]:
    """Every seed of every entrant, ``episodes`` episodes each (episode ``i`` on bank scenario
    ``i mod S``), as one batch in one ``lax.while_loop`` until every episode has ended. Pure JAX:
    it runs inside ``jit`` and ``vmap`` (:func:`play_in_blocks` plays the same from the host).

    One batch compiles the simulator once for any mix of policies; each policy acts on its own
    slice of the batch. Seed ``s`` of an entrant plays exactly what a lone :func:`rollout` of its
    ``keys[s]`` plays.

    Args:
        keys: ``[seeds]`` PRNG keys of each entrant.
        record: ``(entrant, seed, episode)`` of episodes whose orders to record for a replay.

    Returns:
        ``(outs, (orders, finals))``: one dict per entrant of ``[seeds, episodes, ...]`` arrays
        (``success``, ``reward``, ``survival``, ``time_s``, ``decisions`` and the critical path of
        :func:`~swarmjax.env.timeline.episode_facts`: ``split_s`` ``[seeds, episodes, 5]``,
        ``failure_cause`` ...), and for the recorded episodes their orders
        ``i32[R, MAX_ORDERS, 4]`` (:func:`record_orders`) and final states (leading axis ``R``).
    """
    reset_keys, params, act_keys = _episode_inputs(env, entrants, keys, episodes)
    index = jnp.asarray(_scenario_index(entrants, episodes, bank.num_scenarios))
    state, ts = jax.vmap(lambda k, p, i: env.reset_to(k, p, bank.get(i)))(reset_keys, params, index)
    act = _actor(entrants, episodes)
    recorded = jnp.asarray(_flat_episodes(entrants, episodes, record), jnp.int32)
    pick = lambda tree: jax.tree.map(lambda x: x[recorded], tree)  # noqa: E731

    def body(carry):
        state, ts, keys, orders = carry
        action, keys = act(ts.observation, keys)
        new_state, ts = jax.vmap(env.step)(state, action)
        if record:
            orders = jax.vmap(record_orders)(pick(state), pick(new_state), orders)
        return new_state, ts, keys, orders

    orders = jnp.zeros((len(record), MAX_ORDERS, 4), jnp.int32)
    carry = (state, ts, _group_keys(entrants, act_keys), orders)
    state, _, _, orders = jax.lax.while_loop(lambda c: ~jnp.all(c[0].done), body, carry)
    return _outcomes(env, entrants, episodes, state), (orders, pick(state))


class _Simulator:
    """The simulator's reset and step over a block of episodes, compiled once per block size for
    one map and config and shared by every :func:`play_in_blocks` of the process on them."""

    def __init__(self, env: SwarmEnv):
        def reset(keys, params, scenarios):
            state, ts = jax.vmap(env.reset_to)(keys, params, scenarios)
            return state, ts.observation

        def step(state, action):
            state, ts = jax.vmap(env.step)(state, action)
            return state, ts.observation  # the rest of the time step is never computed

        self.reset, self.step = cpu_tuned_jit(reset), cpu_tuned_jit(step)


#: The shared simulators by map content and config, the most recently used last.
_SIMULATORS: dict[tuple, _Simulator] = {}
#: How many maps' (and configs') simulators a process keeps; the least recently used goes first.
_SIMULATORS_KEPT = 4


def _draws_no_scenario(_key: jax.Array):
    raise SwarmjaxError("the shared simulator programs take their scenarios from the batch, never from a generator")


def _simulator(env: SwarmEnv) -> _Simulator:
    """The shared :class:`_Simulator` of ``env``'s map and config. Environments are told apart by
    their map's arrays, not by identity: a study builds one environment per bank on the same map."""
    digest = hashlib.sha1()
    for leaf in jax.tree.leaves(env.city):
        x = np.asarray(leaf)
        digest.update(f"{x.dtype}{x.shape}".encode())
        digest.update(np.ascontiguousarray(x).tobytes())
    key = (digest.hexdigest(), env.config)
    simulator = _SIMULATORS.pop(key, None)
    if simulator is None:
        simulator = _Simulator(SwarmEnv(env.city, env.config, _draws_no_scenario))
    _SIMULATORS[key] = simulator
    while len(_SIMULATORS) > _SIMULATORS_KEPT:
        del _SIMULATORS[next(iter(_SIMULATORS))]
    return simulator


def play_in_blocks(
    env: SwarmEnv,
    bank: BankGenerator,
    entrants: Sequence[Entrant],
    keys: Sequence[jax.Array],
    episodes: int,
    record: Sequence[tuple[int, int, int]] = (),
) -> tuple[list[dict], tuple[jnp.ndarray, Any]]:
    """:func:`play`, driven from the host, with the simulator's reset and step compiled once per
    map and config for the whole process: the same episodes with the same keys, and the same
    successes, decisions and failure causes; times and rewards may differ from :func:`play`'s in
    the last bits of a float32, since the step is compiled apart from the policies.

    The flat batch is cut into blocks of :data:`EPISODE_BLOCK` episodes (the last padded with
    copies of the batch's last episode, stepped but never counted); the policies act on the whole
    batch at once, in a program of this call's own (its entrants' policies), and each block whose
    episodes have not all ended is stepped by the shared program. A study's sensitivity map and
    its test stage thus compile the simulator once between them. Entrants' ``policy_params`` and
    ``talents`` are the programs' arguments, not constants compiled into them.
    """
    n = sum(e.seeds for e in entrants) * episodes
    size = min(EPISODE_BLOCK, -(-n // BLOCK_QUANTUM) * BLOCK_QUANTUM)
    blocks = -(-n // size)
    real = [min(size, n - b * size) for b in range(blocks)]
    simulator = _simulator(env)
    where = [divmod(i, size) for i in _flat_episodes(entrants, episodes, record)]

    def pad(x):  # [n, ...] -> [blocks * size, ...], repeating the last episode
        return jnp.concatenate([x, jnp.repeat(x[-1:], blocks * size - n, axis=0)])

    def to_blocks(tree: Any) -> list:
        padded = jax.tree.map(lambda x: pad(x).reshape(blocks, size, *x.shape[1:]), tree)
        return [jax.tree.map(lambda x: x[b], padded) for b in range(blocks)]

    def from_blocks(trees: list) -> Any:
        return jax.tree.map(lambda *xs: jnp.concatenate(xs)[:n], *trees)

    def with_arguments(policy_params: list, talents: list) -> list[Entrant]:
        return [dataclasses.replace(e, policy_params=p, talents=t) for e, p, t in zip(entrants, policy_params, talents)]

    @cpu_tuned_jit
    def block_inputs(talents: list, keys: list, scenarios, index: jnp.ndarray, b: jnp.ndarray):
        """Block ``b``'s reset keys, params and scenarios (bank ``scenarios`` and the block's
        ``index`` are arguments, so no bank is compiled into the program), and the acting keys."""
        mine = with_arguments([None] * len(entrants), talents)
        reset_keys, params, act_keys = _episode_inputs(env, mine, keys, episodes)
        if not jax.dtypes.issubdtype(reset_keys.dtype, jax.dtypes.prng_key):
            reset_keys = jax.random.wrap_key_data(reset_keys)  # the same bits, as the shared programs take them
        mine = jax.tree.map(lambda x: jax.lax.dynamic_slice_in_dim(pad(x), b * size, size), (reset_keys, params))
        return (*mine, jax.tree.map(lambda x: x[index], scenarios)), _group_keys(entrants, act_keys)

    @cpu_tuned_jit
    def act(policy_params: list, observations: list, keys: list):
        actions, keys = _actor(with_arguments(policy_params, [None] * len(entrants)), episodes)(
            from_blocks(observations), keys
        )
        return to_blocks(actions), keys

    @cpu_tuned_jit
    def pick(states: list):
        return jax.tree.map(lambda *xs: jnp.stack([xs[b][i] for b, i in where]), *states)

    @cpu_tuned_jit
    def record_step(before, states: list, orders: jnp.ndarray):
        after = pick(states)
        return jax.vmap(record_orders)(before, after, orders), after

    @cpu_tuned_jit
    def finish(states: list) -> list[dict]:
        return _outcomes(env, entrants, episodes, from_blocks(states))

    index = _scenario_index(entrants, episodes, bank.num_scenarios)
    index = np.concatenate([index, np.repeat(index[-1:], blocks * size - n)]).reshape(blocks, size)
    talents, keys = [e.talents for e in entrants], list(keys)
    states, observations = [], []
    for b in range(blocks):
        inputs, group_keys = block_inputs(talents, keys, bank.bank, device_array(index[b]), device_array(b, np.int32))
        state, observation = simulator.reset(*inputs)
        states.append(state)
        observations.append(observation)
    orders = device_array(np.zeros((len(record), MAX_ORDERS, 4), np.int32))
    before = pick(states) if record else None
    running = [b for b in range(blocks) if not np.asarray(states[b].done)[: real[b]].all()]
    policy_params = [e.policy_params for e in entrants]
    while running:
        actions, group_keys = act(policy_params, observations, group_keys)
        for b in running:
            states[b], observations[b] = simulator.step(states[b], actions[b])
        if record:
            orders, before = record_step(before, states, orders)
        running = [b for b in running if not np.asarray(states[b].done)[: real[b]].all()]
    return finish(states), (orders, pick(states) if record else None)


def _policy_groups(entrants: Sequence[Entrant]) -> list[list[int]]:
    """Runs of consecutive entrants with the same policy function and parameter shapes."""

    def signature(e: Entrant) -> tuple:
        leaves, tree = jax.tree.flatten(e.policy_params)
        return tree, [(x.shape[1:], x.dtype) for x in leaves]

    groups: list[list[int]] = []
    for i, e in enumerate(entrants):
        last = entrants[groups[-1][-1]] if groups else None
        if last is not None and last.policy is e.policy and signature(last) == signature(e):
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups


def rollout(env: SwarmEnv, policy: Policy, bank: BankGenerator, key: jax.Array, episodes: int, params_fn=None):
    """Play ``episodes`` episodes of ``policy(key, obs) -> action``, episode ``i`` on bank scenario
    ``i mod S``, to the end.

    Returns a dict of per-episode arrays: ``success``, ``reward``, ``survival``, ``time_s``,
    ``decisions`` and the critical path (:func:`play`).
    """
    entrant = Entrant(lambda _pp, k, obs: policy(k, obs), seeds=1, params_fn=params_fn)
    (out,), _ = play(env, bank, [entrant], [key[None]], episodes)
    return jax.tree.map(lambda x: x[0], out)


def evaluate_entrants(
    env: SwarmEnv,
    entrants: dict[str, Entrant],
    *,
    scenarios: ScenarioBank | BankGenerator,
    episodes: int,
    key: jax.Array,
    replay: Mapping[str, tuple[int, int]] | None = None,
    keep_outcomes: bool = False,
) -> dict[str, dict]:
    """:func:`evaluate` of several policies as one batch (:func:`play_in_blocks`): ``{name: result}``.

    Every entrant's seeds get the keys ``jax.random.split(key, seeds)``, so the entrants meet the
    same episodes and each result equals the entrant's own :func:`evaluate` with that key.

    ``replay`` (``{name: (seed, episode)}``) records those episodes on the way; the named results
    then hold their :class:`~swarmjax.env.render.Trajectory` under ``"replay"`` (for
    :func:`~swarmjax.env.render.plot_replay` and :func:`~swarmjax.env.render.animate`; not JSON).
    Recording costs no extra compilation.

    ``keep_outcomes`` keeps each result's per-episode outcomes under ``"outcomes"``
    (:func:`pooled_outcomes`; not JSON, for :func:`~swarmjax.study.intervals.write_outcomes`).
    """
    seeds = {name: e.seeds for name, e in entrants.items()}
    if episodes < 1 or min(seeds.values(), default=0) < 1:
        raise SwarmjaxError(
            f"evaluate needs at least one episode and one seed per policy, got {episodes} episodes and seeds {seeds}"
        )
    replay = dict(replay or {})
    names = list(entrants)
    for name, (seed, episode) in replay.items():
        if name not in entrants or not (0 <= seed < entrants[name].seeds and 0 <= episode < episodes):
            raise SwarmjaxError(f"no episode {episode} of seed {seed} of {name!r} to replay")
    record = [(names.index(name), seed, episode) for name, (seed, episode) in replay.items()]
    bank = scenarios.generator() if isinstance(scenarios, ScenarioBank) else scenarios
    group = list(entrants.values())
    keys = [jax.random.split(key, e.seeds) for e in group]

    outs, (orders, finals) = play_in_blocks(env, bank, group, keys, episodes, record)
    outs, orders = jax.tree.map(np.asarray, outs), np.asarray(orders)
    per_seed = {
        name: [{metric: v[s] for metric, v in out.items()} for s in range(entrant.seeds)]
        for (name, entrant), out in zip(entrants.items(), outs)
    }
    results = {name: combine(seed_outs, bank.num_scenarios) for name, seed_outs in per_seed.items()}
    for name, out in zip(entrants, outs):
        results[name]["critical_path"] = critical_path_summary(out, env.config)
    if replay:
        # The replays are taken apart on the host: indexing device arrays one by one would compile
        # a slice for every array. (Typed PRNG keys have no NumPy form; the replay does not read them.)
        on_host = lambda x: x if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else np.asarray(x)  # noqa: E731
        finals, stored = jax.tree.map(on_host, (finals, bank.bank))
    for r, (name, (_seed, episode)) in enumerate(replay.items()):
        final = jax.tree.map(lambda x: x[r], finals)
        scenario = jax.tree.map(lambda x: x[episode % bank.num_scenarios], stored)
        results[name]["replay"] = trajectory(env, scenario, orders[r], final)
    if keep_outcomes:
        for name, seed_outs in per_seed.items():
            results[name]["outcomes"] = pooled_outcomes(seed_outs, bank.num_scenarios)
    return results


def interval95(values: list[float]) -> list[float | None]:
    """95 % Student-t interval of the mean of ``values``; ``[None, None]`` below two values (one
    seed says nothing about the spread between seeds, so it gets no interval rather than a point)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size < 2:
        return [None, None]
    half = _T975.get(v.size - 1, 1.96) * v.std(ddof=1) / math.sqrt(v.size)
    return [float(v.mean() - half), float(v.mean() + half)]


def paired_difference(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """Mean of ``a[i] - b[i]`` over paired seeds with its 95 % Student-t interval over the seeds,
    ``ci95_seeds`` (:func:`interval95` of the differences): the comparison of two designs trained and
    tested from the same seeds, as far as the seeds alone tell. The interval that also holds the
    test's scenarios and episodes is :meth:`~swarmjax.study.intervals.StratifiedBootstrap.difference_interval`."""
    if len(a) != len(b) or not len(a):
        raise SwarmjaxError(f"a paired difference needs two equally long, non-empty lists, got {len(a)} and {len(b)}")
    diff = [float(x) - float(y) for x, y in zip(a, b)]
    return {"difference": float(np.mean(diff)), "ci95_seeds": interval95(diff), "seeds": len(diff), "per_seed": diff}


def summarize(out: dict[str, np.ndarray]) -> dict[str, float | None]:
    """The metrics (:data:`METRIC_FIELDS`) of per-episode arrays; ``None`` for a mean over no episode
    (the completion time where no episode succeeded)."""
    summary = {}
    for metric, (field, among) in METRIC_FIELDS.items():
        kept = np.ones(out[field].shape, bool) if among is None else out[among].astype(bool)
        summary[metric] = float(out[field][kept].mean()) if kept.any() else None
    return summary


def evaluate(
    env: SwarmEnv,
    policy: Policy,
    *,
    scenarios: ScenarioBank | BankGenerator,
    episodes: int = 250,
    seeds: int = 5,
    key: jax.Array,
    params_fn: Callable[[jax.Array], EnvParams] | None = None,
    replay: tuple[int, int] | None = None,
) -> dict:
    """Evaluate ``policy`` on ``episodes`` episodes per seed over the bank's scenarios.

    Args:
        env: the environment (its own generator is not used; scenarios come from ``scenarios``).
        policy: ``policy(key, observation) -> action`` for one observation.
        scenarios: the bank; episode ``i`` plays scenario ``i mod S``.
        episodes: episodes per seed.
        seeds: independent repetitions (different keys), resampled by the bootstrap intervals.
        key: PRNG key.
        params_fn: ``params_fn(key) -> EnvParams`` per episode (e.g. talents sampled by a
            co-design policy); default ``env.default_params()``.
        replay: ``(seed, episode)`` to record; its trajectory is then under ``"replay"``
            (see :func:`evaluate_entrants`).

    Returns:
        ``episodes`` (total), ``success_rate``, ``reward_mean``, ``survival_rate``,
        ``completion_time_s`` (mean over successful episodes, ``None`` if none), ``ci95`` and
        ``ci95_seeds`` (per metric ``[low, high]``, see :func:`combine`), ``seeds``, ``per_seed``
        (the metrics of each seed), ``decisions_mean`` (decisions per episode),
        ``per_scenario_success`` and ``critical_path``
        (:func:`~swarmjax.study.critical_path.critical_path_summary`).
    """
    if episodes < 1 or seeds < 1:
        raise SwarmjaxError(f"evaluate needs at least one episode and one seed, got {episodes} and {seeds}")
    entrant = Entrant(lambda _pp, k, obs: policy(k, obs), seeds=seeds, params_fn=params_fn)
    replays = None if replay is None else {"policy": replay}
    return evaluate_entrants(env, {"policy": entrant}, scenarios=scenarios, episodes=episodes, key=key, replay=replays)[
        "policy"
    ]


def pooled_outcomes(outs: list[dict[str, np.ndarray]], num_scenarios: int | None = None) -> dict[str, np.ndarray]:
    """Per-seed episode arrays (each a :func:`rollout` output) laid end to end, seed by seed, with the
    ``scenario`` and ``seed`` of each episode, all ``[N]``: episode ``i`` of every seed played scenario
    ``i mod num_scenarios`` (:func:`~swarmjax.study.intervals.episode_layout`)."""
    pooled = {name: np.concatenate([o[name] for o in outs]) for name in outs[0]}
    pooled["scenario"], pooled["seed"] = episode_layout([len(o["success"]) for o in outs], num_scenarios)
    return pooled


def combine(outs: list[dict[str, np.ndarray]], num_scenarios: int | None = None) -> dict:
    """The evaluation result of per-seed episode arrays (each a :func:`rollout` output): metrics
    pooled over all episodes; per metric, ``ci95``, its 95 % interval from the stratified bootstrap
    over seeds, scenarios and episodes (:class:`~swarmjax.study.intervals.StratifiedBootstrap`), and
    ``ci95_seeds``, the Student-t interval over the seeds' means (:func:`interval95`, none with one
    seed); ``per_seed``, ``decisions_mean``, and with ``num_scenarios`` the ``per_scenario_success``
    rates (episode ``i`` of every seed played scenario ``i mod num_scenarios``; ``None`` for a
    scenario no episode reached). Without ``num_scenarios`` the bootstrap takes each episode index
    for a scenario of its own.

    A bank's scenarios differ far more than its episodes of one scenario do (most are won or lost
    by a policy every time), so the per-scenario rates show which missions decide a comparison, and
    seeds that rescue the same episodes give ``ci95_seeds`` no width while ``ci95`` keeps the
    scenarios' and episodes' spread."""
    per_seed = [summarize(out) for out in outs]
    pooled = pooled_outcomes(outs, num_scenarios)
    result = {"episodes": int(pooled["seed"].size), **summarize(pooled)}
    bootstrap = StratifiedBootstrap(pooled["scenario"], pooled["seed"])
    result["ci95"] = {
        metric: bootstrap.interval(
            pooled[field], None if among is None else pooled[among].astype(bool),
            bounds=(0.0, 1.0) if metric in RATES else None,
        )
        for metric, (field, among) in METRIC_FIELDS.items()
    }
    result["ci95_seeds"] = {m: interval95([s[m] for s in per_seed]) for m in METRICS}
    result["seeds"] = len(outs)
    result["per_seed"] = per_seed
    result["decisions_mean"] = float(pooled["decisions"].mean())
    if num_scenarios is not None:
        wins = np.bincount(pooled["scenario"], pooled["success"].astype(np.float64), num_scenarios)
        played = np.bincount(pooled["scenario"], minlength=num_scenarios)
        result["per_scenario_success"] = [float(w / n) if n else None for w, n in zip(wins, played)]
    return result
