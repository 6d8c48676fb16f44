"""The talent-infused actor-critic (paper §4, Fig. 6): GCAPCN encoders, context, MHA decoders.

Data flow for one observation (shapes per environment; any leading batch axes broadcast)::

    UAV, UGV, building, adversary graphs --4 x GCAPCN--> F_UAV [U,h], F_UGV [G,h], F_BLD [B,h], F_ADV [A,h]
    acting platoon (+ mission vector)  --linear--> F_ACT [h]
    talents (env-normalised)           --linear--> F_TAL [h]
    context = concat(mean F_BLD, mean F_UAV, mean F_UGV, mean F_ADV, F_ACT, F_TAL)     [6h]
    3 decoders (aggressive, normal, cautious)(context, F_BLD) --> logits [3, B] --> [3B] (index c*B+b)
    value head(context') --> V(s, Y_TL)

Choices beyond the paper (see ``docs/training.md``):

* The mission vector (remaining time and platoons, paper Table I) has no slot in the paper's
  context; it joins the acting-platoon features, so the context stays ``6h``.
* Actor and critic share the encoders (one forward pass per step instead of two); with
  ``shared_encoders=False`` the critic has encoders and embeddings of its own (measured in
  ``docs/training.md``).
* The critic sees the talents at every step except an episode's first in co-design, where the
  talents are part of the action being chosen: there it sees a learned "talents undecided"
  embedding instead. A baseline that already knows the sampled talents would absorb their effect on
  the return and leave the talent head without a learning signal.
* The talent head is always there. The fixed-design baseline trains the same network with the head
  switched off (its talents never chosen, so it never gets a gradient), which lets one compiled
  training program serve both modes (:mod:`swarmjax.train.ppo`).
"""

from __future__ import annotations

import dataclasses
import math

import flax.linen as nn
import jax
import jax.numpy as jnp

from swarmjax.env.baselines import greedy_policy
from swarmjax.env.types import Observation
from swarmjax.errors import SwarmjaxError
from swarmjax.policy.attention import MASKED_LOGIT, AttentionDecoder
from swarmjax.policy.dense import Dense
from swarmjax.policy.features import building_features
from swarmjax.policy.gcapcn import GCAPCN, masked_mean
from swarmjax.policy.talent import TalentDistribution, TalentHead

#: Path classes, one decoder each (action index ``c * B + b``).
NUM_PATH_CLASSES = 3

#: The graphs each embedding set encodes, one GCAPCN each (parameters ``<graph>_encoder``).
GRAPHS = ("uav", "ugv", "bld", "adv")

#: Name prefixes of the embedding sets: the actor's (shared with the critic by default), the critic's.
EMBEDDING_SETS = ("", "critic_")

#: Node encoders the network can use: the paper's GCAPCN, or a per-node MLP that ignores the
#: graph (the ablation that asks what the graph convolution buys).
ENCODERS = ("gcapcn", "mlp")


class NodeMLP(nn.Module):
    """Per-node two-layer MLP: same interface as :class:`GCAPCN`, adjacency ignored."""

    width: int = 128

    @nn.compact
    def __call__(self, x: jnp.ndarray, adj: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
        del adj
        keep = mask[..., None].astype(x.dtype)
        hidden = jnp.tanh(Dense(self.width, name="hidden")(x))
        return Dense(self.width, name="out")(hidden) * keep


def restrict_to_shortest(action_mask: jnp.ndarray, num_bld: int) -> jnp.ndarray:
    """``bool[..., 3B]``: only aggressive (shortest-route) orders, where any exist.

    The "no path classes" ablation: the policy picks suspects only and every order takes the
    shortest street route. Where no suspect is reachable that way but one is by a detour, the
    full mask stays, so the policy is never left without an action the environment allows.
    """
    classes = jnp.arange(NUM_PATH_CLASSES * num_bld) // num_bld
    shortest = action_mask & (classes == 0)
    return jnp.where(jnp.any(shortest, -1, keepdims=True), shortest, action_mask)


def greedy_orders(obs: Observation) -> jnp.ndarray:
    """``i32[...]``: the order :func:`~swarmjax.env.baselines.greedy_policy` gives at each observation."""
    batch = obs.action_mask.shape[:-1]
    flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[len(batch):]), obs)
    return jax.vmap(greedy_policy, in_axes=(None, 0))(None, flat).reshape(batch)


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """The actor-critic's architecture: a frozen, hashable dataclass (static data of a compiled program).

    Attributes:
        width: embedding length ``h`` of every encoder and decoder (the paper: 128).
        moments: GCAPCN statistical moments ``P``.
        hops: GCAPCN Laplacian powers ``K``.
        layers: GCAPCN capsule layers.
        normalized_laplacian: GCAPCN filters with ``D^-1/2 (D - Omega) D^-1/2`` instead of the
            paper's ``D - Omega`` (:func:`~swarmjax.policy.gcapcn.laplacian`).
        heads: attention heads of the decoders.
        logit_clip: tanh clipping ``C`` of the logits.
        pointer_init_scale: initial scale of the decoders' pointer weights relative to LeCun
            normal (small: the first policy is near uniform over the valid actions;
            :class:`~swarmjax.policy.attention.AttentionDecoder`).
        talent_init_log_std: initial log-std of the talent Normals.
        encoder: node encoder, ``"gcapcn"`` (the paper) or ``"mlp"`` (ablation: no graph convolution).
        path_classes: 3 (choose the route class, the paper) or 1 (ablation: shortest routes only).
        derived_features: append :func:`~swarmjax.policy.features.building_features` to the
            building nodes: distance to the acting platoon, team goals, reachability per class
            (``False``: the paper's five features only).
        bomb_routes: with ``derived_features``, also whether each suspect's aggressive route
            passes a bomb (:attr:`~swarmjax.env.types.Observation.bomb_route`; ``False``: the
            paper's Table I features only, ablation).
        greedy_prior: initial weight of a learned logit bonus for the greedy commander's order
            (a residual policy on the heuristic; 0: no bonus and no weight, the paper's network;
            see ``docs/training.md``).
        shared_encoders: the critic reads the actor's graph embeddings (``False``: the critic has
            its own, twice the network's cost).
    """

    width: int = 128
    moments: int = 3
    hops: int = 2
    layers: int = 1
    normalized_laplacian: bool = False
    heads: int = 8
    logit_clip: float = 10.0
    pointer_init_scale: float = 1.0
    talent_init_log_std: float = math.log(0.3)
    encoder: str = "gcapcn"
    path_classes: int = NUM_PATH_CLASSES
    derived_features: bool = True
    bomb_routes: bool = True
    greedy_prior: float = 0.0
    shared_encoders: bool = True

    def __post_init__(self) -> None:
        if self.encoder not in ENCODERS:
            raise SwarmjaxError(f"encoder must be one of {', '.join(ENCODERS)}, got {self.encoder!r}")
        if self.path_classes not in (1, NUM_PATH_CLASSES):
            raise SwarmjaxError(f"path_classes must be 1 or {NUM_PATH_CLASSES}, got {self.path_classes}")
        for name in ("width", "moments", "layers", "heads"):
            if getattr(self, name) < 1:
                raise SwarmjaxError(f"NetworkConfig.{name} must be at least 1, got {getattr(self, name)}")
        for name in ("hops", "greedy_prior", "pointer_init_scale"):
            if getattr(self, name) < 0:
                raise SwarmjaxError(f"NetworkConfig.{name} must be non-negative, got {getattr(self, name)}")
        if self.width % self.heads:
            raise SwarmjaxError(f"width ({self.width}) must be divisible by heads ({self.heads})")


class ActorCritic(nn.Module):
    """Policy and value network of the architecture ``net``."""

    net: NetworkConfig = NetworkConfig()

    def setup(self) -> None:
        net = self.net

        def encoder(name: str) -> nn.Module:
            if net.encoder == "mlp":
                return NodeMLP(net.width, name=name)
            return GCAPCN(net.width, net.moments, net.hops, net.layers, net.normalized_laplacian, name=name)

        # The actor's encoders and embeddings (``uav_encoder``, ..., ``talent_embed``) and, when
        # not shared, the critic's own set under the same names with ``critic_`` in front.
        for prefix in EMBEDDING_SETS[: 1 if net.shared_encoders else 2]:
            for graph in GRAPHS:
                setattr(self, f"{prefix}{graph}_encoder", encoder(f"{prefix}{graph}_encoder"))
            setattr(self, f"{prefix}acting_embed", Dense(net.width))
            setattr(self, f"{prefix}talent_embed", Dense(net.width))
        # One set of decoder weights per path class, evaluated as one batched op.
        self.decoders = nn.vmap(
            AttentionDecoder,
            in_axes=None,
            out_axes=-2,
            axis_size=NUM_PATH_CLASSES,
            variable_axes={"params": 0},
            split_rngs={"params": True},
        )(net.width, net.heads, net.logit_clip, net.pointer_init_scale)
        self.value_hidden = Dense(net.width)
        self.value_out = Dense(1)
        self.talent_head = TalentHead(init_log_std=net.talent_init_log_std)
        self.undecided_talents = self.param("undecided_talents", nn.initializers.zeros, (net.width,))
        if net.greedy_prior:
            self.greedy_weight = self.param("greedy_weight", nn.initializers.constant(net.greedy_prior), ())

    def _embed(
        self, obs: Observation, buildings: jnp.ndarray, prefix: str
    ) -> tuple[list[jnp.ndarray], jnp.ndarray, jnp.ndarray]:
        """With the embedding set named by ``prefix`` (:data:`EMBEDDING_SETS`): the context's graph
        parts ``[mean F_BLD, mean F_UAV, mean F_UGV, mean F_ADV, F_ACT]`` (each ``f32[..., h]``),
        the building embeddings ``F_BLD`` ``f32[..., B, h]`` and the talent embedding ``F_TAL``."""
        part = lambda name: getattr(self, prefix + name)  # noqa: E731
        f_uav = part("uav_encoder")(obs.uav, obs.uav_adj, obs.uav_mask)
        f_ugv = part("ugv_encoder")(obs.ugv, obs.ugv_adj, obs.ugv_mask)
        f_bld = part("bld_encoder")(buildings, obs.bld_adj, obs.bld_mask)
        f_adv = part("adv_encoder")(obs.adversaries, obs.adv_adj, obs.adv_mask)
        f_act = part("acting_embed")(jnp.concatenate([obs.acting, obs.mission], -1))
        graphs = [
            masked_mean(f_bld, obs.bld_mask),
            masked_mean(f_uav, obs.uav_mask),
            masked_mean(f_ugv, obs.ugv_mask),
            masked_mean(f_adv, obs.adv_mask),
            f_act,
        ]
        return graphs, f_bld, part("talent_embed")(obs.talents)

    def __call__(self, obs: Observation, undecided: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, TalentDistribution]:
        """Evaluate the policy.

        Args:
            obs: an :class:`Observation` with any leading batch axes ``...``.
            undecided: ``bool[...]`` whether the talents are still being chosen at each
                observation (an episode's first step in co-design; never for a fixed design).

        Returns:
            ``(logits, value, talents)``: ``f32[..., 3B]`` logits with invalid actions at
            :data:`MASKED_LOGIT`, ``f32[...]`` values, and the (state-independent) talent
            distribution.
        """
        net = self.net
        buildings = building_features(obs, bomb_routes=net.bomb_routes) if net.derived_features else obs.buildings
        graphs, f_bld, f_tal = self._embed(obs, buildings, "")
        context = jnp.concatenate([*graphs, f_tal], -1)

        logits = self.decoders(context, f_bld, obs.bld_mask)  # [..., 3, B]
        logits = logits.reshape(*logits.shape[:-2], -1)
        if net.greedy_prior:
            logits = logits + self.greedy_weight * jax.nn.one_hot(greedy_orders(obs), logits.shape[-1])
        mask = obs.action_mask
        if net.path_classes == 1:
            mask = restrict_to_shortest(mask, obs.buildings.shape[-2])
        logits = jnp.where(mask, logits, MASKED_LOGIT)

        if not net.shared_encoders:
            graphs, _, f_tal = self._embed(obs, buildings, "critic_")
        f_tal = jnp.where(undecided[..., None], self.undecided_talents, f_tal)
        critic_in = jnp.concatenate([*graphs, f_tal], -1)
        value = self.value_out(jnp.tanh(self.value_hidden(critic_in)))[..., 0]
        return logits, value, self.talent_head()
