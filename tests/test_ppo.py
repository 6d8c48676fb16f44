"""PPO: GAE against a plain-Python reference, one trace per train call, chunked = uninterrupted,
checkpoint resume bit for bit, learning on the real simulator, and 2-device data parallelism."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from swarmjax.env.types import FIRST, LAST, MID, EnvParams, Observation, TimeStep
from swarmjax.train.checkpoint import CheckpointStore
from swarmjax.policy import NetworkConfig
from swarmjax.train.config import TrainConfig
from swarmjax.train.ppo import gae, make_train, make_trainer
from swarmjax.train.run import over_seeds
from two_devices import run_in_two_processes, run_on_two_devices

# --------------------------------------------------------------------------- a toy environment


@struct.dataclass
class ToyState:
    goal: jnp.ndarray
    t: jnp.ndarray
    talents: jnp.ndarray
    key: jnp.ndarray


class ToyEnv:
    """Pick the building whose probability feature is 1 within 4 tries; auto-resets.

    Success pays ``1 - |search talent - 0.2|`` so the talent head has something to learn. It
    compiles in a second, for the tests about the training loop itself.
    """

    U, G, B, A = 2, 2, 4, 2
    num_actions = 3 * B

    def _obs(self, s):
        z = lambda *shape: jnp.zeros(shape)  # noqa: E731
        U, G, B, A = self.U, self.G, self.B, self.A
        return Observation(
            mission=z(3), uav=z(U, 5), uav_adj=z(U, U), uav_mask=jnp.ones(U, bool),
            ugv=z(G, 6), ugv_adj=z(G, G), ugv_mask=jnp.ones(G, bool),
            buildings=z(B, 5).at[:, 2].set(jax.nn.one_hot(s.goal, B)), bld_adj=1.0 - jnp.eye(B),
            bld_mask=jnp.ones(B, bool), adversaries=z(A, 3), adv_adj=z(A, A), adv_mask=jnp.zeros(A, bool),
            acting=z(4), talents=s.talents / jnp.array([1.0, 30.0, 14_000.0]),
            action_mask=jnp.arange(3 * B) < B, bomb_route=z(B),
        )  # fmt: skip

    def _extras(self, ret, success, s):
        return {"return": ret, "success": success, "survival": jnp.float32(1), "time_s": s.t.astype(jnp.float32)}

    def reset(self, key, params):
        k_goal, k_next = jax.random.split(key)
        s = ToyState(jax.random.randint(k_goal, (), 0, self.B), jnp.int32(0), params.talents, k_next)
        extras = self._extras(jnp.float32(0), False, s)
        return s, TimeStep(jnp.int32(FIRST), jnp.float32(0), jnp.float32(1), self._obs(s), extras)

    def step(self, s, action, reset_params):
        hit = action % self.B == s.goal
        s = s.replace(t=s.t + 1)
        done = hit | (s.t >= 4)
        reward = jnp.where(hit, 1.0 - jnp.abs(s.talents[0] - 0.2), jnp.where(done, -1.0, 0.0)).astype(jnp.float32)
        key, k_reset = jax.random.split(s.key)
        fresh, fresh_ts = self.reset(k_reset, reset_params)
        pick = lambda a, b: jax.tree.map(lambda x, y: jnp.where(done, x, y), a, b)  # noqa: E731
        ts = TimeStep(
            jnp.where(done, LAST, MID).astype(jnp.int32), reward, jnp.where(done, 0.0, 1.0).astype(jnp.float32),
            pick(fresh_ts.observation, self._obs(s)), self._extras(reward, hit, s),
        )  # fmt: skip
        return pick(fresh, s.replace(key=key)), ts


def stand_in_decode(y):
    """A stand-in Pareto decoder: search in [0, 1], cruise 15..30 m/s, range falling with both."""
    return jnp.stack([y[..., 0], 15.0 + 15.0 * y[..., 1], 14_000.0 - 6_000.0 * y[..., 0] - 6_000.0 * y[..., 1]], -1)


TINY = TrainConfig(
    total_steps=32 * 8 * 8, num_envs=32, num_steps=8, update_epochs=2, num_minibatches=2,
    network=NetworkConfig(width=8, moments=2, hops=1, heads=2), lr=3e-3, anneal_lr=False,  # any length: one program
)  # fmt: skip


# --------------------------------------------------------------------------- GAE


def gae_reference(rewards, values, last_value, conts, gamma, lam):
    T = len(rewards)
    adv = [0.0] * T
    next_adv, next_value = 0.0, last_value
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * conts[t] * next_value - values[t]
        next_adv = delta + gamma * lam * conts[t] * next_adv
        adv[t], next_value = next_adv, values[t]
    return adv


def test_gae_matches_plain_python():
    rng = np.random.default_rng(0)
    T, E = 12, 3
    rewards, values = rng.normal(size=(T, E)), rng.normal(size=(T, E))
    conts = (rng.random((T, E)) > 0.25).astype(float)
    last_value = rng.normal(size=E)
    adv, target = gae(*(jnp.asarray(a, jnp.float32) for a in (rewards, values, last_value, conts)), 0.97, 0.9)
    for e in range(E):
        want = gae_reference(rewards[:, e], values[:, e], last_value[e], conts[:, e], 0.97, 0.9)
        np.testing.assert_allclose(adv[:, e], want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(target, np.asarray(adv) + values, rtol=1e-5, atol=1e-5)


# --------------------------------------------------------------------------- the training loop (toy env)


class CountingEnv(ToyEnv):
    traces = 0

    def step(self, s, action, reset_params):
        CountingEnv.traces += 1  # runs only while JAX traces
        return super().step(s, action, reset_params)


@pytest.fixture(scope="module")
def toy():
    """One trainer, its jitted ``init`` and two-update chunk, shared by the tests below."""
    trainer = make_trainer(TINY, CountingEnv(), decode=stand_in_decode)
    init = jax.jit(trainer.init)
    chunk = jax.jit(lambda s: trainer.update_chunk(s, 2))
    return trainer, init, chunk


def test_train_traces_once_and_equals_its_chunks(toy):
    trainer, init, chunk = toy
    config = TINY.replace(total_steps=TINY.batch_size * 4)
    CountingEnv.traces = 0
    train = jax.jit(make_train(config, CountingEnv(), decode=stand_in_decode))
    state, metrics = train(jax.random.PRNGKey(0))
    jax.block_until_ready(train(jax.random.PRNGKey(1)))
    assert CountingEnv.traces == 1  # one trace of the step for the whole run, and no retrace
    assert metrics["return"].shape == (config.num_updates,)

    chunked, m1 = chunk(init(jax.random.PRNGKey(0)))
    chunked, m2 = chunk(chunked)
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(chunked)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(metrics["return"], np.concatenate([m1["return"], m2["return"]]))


def test_seeds_mapped_on_cpu_are_the_batched_runs(toy):
    # The CLI's program runs seeds with lax.map on a CPU (faster there) and vmap elsewhere; both
    # must train the same independent runs, and each seed must be the run it would be alone.
    trainer, init, chunk = toy
    assert jax.default_backend() == "cpu"
    states = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.PRNGKey(3), 2))
    one_seed = lambda s: trainer.update_chunk(s, 2)  # noqa: E731
    mapped, m_mapped = jax.jit(over_seeds(one_seed))(states)
    batched, m_batched = jax.jit(jax.vmap(one_seed))(states)
    alone, _ = chunk(jax.tree.map(lambda x: x[1], states))
    for a, b, c in zip(jax.tree.leaves(mapped), jax.tree.leaves(batched), jax.tree.leaves(alone)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(a[1], c, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(m_mapped["return"], m_batched["return"], rtol=1e-4, atol=1e-5)


def test_resume_from_checkpoint_is_bit_for_bit(toy, tmp_path):
    _, init, chunk = toy
    state = init(jax.random.PRNGKey(2))
    half, _ = chunk(state)
    store = CheckpointStore(tmp_path / "checkpoints")
    store.save(2, half)
    store.close()
    uninterrupted, metrics = chunk(half)
    restored = CheckpointStore(tmp_path / "checkpoints").restore(state)
    resumed, resumed_metrics = chunk(restored)
    for a, b in zip(jax.tree.leaves(uninterrupted), jax.tree.leaves(resumed)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(metrics["return"], resumed_metrics["return"])


def test_policy_and_talent_head_learn(toy):
    trainer, init, chunk = toy
    state = init(jax.random.PRNGKey(3))
    history = []
    for _ in range(20):
        state, metrics = chunk(state)
        history.append(metrics)
    success = np.concatenate([m["success"] for m in history])
    search = np.concatenate([m["talents"][:, 0] for m in history])
    std = np.concatenate([m["talent_std"][:, 0] for m in history])
    assert success[-5:].mean() > success[:2].mean() + 0.1
    assert search[0] > 0.45 and search[-1] < search[0] - 0.05  # towards the toy's optimum 0.2
    assert std[-1] < std[0]  # more confident as it learns
    assert bool(jnp.all(jnp.isfinite(jnp.asarray(jax.tree.leaves(state.params)[0]))))


def test_one_program_trains_both_modes_and_a_fixed_design_as_a_fixed_only_trainer_does(toy):
    # The mode is an input of the program (TrainState.codesign): a study's two trainings compile
    # once. A fixed design trained through it flies only its design and never moves the talent
    # head, exactly as a trainer without a decoder in its program trains it.
    trainer, init, _ = toy
    design = jnp.array([0.6, 20.0, 9_000.0])
    chunk = jax.jit(lambda s: trainer.update_chunk(s, 2))
    CountingEnv.traces = 0
    codesign, _ = chunk(init(jax.random.PRNGKey(4)))
    start = init(jax.random.PRNGKey(4), design, False)
    fixed, metrics = chunk(start)
    assert CountingEnv.traces == 1
    assert bool(codesign.codesign) and not bool(fixed.codesign)
    np.testing.assert_array_equal(fixed.runner.env_state.talents, np.broadcast_to(design, (TINY.num_envs, 3)))
    np.testing.assert_array_equal(metrics["talents"], np.broadcast_to(design, (2, 3)))
    np.testing.assert_array_equal(metrics["talent_std"], 0.0)
    for name in ("talent_head", "undecided_talents"):
        for a, b in zip(jax.tree.leaves(start.params["params"][name]), jax.tree.leaves(fixed.params["params"][name])):
            np.testing.assert_array_equal(a, b)

    fixed_only = make_trainer(TINY.replace(mode="fixed"), ToyEnv(), fixed_talents=design)
    alone, alone_metrics = jax.jit(lambda k: fixed_only.update_chunk(fixed_only.init(k), 2))(jax.random.PRNGKey(4))
    for a, b in zip(jax.tree.leaves(fixed.params), jax.tree.leaves(alone.params)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(metrics["return"], alone_metrics["return"], rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------- two devices


def test_two_device_training(tmp_path):
    out = run_on_two_devices(
        f"""
        import json
        import jax, numpy as np
        from test_ppo import TINY, ToyEnv, stand_in_decode
        from swarmjax.train.run import train_run
        assert len(jax.devices()) == 2
        config = TINY.replace(total_steps=32 * 8 * 30)
        train_run({str(tmp_path / "run")!r}, config, seeds=2, devices=2, progress=False,
                  env=ToyEnv(), talents={{"decode": stand_in_decode}})
        rows = [json.loads(l) for l in open({str(tmp_path / "run" / "metrics.jsonl")!r})]
        first = np.mean([r["success"] for r in rows[:4]]); last = np.mean([r["success"] for r in rows[-4:]])
        print(json.dumps({{"first": first, "last": last, "rows": len(rows)}}))
        """,
        timeout=300,
    )
    assert out["rows"] == 2 * 30
    assert out["last"] > out["first"] + 0.05  # measured: 0.52 -> 0.61


def test_two_processes_train_the_run_one_process_with_two_devices_trains(tmp_path):
    # Each run is interrupted after its first chunk (the newest checkpoint removed) and resumed: in
    # two processes the checkpoint holds each one's environments, and each must read its own back.
    body = """
        import json, os, shutil
        import jax
        from jax.experimental import multihost_utils
        from test_ppo import TINY, ToyEnv, stand_in_decode
        from swarmjax.train.run import train_run
        run = sys.argv[1]
        kw = dict(seeds=2, devices=2, progress=False, env=ToyEnv(), talents={"decode": stand_in_decode},
                  chunk=2, checkpoint_every_s=0)
        config = TINY.replace(total_steps=TINY.batch_size * 4)
        first = train_run(run, config, **kw)
        if jax.process_index() == 0:
            shutil.copytree(f"{run}/checkpoints/4", f"{run}/uninterrupted/4")
            shutil.rmtree(f"{run}/checkpoints/4")
            os.remove(f"{run}/talents.json")
        multihost_utils.sync_global_devices("interrupted")
        again = train_run(run, config, resume=True, **kw)
        print(json.dumps({"first": first, "again": again, "devices": len(jax.local_devices())}))
        """
    two, one = tmp_path / "two_processes", tmp_path / "one_process"
    by_process = run_in_two_processes(body.replace("sys.argv[1]", repr(str(two))), timeout=300)
    alone = run_on_two_devices(body.replace("sys.argv[1]", repr(str(one))), timeout=300)
    assert [out.pop("devices") for out in by_process] == [1, 1] and alone.pop("devices") == 2
    assert by_process[0] == by_process[1] == alone
    assert alone["again"] == alone["first"]
    # Process 0 alone writes the run's files: the same rows as the one-process run, once.
    assert (two / "metrics.csv").read_text() == (one / "metrics.csv").read_text()
    assert len((two / "metrics.jsonl").read_text().splitlines()) == 4 * 2
    # Both checkpoints load in this one-device process, as `swarmjax evaluate` loads them.
    resumed, uninterrupted, reference = (
        jax.tree.leaves(CheckpointStore(d).restore_params())
        for d in (two / "checkpoints", two / "uninterrupted", one / "checkpoints")
    )
    for a, b, c in zip(resumed, uninterrupted, reference):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_two_device_training_with_the_real_simulator(tmp_path):
    # The simulator's batched tick loop mixes per-device keys with constants made inside the mapped
    # function; shard_map's replication check can reject that, which the toy env cannot show.
    out = run_on_two_devices(
        f"""
        import json
        import jax, numpy as np
        from test_ppo import TINY
        from swarmjax.train.run import train_run
        assert len(jax.devices()) == 2
        learned = train_run({str(tmp_path / "run")!r}, TINY.replace(total_steps=32 * 8 * 2), devices=2, progress=False)
        rows = [json.loads(l) for l in open({str(tmp_path / "run" / "metrics.jsonl")!r})]
        episodes = sum(r["episodes"] for r in rows)
        print(json.dumps({{"rows": len(rows), "range_m": learned["range_m"], "episodes": episodes}}))
        """,
        timeout=600,
    )
    assert out["rows"] == 2 and out["episodes"] > 0
    assert 1_000.0 < out["range_m"] < 60_000.0  # a decoded Pareto talent, finite

    # The run's checkpoints were written from two host devices; a plain one-device process (what
    # `swarmjax evaluate RUN` is) must load them. Orbax alone refused: "Topology mismatch".
    one_device = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"} | {"JAX_PLATFORMS": "cpu"}
    evaluate = [sys.executable, "-m", "swarmjax.cli", "evaluate", str(tmp_path / "run"), "--episodes", "4", "--json"]
    proc = subprocess.run(evaluate, env=one_device, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    tested = json.loads(proc.stdout)
    assert 0.0 <= tested["success_rate"] <= 1.0
    assert tested["talents"][0]["range_m"] == pytest.approx(out["range_m"], rel=1e-5)


# --------------------------------------------------------------------------- kickstarting (a teacher loss)


def test_kickstart_weight_falls_linearly_to_zero_and_stays_there():
    from swarmjax.train.ppo import kickstart_weight

    config = TINY.replace(kickstart_coef=2.0, kickstart_fraction=0.5)  # 8 updates: gone after 4
    weights = [float(kickstart_weight(config, jnp.int32(u))) for u in range(config.num_updates)]
    np.testing.assert_allclose(weights, [2.0, 1.5, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0], atol=1e-6)
    assert float(kickstart_weight(TINY, jnp.int32(0))) == 0.0  # off by default


def test_teacher_cross_entropy_is_the_greedy_orders_mean_negative_log_probability():
    from swarmjax.env.baselines import greedy_policy
    from swarmjax.policy import MASKED_LOGIT
    from swarmjax.train.ppo import teacher_cross_entropy

    env = ToyEnv()
    params = EnvParams(talents=jnp.zeros(3))
    obs = jax.vmap(lambda k: env.reset(k, params)[1].observation)(jax.random.split(jax.random.PRNGKey(0), 6))
    logits = jax.random.normal(jax.random.PRNGKey(1), (6, env.num_actions))
    logits = jnp.where(obs.action_mask, logits, MASKED_LOGIT)
    orders = [int(greedy_policy(None, jax.tree.map(lambda x: x[i], obs))) for i in range(6)]
    logp = np.asarray(jax.nn.log_softmax(logits))
    want = -np.mean([logp[i, a] for i, a in enumerate(orders)])
    np.testing.assert_allclose(teacher_cross_entropy(logits, obs), want, rtol=1e-5)
    # An order the policy may not give (here: ruled out for the first two observations) is skipped.
    ruled_out = logits.at[jnp.arange(2), jnp.array(orders[:2])].set(MASKED_LOGIT)
    want = -np.mean([jax.nn.log_softmax(ruled_out[i])[a] for i, a in enumerate(orders) if i >= 2])
    np.testing.assert_allclose(teacher_cross_entropy(ruled_out, obs), want, rtol=1e-5)


def test_kickstarting_pulls_the_policy_to_the_greedy_order():
    config = TINY.replace(kickstart_coef=5.0, kickstart_fraction=1.0, total_steps=TINY.batch_size * 4)
    train = jax.jit(make_train(config, ToyEnv(), decode=stand_in_decode))
    _, metrics = train(jax.random.PRNGKey(0))
    ce = np.asarray(metrics["teacher_ce"])
    assert ce.shape == (4,) and np.all(np.isfinite(ce))
    assert ce[-1] < 0.5 * ce[0]  # the toy's greedy order is its goal, which the teacher shows at once
    plain = jax.jit(make_train(TINY.replace(total_steps=TINY.batch_size * 4), ToyEnv(), decode=stand_in_decode))
    assert "teacher_ce" not in plain(jax.random.PRNGKey(0))[1]  # the paper's loss, unchanged


# --------------------------------------------------------------------------- the roofline's count


def test_update_arithmetic_multiplies_the_pieces_out():
    from swarmjax.bench.roofline import update_arithmetic

    trainer = make_trainer(TINY, ToyEnv(), decode=stand_in_decode)
    state = trainer.init(jax.random.PRNGKey(0))
    counted = update_arithmetic(trainer, state, jax.random.PRNGKey(1))
    assert (counted.forward_passes, counted.gradient_steps, counted.steps) == (9, 4, 256)
    assert counted.per_step == pytest.approx((9 * counted.forward_flops + 4 * counted.gradient_flops) / 256)
    # A minibatch of 128 transitions: its gradient is the forward pass of those and about twice
    # that again for the backward pass (plus the optimiser), per observation.
    per_observation = counted.forward_flops / TINY.num_envs
    assert 2.5 * per_observation < counted.gradient_flops / 128 < 4.5 * per_observation
