"""The talent-infused GCAPCN actor-critic (paper §4) and its hybrid action distribution."""

from swarmjax.policy.actor_critic import NUM_PATH_CLASSES, ActorCritic, NetworkConfig
from swarmjax.policy.attention import MASKED_LOGIT, AttentionDecoder
from swarmjax.policy.gcapcn import GCAPCN, laplacian, masked_mean
from swarmjax.policy.talent import (
    TALENT_DIM,
    Decoder,
    TalentDistribution,
    TalentHead,
    categorical_entropy,
    categorical_log_prob,
    decode_sample,
    hybrid_entropy,
    hybrid_log_prob,
)

__all__ = [
    "NUM_PATH_CLASSES",
    "ActorCritic",
    "NetworkConfig",
    "MASKED_LOGIT",
    "AttentionDecoder",
    "GCAPCN",
    "laplacian",
    "masked_mean",
    "TALENT_DIM",
    "Decoder",
    "TalentDistribution",
    "TalentHead",
    "categorical_entropy",
    "categorical_log_prob",
    "decode_sample",
    "hybrid_entropy",
    "hybrid_log_prob",
]
