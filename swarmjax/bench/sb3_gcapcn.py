"""The paper's policy network for the Stable-Baselines3 reference: GCAPCN encoders in torch.

The paper trained its talent-infused GCAPCN policy with SB3; timing SB3 with its default 64-64
MLP instead would time a network a fraction of the cost of the one the paper (and swarmjax)
trains. :class:`GcapcnExtractor` is an SB3 features extractor that computes what
:class:`swarmjax.policy.ActorCritic` computes up to its context vector: four GCAPCN encoders
(same moments, Laplacian powers, width and ``tanh`` capsules), the acting-platoon and talent
embeddings, and the ``6h`` context of masked means. SB3's own linear heads then read the context,
in place of the three attention decoders: the reference network is, if anything, the cheaper one.

Needs the ``sb3`` extra (torch). Observations arrive as SB3 batches the Gymnasium adapter's
``Dict`` (masks as 0/1 floats).
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

#: ``(node features, adjacency, node mask)`` keys of the four graphs in the observation.
GRAPHS = (
    ("uav", "uav_adj", "uav_mask"),
    ("ugv", "ugv_adj", "ugv_mask"),
    ("buildings", "bld_adj", "bld_mask"),
    ("adversaries", "adv_adj", "adv_mask"),
)


class TorchGcapcn(nn.Module):
    """One GCAPCN layer stack, the torch twin of :class:`swarmjax.policy.GCAPCN`."""

    def __init__(self, in_features: int, width: int, moments: int, hops: int, layers: int = 1):
        super().__init__()
        self.moments, self.hops = moments, hops
        self.embed = nn.Linear(in_features, width)
        self.capsules = nn.ModuleList(nn.Linear(moments * (hops + 1) * width, width) for _ in range(layers))
        self.out = nn.Linear(width, width)

    def forward(self, x: torch.Tensor, adj: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        keep = mask.unsqueeze(-1)
        omega = adj * keep * mask.unsqueeze(-2)
        lap = torch.diag_embed(omega.sum(-1)) - omega
        f0 = self.embed(x) * keep
        f = f0
        for capsule in self.capsules:
            parts = []
            for p in range(1, self.moments + 1):
                filtered = f**p
                for _ in range(self.hops + 1):
                    parts.append(filtered)
                    filtered = lap @ filtered
            f = torch.tanh(capsule(torch.cat(parts, -1))) * keep
        return (self.out(f) + f0) * keep


def _masked_mean(f: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return (f * mask.unsqueeze(-1)).sum(-2) / mask.sum(-1, keepdim=True).clamp(min=1.0)


class GcapcnExtractor(BaseFeaturesExtractor):
    """SB3 features extractor: observation ``Dict`` to the ``6h`` context of the paper's policy.

    Args:
        observation_space: the Gymnasium adapter's ``Dict`` space.
        width: embedding length ``h``.
        moments: GCAPCN moments ``P``.
        hops: GCAPCN Laplacian powers ``K``.
    """

    def __init__(self, observation_space: spaces.Dict, width: int = 128, moments: int = 3, hops: int = 2):
        super().__init__(observation_space, features_dim=6 * width)
        shape = lambda key: observation_space[key].shape  # noqa: E731
        self.encoders = nn.ModuleList(TorchGcapcn(shape(x)[-1], width, moments, hops) for x, _, _ in GRAPHS)
        self.acting = nn.Linear(shape("acting")[-1] + shape("mission")[-1], width)
        self.talents = nn.Linear(shape("talents")[-1], width)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = []
        for encoder, (x, adj, mask) in zip(self.encoders, GRAPHS):
            m = obs[mask].float()
            parts.append(_masked_mean(encoder(obs[x], obs[adj], m), m))
        parts.append(self.acting(torch.cat([obs["acting"], obs["mission"]], -1)))
        parts.append(self.talents(obs["talents"]))
        return torch.cat(parts, -1)
