"""The talent-infused actor-critic: shapes, masking, the hybrid distribution, the decoder, GCAPCN equivariance,
the dense layer's gradient."""

import dataclasses
import functools
import math

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmjax.env.types import Observation
from swarmjax.policy import (
    GCAPCN,
    MASKED_LOGIT,
    ActorCritic,
    NetworkConfig,
    TalentHead,
    decode_sample,
    hybrid_entropy,
    hybrid_log_prob,
)
from swarmjax.policy.attention import AttentionDecoder, _Kernel
from swarmjax.policy.dense import Dense, dot_general
from swarmjax.policy.gcapcn import _Capsules

U, G, B, A = 3, 2, 5, 4
E = 6  # batch of observations


@functools.partial(jax.jit, static_argnames="batch")
def random_obs(key, batch=(E,)):
    """Random observations with valid masks: at least one real node per graph and one valid action."""
    ks = iter(jax.random.split(key, 32))
    u = lambda *shape: jax.random.uniform(next(ks), (*batch, *shape))  # noqa: E731

    def graph(n, f):
        x = u(n, f)
        mask = (u(n) > 0.4).at[..., 0].set(True)
        d = u(n, n)
        adj = 1.0 / (1.0 + (d + jnp.swapaxes(d, -1, -2)) / 2) * (1 - jnp.eye(n))
        adj = adj * mask[..., :, None] * mask[..., None, :]
        return x, adj, mask

    uav, uav_adj, uav_mask = graph(U, 5)
    ugv, ugv_adj, ugv_mask = graph(G, 6)
    bld, bld_adj, bld_mask = graph(B, 5)
    adv, adv_adj, adv_mask = graph(A, 3)
    action_mask = (u(3 * B) > 0.5) & jnp.tile(bld_mask, (1,) * len(batch) + (3,))
    action_mask = action_mask.at[..., 0].set(True)
    return Observation(
        mission=u(3), uav=uav, uav_adj=uav_adj, uav_mask=uav_mask, ugv=ugv, ugv_adj=ugv_adj, ugv_mask=ugv_mask,
        buildings=bld, bld_adj=bld_adj, bld_mask=bld_mask, adversaries=adv, adv_adj=adv_adj, adv_mask=adv_mask,
        acting=u(4), talents=u(3), action_mask=action_mask,
        bomb_route=((u(B) > 0.5) & bld_mask).astype(jnp.float32),
    )  # fmt: skip


def stand_in_decode(y):
    """A stand-in Pareto decoder (the real one lives in swarmjax.design.pareto)."""
    search, v = y[..., 0], y[..., 1]
    lo, hi = 16.0 + 2.0 * search, 24.0 + 3.0 * search
    cruise = lo + v * (hi - lo)
    return jnp.stack([search, cruise, 14_000.0 - 300.0 * cruise + 1_000.0 * (1.0 - search)], -1)


@pytest.fixture(scope="module")
def model():
    net = ActorCritic(NetworkConfig(width=16, moments=2, hops=2, layers=1, heads=2))
    obs = random_obs(jax.random.PRNGKey(0))
    params = jax.jit(net.init)(jax.random.PRNGKey(1), obs, jnp.zeros(E, bool))
    apply = jax.jit(net.apply)
    return net, params, apply, obs


def test_shapes(model):
    net, params, apply, obs = model
    logits, value, talents = apply(params, obs, jnp.zeros(E, bool))
    assert logits.shape == (E, 3 * B) and value.shape == (E,)
    assert talents.mean.shape == (2,) and talents.log_std.shape == (2,)


def test_only_the_critic_sees_whether_talents_are_undecided(model):
    net, params, apply, obs = model
    logits, value, _ = apply(params, obs, jnp.zeros(E, bool))
    undecided = jnp.arange(E) % 2 == 0
    logits_u, value_u, _ = apply(params, obs, undecided)
    np.testing.assert_array_equal(logits_u, logits)
    np.testing.assert_array_equal(value_u[~undecided], value[~undecided])
    assert not np.allclose(value_u[undecided], value[undecided])  # the learned embedding, not the talents


def test_masked_actions_have_zero_probability(model):
    net, params, apply, obs = model
    logits = apply(params, obs, jnp.zeros(E, bool))[0]
    probs = jax.nn.softmax(logits)
    assert np.all(np.asarray(probs)[~np.asarray(obs.action_mask)] == 0.0)
    np.testing.assert_allclose(probs.sum(-1), 1.0, rtol=1e-6)
    samples = jax.random.categorical(jax.random.PRNGKey(2), logits, shape=(500, E))
    assert bool(jnp.take_along_axis(obs.action_mask, samples.T, axis=-1).all())
    valid_logits = np.asarray(logits)[np.asarray(obs.action_mask)]
    assert np.all(np.abs(valid_logits) <= 10.0)  # tanh clipping C = 10


def test_hybrid_log_prob_equals_direct_computation(model):
    net, params, apply, obs = model
    first = jnp.arange(E) % 2 == 0
    logits, _, talents = apply(params, obs, first)
    action = jax.random.categorical(jax.random.PRNGKey(3), logits)
    y = talents.sample(jax.random.PRNGKey(4), (E,))
    got = hybrid_log_prob(logits, action, talents, y, first)

    lg = np.asarray(logits, np.float64)
    p = np.exp(lg - lg.max(-1, keepdims=True))
    p /= p.sum(-1, keepdims=True)
    mu, sd = np.asarray(talents.mean, np.float64), np.exp(np.asarray(talents.log_std, np.float64))
    yn = np.asarray(y, np.float64)
    normal = -0.5 * ((yn - mu) / sd) ** 2 - np.log(sd * math.sqrt(2 * math.pi))
    want = np.log(p[np.arange(E), np.asarray(action)]) + np.asarray(first) * normal.sum(-1)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)

    entropy = hybrid_entropy(logits, talents, first)
    cat_entropy = -np.sum(np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0), -1)
    normal_entropy = np.sum(np.log(sd) + 0.5 * math.log(2 * math.pi * math.e))
    np.testing.assert_allclose(entropy, cat_entropy + np.asarray(first) * normal_entropy, rtol=1e-5, atol=1e-5)
    assert bool(jnp.isfinite(jax.grad(lambda lg: hybrid_entropy(lg, talents, first).sum())(logits)).all())


def test_attention_decoder_is_the_attention_model_computed_the_plain_way():
    k_ctx, k_nodes, k_mask, k_init = jax.random.split(jax.random.PRNGKey(8), 4)
    width, heads, clip = 16, 4, 10.0
    context = jax.random.normal(k_ctx, (E, 6 * width))
    nodes = jax.random.normal(k_nodes, (E, B, width))
    mask = (jax.random.uniform(k_mask, (E, B)) > 0.3).at[0].set(False)  # row 0: no real building
    decoder = AttentionDecoder(width, heads, clip)
    params = decoder.init(k_init, context, nodes, mask)["params"]
    got = decoder.apply({"params": params}, context, nodes, mask)

    w = {name: np.asarray(p["kernel"], np.float64) for name, p in params.items()}
    c, f, m = np.asarray(context, np.float64), np.asarray(nodes, np.float64), np.asarray(mask)
    d = width // heads
    q = np.einsum("ec,chd->ehd", c, w["query"])
    keys, values = np.einsum("ebn,nhd->ebhd", f, w["key"]), np.einsum("ebn,nhd->ebhd", f, w["value"])
    compat = np.where(m[:, None, :], np.einsum("ehd,ebhd->ehb", q, keys) / math.sqrt(d), -np.inf)
    attn = np.exp(compat - compat.max(-1, keepdims=True, initial=-1e300))
    total = attn.sum(-1, keepdims=True)
    attn = np.divide(attn, total, out=np.zeros_like(attn), where=total > 0)  # no real building: no attention
    glimpse = np.einsum("ehd,hdk->ek", np.einsum("ehb,ebhd->ehd", attn, values), w["combine"])
    glimpse += np.asarray(params["combine"]["bias"], np.float64)
    pointer = np.einsum("ebn,nk->ebk", f, w["pointer"])
    want = clip * np.tanh(np.einsum("ek,ebk->eb", glimpse, pointer) / math.sqrt(width))
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)
    # The weights are what the plain model's nn.DenseGeneral layers would have started from.
    plain = nn.DenseGeneral((heads, d), use_bias=False).init(jax.random.PRNGKey(9), nodes)["params"]["kernel"]
    mine = _Kernel((width, heads, d)).init(jax.random.PRNGKey(9))["params"]["kernel"]
    np.testing.assert_array_equal(mine, plain)


@pytest.mark.parametrize("normalized", [False, True])
def test_gcapcn_is_permutation_equivariant(normalized):
    obs = random_obs(jax.random.PRNGKey(5), batch=())
    x, adj, mask = obs.buildings, obs.bld_adj, obs.bld_mask
    enc = GCAPCN(width=16, moments=3, hops=2, layers=2, normalized=normalized)
    params = jax.jit(enc.init)(jax.random.PRNGKey(6), x, adj, mask)
    apply = jax.jit(enc.apply)
    out = apply(params, x, adj, mask)
    perm = jax.random.permutation(jax.random.PRNGKey(7), B)
    out_perm = apply(params, x[perm], adj[perm][:, perm], mask[perm])
    np.testing.assert_allclose(out_perm, out[perm], rtol=1e-5, atol=1e-5)
    # What a padded slot holds changes nothing, and its embedding is zero.
    junk = jnp.where(mask[:, None], x, 123.0)
    np.testing.assert_allclose(apply(params, junk, adj + (~mask)[:, None], mask), out, rtol=1e-5, atol=1e-5)
    assert bool((out[~mask] == 0).all())


@pytest.mark.parametrize("moments, hops, layers", [(3, 2, 2), (2, 1, 1), (1, 0, 1)])
def test_gcapcn_is_the_plain_capsule_model(moments, hops, layers):
    from swarmjax.policy.gcapcn import laplacian

    obs = random_obs(jax.random.PRNGKey(8), batch=(3,))
    x, adj, mask = obs.buildings, obs.bld_adj, obs.bld_mask
    width = 8
    enc = GCAPCN(width=width, moments=moments, hops=hops, layers=layers)
    params = enc.init(jax.random.PRNGKey(9), x, adj, mask)["params"]
    got = np.asarray(enc.apply({"params": params}, x, adj, mask))
    # The paper's layer, in float64: every capsule L^k F^p, concatenated p-major, through one Dense.
    w = jax.tree.map(lambda a: np.asarray(a, np.float64), params)
    keep = np.asarray(mask, np.float64)[..., None]
    lap = np.asarray(laplacian(adj, mask), np.float64)
    f0 = (np.asarray(x, np.float64) @ w["embed"]["kernel"] + w["embed"]["bias"]) * keep
    f = f0
    for layer in range(layers):
        capsules = [np.linalg.matrix_power(lap, k) @ f**p for p in range(1, moments + 1) for k in range(hops + 1)]
        dense = w[f"capsule_{layer}"]
        f = np.tanh(np.concatenate(capsules, -1) @ dense["kernel"] + dense["bias"]) * keep
    want = (f @ w["out"]["kernel"] + w["out"]["bias"] + f0) * keep
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)
    # The layer's weights are what nn.Dense over the concatenation would have started from.
    plain = nn.Dense(width).init(jax.random.PRNGKey(3), jnp.zeros((moments * (hops + 1) * width,)))["params"]
    mine = _Capsules(width, moments, hops).init(jax.random.PRNGKey(3), jnp.zeros((4, width)), jnp.zeros((4, 4)))
    jax.tree.map(np.testing.assert_array_equal, mine["params"], plain)


def test_normalized_laplacian_is_the_degree_scaled_one_with_spectrum_in_0_2():
    from swarmjax.policy.gcapcn import laplacian

    d = np.random.default_rng(0).uniform(size=(6, 6))
    adj = 1.0 / (1.0 + (d + d.T) / 2) * (1 - np.eye(6))
    mask = np.array([True, True, True, True, False, True])
    adj[5, :] = adj[:, 5] = 0.0  # node 5 is real but isolated
    got = np.asarray(laplacian(jnp.asarray(adj, jnp.float32), jnp.asarray(mask), normalized=True))
    real = [0, 1, 2, 3]
    omega = adj[np.ix_(real, real)]
    scale = 1.0 / np.sqrt(omega.sum(1))
    expected = np.eye(4) - scale[:, None] * omega * scale[None, :]
    np.testing.assert_allclose(got[np.ix_(real, real)], expected, rtol=1e-5, atol=1e-6)
    assert np.all(got[4] == 0) and np.all(got[:, 4] == 0)  # padded
    assert np.all(got[5] == 0) and np.all(got[:, 5] == 0)  # isolated: no message, as with D - Omega
    eig = np.linalg.eigvalsh(got[np.ix_(real, real)])
    assert eig.min() > -1e-5 and eig.max() < 2 + 1e-5


def test_talent_head_samples_decode_inside_the_band():
    head = TalentHead(init_log_std=math.log(2.0))  # a wide Normal: many samples fall outside [0, 1]
    dist = jax.jit(lambda k: head.apply(head.init(k)))(jax.random.PRNGKey(0))
    np.testing.assert_allclose(dist.mean, 0.5)
    y = dist.sample(jax.random.PRNGKey(1), (4096,))
    assert float((jnp.abs(y - 0.5) > 0.5).mean()) > 0.5
    talents = decode_sample(stand_in_decode, y)
    lo, hi = stand_in_decode(jnp.zeros(2)), stand_in_decode(jnp.ones(2))
    corners = stand_in_decode(jnp.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]]))
    assert bool(jnp.all(talents[:, 0] >= lo[0]) & jnp.all(talents[:, 0] <= hi[0]))
    assert bool(jnp.all(talents[:, 1] >= corners[:, 1].min()) & jnp.all(talents[:, 1] <= corners[:, 1].max()))
    assert bool(jnp.isfinite(talents).all())
    assert MASKED_LOGIT < -1e8


def test_building_features_count_goals_and_keep_padding_zero():
    from swarmjax.policy.features import NUM_FEATURES, building_features

    obs = jax.tree.map(lambda x: x[0], random_obs(jax.random.PRNGKey(7)))
    # Two UAVs heading for suspect 3, one for suspect 0, none for the rest; the acting platoon is a UAV.
    uav_goal = jnp.array([3, 3, 0], jnp.float32) / (B - 1)
    obs = obs.replace(
        uav=obs.uav.at[:, 4].set(uav_goal),
        uav_mask=jnp.ones(U, bool),
        ugv=obs.ugv.at[:, 5].set(-1.0),
        acting=obs.acting.at[2].set(1.0),
        bld_mask=jnp.array([True, True, True, True, False]),
    )
    f = np.asarray(building_features(obs, bomb_routes=False))
    assert f.shape == (B, NUM_FEATURES)
    rel = np.asarray(obs.buildings[:4, :2] - obs.acting[:2])
    np.testing.assert_array_equal(f[:4, :3], np.asarray(obs.buildings[:4, 2:5]))  # no absolute position
    np.testing.assert_allclose(f[:4, 3:5], rel, rtol=1e-6)
    np.testing.assert_allclose(f[:4, 5], np.linalg.norm(rel, axis=-1), rtol=1e-6)
    np.testing.assert_array_equal(f[:4, 6], [1, 0, 0, 2])  # same type heading there
    np.testing.assert_array_equal(f[:4, 7], 0)  # no UGV has an order
    np.testing.assert_array_equal(f[:4, 8:], np.asarray(obs.action_mask).reshape(3, B).T[:4])
    np.testing.assert_array_equal(f[4], 0)  # a padded slot stays empty
    with_bombs = np.asarray(building_features(obs, bomb_routes=True))
    assert with_bombs.shape == (B, NUM_FEATURES + 1)
    np.testing.assert_array_equal(with_bombs[:, :NUM_FEATURES], f)
    np.testing.assert_array_equal(with_bombs[:4, -1], np.asarray(obs.bomb_route)[:4])
    np.testing.assert_array_equal(with_bombs[4], 0)


def test_shortest_routes_ablation_masks_detours_unless_nothing_else_is_left():
    from swarmjax.policy.actor_critic import restrict_to_shortest

    mask = jnp.array([[True, False, False, True, True, False], [False, False, True, False, True, False]])
    out = np.asarray(restrict_to_shortest(mask, 2))
    np.testing.assert_array_equal(out[0], [True, False, False, False, False, False])
    np.testing.assert_array_equal(out[1], mask[1])  # no shortest-route order: the full mask stays


ABLATIONS = [{"encoder": "mlp"}, {"path_classes": 1}, {"derived_features": False}, {"bomb_routes": False}]
OPTIONS = [{"greedy_prior": 3.0}, {"pointer_init_scale": 0.01}, {"shared_encoders": False}]


@pytest.mark.parametrize("kwargs", ABLATIONS + OPTIONS)
def test_ablation_networks_keep_the_interface(kwargs):
    obs = random_obs(jax.random.PRNGKey(3))
    net = ActorCritic(NetworkConfig(width=8, moments=1, hops=1, heads=2, **kwargs))
    params = net.init(jax.random.PRNGKey(0), obs, jnp.ones(E, bool))
    logits, value, _ = net.apply(params, obs, jnp.ones(E, bool))
    assert logits.shape == (E, 3 * B) and value.shape == (E,)
    assert np.all(np.asarray(logits)[~np.asarray(obs.action_mask)] == MASKED_LOGIT)
    assert np.isfinite(np.asarray(value)).all()


def test_greedy_prior_adds_its_learned_weight_to_the_greedy_order_alone():
    from swarmjax.env.baselines import greedy_policy

    obs = random_obs(jax.random.PRNGKey(5), batch=(2, 3))
    undecided = jnp.zeros((2, 3), bool)
    plain = ActorCritic(NetworkConfig(width=8, moments=1, hops=1, heads=2))
    prior = ActorCritic(dataclasses.replace(plain.net, greedy_prior=2.5))
    params = plain.init(jax.random.PRNGKey(0), obs, undecided)
    assert float(prior.init(jax.random.PRNGKey(0), obs, undecided)["params"]["greedy_weight"]) == 2.5
    logits, value, _ = plain.apply(params, obs, undecided)
    shifted, shifted_value, _ = prior.apply({"params": {**params["params"], "greedy_weight": 2.5}}, obs, undecided)
    mask = np.asarray(obs.action_mask)
    orders = [[int(greedy_policy(None, jax.tree.map(lambda x: x[i, j], obs))) for j in range(3)] for i in range(2)]
    bonus = 2.5 * np.eye(3 * B)[np.array(orders)]
    np.testing.assert_allclose(np.where(mask, np.asarray(shifted) - np.asarray(logits), 0.0), bonus * mask, atol=1e-5)
    assert np.all(np.asarray(shifted)[~mask] == MASKED_LOGIT)
    np.testing.assert_array_equal(shifted_value, value)


def test_a_critic_with_encoders_of_its_own_leaves_the_actor_as_it_is():
    obs = random_obs(jax.random.PRNGKey(7))
    undecided = jnp.zeros(E, bool)
    shared = ActorCritic(NetworkConfig(width=8, moments=1, hops=1, heads=2))
    own = ActorCritic(dataclasses.replace(shared.net, shared_encoders=False))
    params = own.init(jax.random.PRNGKey(0), obs, undecided)
    critic_only = {name for name in params["params"] if name.startswith("critic_")}
    names = ("uav_encoder", "ugv_encoder", "bld_encoder", "adv_encoder", "acting_embed", "talent_embed")
    assert critic_only == {f"critic_{name}" for name in names}
    actor_params = {"params": {k: v for k, v in params["params"].items() if k not in critic_only}}
    logits, value, _ = own.apply(params, obs, undecided)
    shared_logits, shared_value, _ = shared.apply(actor_params, obs, undecided)
    np.testing.assert_array_equal(logits, shared_logits)
    assert not np.allclose(value, shared_value)
    grads = jax.grad(lambda p: own.apply(p, obs, undecided)[1].sum())(params)["params"]
    for name in names:
        assert all(float(jnp.abs(g).max()) == 0.0 for g in jax.tree.leaves(grads[name]))
    assert any(float(jnp.abs(g).max()) > 0.0 for g in jax.tree.leaves(grads["critic_bld_encoder"]))


def test_small_pointer_init_starts_the_policy_near_uniform():
    obs = random_obs(jax.random.PRNGKey(6))
    undecided = jnp.zeros(E, bool)
    valid = np.asarray(obs.action_mask)
    uniform = np.broadcast_to(1.0 / valid.sum(-1, keepdims=True), valid.shape)[valid]

    def largest_deviation(scale):
        net = ActorCritic(NetworkConfig(width=8, moments=1, hops=1, heads=2, pointer_init_scale=scale))
        logits, _, _ = net.apply(net.init(jax.random.PRNGKey(0), obs, undecided), obs, undecided)
        return np.abs(np.asarray(jax.nn.softmax(logits))[valid] / uniform - 1.0).max()

    # Within 15 % of uniform, and the scale is what does it: LeCun-normal pointers are far from uniform.
    small, default = largest_deviation(0.01), largest_deviation(1.0)
    assert small < 0.15 and default > 20 * small


def test_unknown_encoder_is_a_clear_error():
    from swarmjax.errors import SwarmjaxError
    from swarmjax.train.config import preset

    with pytest.raises(SwarmjaxError, match="encoder"):
        preset("quick", encoder="transformer")
    with pytest.raises(SwarmjaxError, match="path_classes"):
        preset("quick", path_classes=2)
    with pytest.raises(SwarmjaxError, match="greedy_prior"):
        preset("quick", greedy_prior=-1.0)


@settings(max_examples=8, deadline=None)
@given(
    batch=st.lists(st.integers(1, 5), min_size=0, max_size=2),
    features=st.integers(1, 9),
    width=st.integers(1, 9),
    seed=st.integers(0, 2**16),
)
def test_dense_is_flax_dense_with_the_same_gradients(batch, features, width, seed):
    k_x, k_init, k_mask = jax.random.split(jax.random.PRNGKey(seed), 3)
    x = jax.random.normal(k_x, (*batch, features))
    keep = (jax.random.uniform(k_mask, (*batch, 1)) > 0.3).astype(jnp.float32)
    ours, flax_dense = Dense(width), nn.Dense(width)
    params = flax_dense.init(k_init, x)
    chex.assert_trees_all_equal(ours.init(k_init, x), params)

    def grad(layer):
        # A GCAPCN-like elementwise chain behind the layer, as in the encoders.
        return jax.jit(jax.grad(lambda p, x: jnp.sum(jnp.tanh(layer.apply(p, x) * keep) ** 2), argnums=(0, 1)))

    np.testing.assert_array_equal(ours.apply(params, x), flax_dense.apply(params, x))
    chex.assert_trees_all_close(grad(ours)(params, x), grad(flax_dense)(params, x), rtol=1e-5, atol=1e-6)


def test_dense_dot_general_leaves_other_contractions_to_lax():
    lhs, rhs = jnp.arange(24.0).reshape(2, 3, 4), jnp.arange(24.0).reshape(2, 4, 3)
    numbers = (((2,), (1,)), ((0,), (0,)))  # a batched product, not a dense layer's
    np.testing.assert_array_equal(dot_general(lhs, rhs, numbers), jax.lax.dot_general(lhs, rhs, numbers))
