"""Training configuration: one typed, frozen dataclass and its presets.

A :class:`TrainConfig` is hashable and made of Python scalars, so it is static data of the
compiled training program: two runs with equal configs compile to the same code.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from swarmjax.errors import SwarmjaxError
from swarmjax.policy.actor_critic import ENCODERS, NUM_PATH_CLASSES
from swarmjax.scenario.banks import MAX_TRAIN_SCENARIOS

MODES = ("codesign", "fixed")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """PPO and network hyper-parameters.

    Attributes:
        mode: ``"codesign"`` (talent head on) or ``"fixed"`` (the baseline design, talent head off).
        total_steps: environment decisions per seed over the whole run (rounded down to whole updates).
        num_envs: parallel environments per seed (split over ``num_devices``).
        num_steps: rollout length per environment and update.
        update_epochs: passes over each rollout.
        num_minibatches: minibatches per pass.
        lr: Adam learning rate (the paper: 1e-3).
        talent_lr: Adam learning rate of the talent head (see :func:`swarmjax.train.ppo.make_optimizer`).
        anneal_lr: decay the learning rate linearly to zero over the run.
        gamma: discount.
        gae_lambda: GAE lambda.
        clip_eps: PPO ratio clipping (and value clipping).
        ent_coef: entropy bonus.
        vf_coef: value-loss weight.
        max_grad_norm: global gradient-norm clipping.
        width: embedding length ``h`` of every encoder and decoder.
        moments: GCAPCN statistical moments ``P``.
        hops: GCAPCN Laplacian powers ``K``.
        layers: GCAPCN capsule layers.
        normalized_laplacian: GCAPCN filters with ``D^-1/2 (D - Omega) D^-1/2`` instead of the
            paper's ``D - Omega`` (:func:`~swarmjax.policy.gcapcn.laplacian`).
        heads: attention heads of the decoders.
        logit_clip: tanh clipping ``C`` of the logits.
        pointer_init_scale: initial scale of the decoders' pointer weights relative to LeCun
            normal (small: the first policy is near uniform over the valid actions).
        talent_init_log_std: initial log-std of the talent Normals.
        fixed_range_m: flight range of the fixed design (``fixed`` mode): the Pareto point with
            this range (the paper: 5 km).
        encoder: node encoder, ``"gcapcn"`` (the paper) or ``"mlp"`` (ablation).
        path_classes: 3 (the paper) or 1 (ablation: shortest routes only).
        derived_features: give the building encoder the features the policy derives from the
            observation (distance to the acting platoon, team goals, reachability per class).
        bomb_routes: with ``derived_features``, also whether each suspect's aggressive route
            passes a bomb (:attr:`~swarmjax.env.types.Observation.bomb_route`; ``False``: the
            paper's Table I features only, ablation).
        fresh_victims: draw each training episode's victim afresh among its scenario's suspects
            (``False``: the bank's one victim per scenario, as in the paper; ablation). See
            :class:`~swarmjax.scenario.generator.BankGenerator`.
        greedy_prior: initial weight of the policy's learned logit bonus for the greedy
            commander's order (0: off, the paper's network; see ``docs/training.md``).
        kickstart_coef: initial weight of a cross-entropy loss towards the greedy commander's
            order ("kickstarting", Schmitt et al. 2018): the heuristic teaches the network early
            and is gone by ``kickstart_fraction`` of the run, so the trained policy is the
            network alone (0: off, the paper's loss).
        kickstart_fraction: share of the updates over which that weight falls linearly to 0.
        shared_encoders: actor and critic share the graph encoders (``False``: the critic has its
            own, twice the network's cost).
        train_scenarios: training bank size: the paper's 30, or more scenarios drawn from the same
            distribution (:func:`~swarmjax.scenario.banks.scenario_bank`).
    """

    mode: str = "codesign"
    total_steps: int = 3_000_000
    num_envs: int = 256
    num_steps: int = 64
    update_epochs: int = 4
    num_minibatches: int = 8
    lr: float = 1e-3
    talent_lr: float = 2e-2
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_eps: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    width: int = 128
    moments: int = 3
    hops: int = 2
    layers: int = 1
    normalized_laplacian: bool = False
    heads: int = 8
    logit_clip: float = 10.0
    pointer_init_scale: float = 1.0
    talent_init_log_std: float = math.log(0.3)
    fixed_range_m: float = 5_000.0
    encoder: str = "gcapcn"
    path_classes: int = 3
    derived_features: bool = True
    bomb_routes: bool = True
    fresh_victims: bool = True
    train_scenarios: int = 30
    greedy_prior: float = 0.0
    kickstart_coef: float = 0.0
    kickstart_fraction: float = 0.5
    shared_encoders: bool = True

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise SwarmjaxError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.encoder not in ENCODERS:
            raise SwarmjaxError(f"encoder must be one of {', '.join(ENCODERS)}, got {self.encoder!r}")
        if self.path_classes not in (1, NUM_PATH_CLASSES):
            raise SwarmjaxError(f"path_classes must be 1 or {NUM_PATH_CLASSES}, got {self.path_classes}")
        positive = ("num_envs", "num_steps", "update_epochs", "num_minibatches", "width", "moments", "layers", "heads")
        for name in positive:
            if getattr(self, name) < 1:
                raise SwarmjaxError(f"TrainConfig.{name} must be at least 1, got {getattr(self, name)}")
        if not 1 <= self.train_scenarios <= MAX_TRAIN_SCENARIOS:
            raise SwarmjaxError(
                f"TrainConfig.train_scenarios must be 1..{MAX_TRAIN_SCENARIOS}, got {self.train_scenarios}"
            )
        for name in ("greedy_prior", "pointer_init_scale", "kickstart_coef"):
            if getattr(self, name) < 0:
                raise SwarmjaxError(f"TrainConfig.{name} must be non-negative, got {getattr(self, name)}")
        if not 0 < self.kickstart_fraction <= 1:
            raise SwarmjaxError(f"TrainConfig.kickstart_fraction must be in (0, 1], got {self.kickstart_fraction}")
        if self.hops < 0:
            raise SwarmjaxError(f"TrainConfig.hops must be non-negative, got {self.hops}")
        if self.total_steps < self.batch_size:
            raise SwarmjaxError(
                f"total_steps ({self.total_steps}) is less than one update "
                f"(num_envs x num_steps = {self.batch_size}); raise --steps"
            )
        if self.batch_size % self.num_minibatches:
            raise SwarmjaxError(
                f"num_envs x num_steps ({self.batch_size}) is not divisible by num_minibatches ({self.num_minibatches})"
            )
        if self.width % self.heads:
            raise SwarmjaxError(f"width ({self.width}) must be divisible by heads ({self.heads})")
        rates_ok = self.lr > 0 and self.talent_lr > 0 and self.clip_eps > 0
        if not (rates_ok and 0 < self.gamma <= 1 and 0 <= self.gae_lambda <= 1):
            raise SwarmjaxError("need lr > 0, talent_lr > 0, 0 < gamma <= 1, 0 <= gae_lambda <= 1 and clip_eps > 0")

    @property
    def codesign(self) -> bool:
        return self.mode == "codesign"

    @property
    def batch_size(self) -> int:
        """Transitions per update and seed."""
        return self.num_envs * self.num_steps

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    @property
    def num_updates(self) -> int:
        return self.total_steps // self.batch_size

    def replace(self, **changes: Any) -> "TrainConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrainConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise SwarmjaxError(f"unknown training settings: {', '.join(sorted(unknown))}")
        return cls(**d)


#: The paper's setting (§5.B): 3M decisions at lr 1e-3, h = 128, 8 heads; the batch is ours
#: (the paper ran 10-20 SB3 environments; a jitted rollout wants hundreds).
PAPER = TrainConfig()

#: A few minutes on a 2-core CPU: a smaller network and run, sized so that the whole
#: ``swarmjax codesign --preset quick`` study (two trainings of 3 seeds) takes about 10 minutes
#: (8.6 min on a 2-core Xeon before the changes below; see the README for this release's time).
#: Three choices are ours, each measured over 6 seeds at this budget (``docs/training.md``): one
#: Laplacian power (the policy's graphs have 4-10 nodes; 6 % faster per update, and no worse), a
#: training bank of 1,000 scenarios of the same distribution instead of the paper's 30 (its
#: policies memorise less and test 5 points higher), and 8 minibatches of 512 instead of 4 of
#: 1,024 (twice the Adam steps at the same cost per update; 3 points higher). The bomb-on-route
#: feature that both presets read (``bomb_routes``) was measured here too: +4.1 points, 12 seeds.
QUICK = TrainConfig(
    total_steps=262_144,
    num_envs=128,
    num_steps=32,
    update_epochs=4,
    num_minibatches=8,
    width=32,
    moments=2,
    hops=1,
    heads=4,
    train_scenarios=1000,
)

PRESETS = {"quick": QUICK, "paper": PAPER}


def preset(name: str, **overrides: Any) -> TrainConfig:
    """A preset by name with some fields replaced, e.g. ``preset("quick", mode="fixed")``."""
    if name not in PRESETS:
        raise SwarmjaxError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name].replace(**overrides)


def parse_overrides(
    assignments: list[str] | tuple[str, ...], reserved: dict[str, str] | None = None, flag: str = "--set"
) -> tuple[tuple[str, Any], ...]:
    """``--set`` assignments as ``TrainConfig`` fields: ``["lr=5e-4", "anneal_lr=false"]`` ->
    ``(("lr", 0.0005), ("anneal_lr", False))``.

    Each value is read as its field's type, so ``"16"`` cannot land where an int belongs; whether
    the resulting config is valid is checked by ``TrainConfig`` itself. ``reserved`` maps fields
    that a command sets otherwise to a hint on how (``{"total_steps": "use --steps"}``): one setting
    has one spelling per command. ``flag`` is the option the errors name.
    """
    reserved = reserved or {}
    types = {f.name: type(f.default) for f in dataclasses.fields(TrainConfig)}
    parsed = []
    for text in assignments:
        name, sep, value = text.partition("=")
        if not sep or name not in types:
            raise SwarmjaxError(f"{flag} wants FIELD=VALUE with a TrainConfig field, got {text!r}")
        if name in reserved:
            raise SwarmjaxError(f"{flag} {name}: {reserved[name]}")
        kind = types[name]
        try:
            if kind is bool:
                if value.lower() not in ("true", "false"):
                    raise ValueError
                parsed.append((name, value.lower() == "true"))
            else:
                parsed.append((name, kind(value)))
        except ValueError:
            raise SwarmjaxError(f"{flag} {name} wants a {kind.__name__}, got {value!r}") from None
    return tuple(parsed)
