"""The roofline of ``swarmjax bench train``: XLA's FLOP counts against hand counts, and the peak."""

import jax
import jax.numpy as jnp
import pytest

from swarmjax.bench.roofline import machine_peak, matmul_peak, program_flops
from swarmjax.env.make import make
from swarmjax.policy import ActorCritic, NetworkConfig
from swarmjax.policy.features import building_features


def test_the_flops_of_a_two_layer_mlp_are_its_hand_count():
    batch, inputs, hidden, outputs = 8, 5, 7, 3
    args = (jnp.ones((batch, inputs)), jnp.ones((inputs, hidden)), jnp.ones(hidden), jnp.ones((hidden, outputs)))
    flops = program_flops(lambda x, w1, b1, w2: jnp.tanh(x @ w1 + b1) @ w2, *args)
    # Two products (2 m k n each) and the bias; tanh is a transcendental, not a FLOP.
    assert flops == 2 * batch * inputs * hidden + batch * hidden + 2 * batch * hidden * outputs


def test_abstract_arguments_count_without_running_anything():
    shape = jax.ShapeDtypeStruct((64, 64), jnp.float32)
    assert program_flops(jnp.matmul, shape, shape) == 2 * 64**3


def hand_count(obs, net: NetworkConfig) -> int:
    """The multiply-adds (x2) of the actor-critic's products for a batch of observations."""
    h, moments, hops, heads = net.width, net.moments, net.hops, net.heads
    graphs = [
        (obs.uav, obs.uav_adj),
        (obs.ugv, obs.ugv_adj),
        (building_features(obs, bomb_routes=net.bomb_routes), obs.bld_adj),
        (obs.adversaries, obs.adv_adj),
    ]
    flops = 0
    for x, _ in graphs:
        nodes, features = x.shape[-2:]
        flops += 2 * nodes * features * h  # embed
        flops += 2 * nodes * moments * h * (hops + 1) * h  # capsule projection (Horner form)
        flops += 2 * hops * nodes * nodes * h  # the Laplacian products
        flops += 2 * nodes * h * h  # output projection
    flops += 2 * (obs.acting.shape[-1] + obs.mission.shape[-1]) * h + 2 * obs.talents.shape[-1] * h
    buildings = obs.buildings.shape[-2]
    # Per decoder: the query (6h -> h), its projection into building space, the glimpse's
    # compatibilities and pooling (heads x buildings x h each), the value heads, combine, the
    # pointer's projection and its scores.
    decoder = 2 * 6 * h * h + 2 * h * h + 2 * 2 * heads * buildings * h + 3 * 2 * h * h + 2 * buildings * h
    flops += 3 * decoder
    flops += 2 * 6 * h * h + 2 * h  # value head
    return flops * obs.action_mask.shape[0]


@pytest.fixture
def observations():
    """Four observations of the Buffalo environment's shapes (zeros: a count needs shapes only)."""
    env, params = make("buffalo", scenarios="train")
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    shapes = jax.eval_shape(jax.vmap(env.reset, in_axes=(0, None)), keys, params)[1].observation
    return jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)


def test_the_forward_pass_counts_the_products_of_the_network_by_hand(observations):
    net = NetworkConfig(width=16, moments=2, hops=1, heads=4)
    network = ActorCritic(net)
    undecided = jnp.zeros(observations.action_mask.shape[0], bool)
    params = network.init(jax.random.PRNGKey(1), observations, undecided)
    counted = program_flops(lambda p, o, u: network.apply(p, o, u)[:2], params, observations, undecided)
    by_hand = hand_count(observations, net)
    # XLA also counts the elementwise work (biases, masks, moments, softmax): a small share, and
    # smaller as the products grow with the width.
    assert by_hand <= counted <= 1.12 * by_hand


def test_the_matmul_peak_is_a_rate_of_the_devices():
    peak = matmul_peak(size=256, repeat=2)
    assert peak["devices"] in (1, len(jax.devices())) and peak["flops"] > 1e8
    assert peak["flops"] == pytest.approx(2 * 256**3 * peak["devices"] / peak["seconds"])


def test_the_machine_peak_is_the_better_of_this_process_and_a_plain_one():
    peak = machine_peak(size=128, repeat=2)
    assert peak["plain_process"] > 1e8 and peak["in_process"]["flops"] > 1e8
    assert peak["flops"] == max(peak["plain_process"], peak["in_process"]["flops"])
