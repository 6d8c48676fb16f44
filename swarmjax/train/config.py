"""Training configuration: one typed, frozen dataclass and its presets.

A :class:`TrainConfig` is hashable and made of Python scalars, so it is static data of the
compiled training program: two runs with equal configs compile to the same code.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from swarmjax.errors import SwarmjaxError
from swarmjax.policy.actor_critic import NetworkConfig
from swarmjax.scenario.banks import MAX_TRAIN_SCENARIOS
from swarmjax.scenario.missions import DEFAULT_MISSION, get_mission

MODES = ("codesign", "fixed")

#: Most environment decisions per seed a run may ask for (the paper trains 3 million).
MAX_TOTAL_STEPS = 10**10


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """PPO hyper-parameters and the network they train.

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
        network: the actor-critic's architecture (:class:`~swarmjax.policy.NetworkConfig`). Its
            fields read and write as if they were this class's own: ``replace(width=64)``,
            ``--set width=64`` and the flat :meth:`to_dict` of a run's ``config.json``.
        fixed_range_m: flight range of the fixed design (``fixed`` mode): the Pareto point with
            this range (the paper: 5 km).
        fresh_victims: draw each training episode's victim afresh among its scenario's suspects
            (``False``: the bank's one victim per scenario, as in the paper; ablation). See
            :class:`~swarmjax.scenario.generator.BankGenerator`.
        kickstart_coef: initial weight of a cross-entropy loss towards the greedy commander's
            order ("kickstarting", Schmitt et al. 2018): the heuristic teaches the network early
            and is gone by ``kickstart_fraction`` of the run, so the trained policy is the
            network alone (0: off, the paper's loss).
        kickstart_fraction: share of the updates over which that weight falls linearly to 0.
        train_scenarios: training bank size: the paper's 30, or more scenarios drawn from the same
            distribution (:func:`~swarmjax.scenario.banks.scenario_bank`).
        mission: the named mission trained on (:mod:`swarmjax.scenario.missions`): its physics,
            its scenario distribution, its depot.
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
    network: NetworkConfig = NetworkConfig()
    fixed_range_m: float = 5_000.0
    fresh_victims: bool = True
    train_scenarios: int = 30
    kickstart_coef: float = 0.0
    kickstart_fraction: float = 0.5
    mission: str = DEFAULT_MISSION

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise SwarmjaxError(f"TrainConfig.{field.name} must be a finite number, got {value}")
        if self.mode not in MODES:
            raise SwarmjaxError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        for name in ("num_envs", "num_steps", "update_epochs", "num_minibatches"):
            if getattr(self, name) < 1:
                raise SwarmjaxError(f"TrainConfig.{name} must be at least 1, got {getattr(self, name)}")
        if not 1 <= self.train_scenarios <= MAX_TRAIN_SCENARIOS:
            raise SwarmjaxError(
                f"TrainConfig.train_scenarios must be 1..{MAX_TRAIN_SCENARIOS}, got {self.train_scenarios}"
            )
        get_mission(self.mission)  # an unknown name is refused here, before anything runs
        if self.kickstart_coef < 0:
            raise SwarmjaxError(f"TrainConfig.kickstart_coef must be non-negative, got {self.kickstart_coef}")
        if not 0 < self.kickstart_fraction <= 1:
            raise SwarmjaxError(f"TrainConfig.kickstart_fraction must be in (0, 1], got {self.kickstart_fraction}")
        if self.total_steps < self.batch_size:
            raise SwarmjaxError(
                f"total_steps ({self.total_steps}) is less than one update "
                f"(num_envs x num_steps = {self.batch_size}); raise --steps"
            )
        if self.total_steps > MAX_TOTAL_STEPS:
            raise SwarmjaxError(
                f"total_steps ({self.total_steps:,}) is more than a run may train: at most {MAX_TOTAL_STEPS:,} "
                "decisions per seed (the paper trains 3,000,000); lower --steps"
            )
        if self.num_updates >= 2**31:
            raise SwarmjaxError(
                f"{self.num_updates:,} updates do not fit the update counter (int32); raise num_envs or num_steps"
            )
        if self.batch_size % self.num_minibatches:
            raise SwarmjaxError(
                f"num_envs x num_steps ({self.batch_size}) is not divisible by num_minibatches ({self.num_minibatches})"
            )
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
        """A copy with some fields changed, the network's named flat: ``replace(lr=5e-4, width=64)``."""
        network = {name: changes.pop(name) for name in NETWORK_FIELDS & set(changes)}
        if network:
            changes["network"] = dataclasses.replace(changes.get("network", self.network), **network)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Every setting under its flat name (the network's fields beside PPO's), as ``--set`` spells it."""
        d = dataclasses.asdict(self)
        network = d.pop("network")
        return {**d, **network}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrainConfig":
        unknown = set(d) - set(setting_types())
        if unknown:
            raise SwarmjaxError(f"unknown training settings: {', '.join(sorted(unknown))}")
        network = {name: d[name] for name in NETWORK_FIELDS & set(d)}
        return cls(network=NetworkConfig(**network), **{k: v for k, v in d.items() if k not in network})


#: The network's fields, which a :class:`TrainConfig` reads and writes under their own names.
NETWORK_FIELDS = frozenset(f.name for f in dataclasses.fields(NetworkConfig))


def setting_types() -> dict[str, type]:
    """Each flat training setting's name and type (:meth:`TrainConfig.to_dict`'s keys)."""
    fields = [*dataclasses.fields(TrainConfig), *dataclasses.fields(NetworkConfig)]
    return {f.name: type(f.default) for f in fields if f.name != "network"}


#: The paper's setting (§5.B): 3M decisions at lr 1e-3, h = 128, 8 heads; the batch is ours
#: (the paper ran 10-20 SB3 environments; a jitted rollout wants hundreds).
PAPER = TrainConfig()

#: A few minutes on a 2-core CPU: a smaller network and run, sized so that the whole
#: ``swarmjax codesign --preset quick`` study (two trainings of 3 seeds) fits in minutes there
#: (``docs/results.md`` has its time). Three choices are ours, each measured over 6 seeds at this
#: budget (``docs/training.md``): one Laplacian power (the policy's graphs have 4-10 nodes; 6 %
#: faster per update, and no worse), a training bank of 1,000 scenarios of the same distribution
#: instead of the paper's 30 (its policies memorise less and test 5 points higher), and 8
#: minibatches of 512 instead of 4 of 1,024 (twice the Adam steps at the same cost per update; 3
#: points higher). The bomb-on-route feature that both presets read (``bomb_routes``): +4.1
#: points, 12 seeds.
QUICK = TrainConfig(
    total_steps=262_144,
    num_envs=128,
    num_steps=32,
    update_epochs=4,
    num_minibatches=8,
    network=NetworkConfig(width=32, moments=2, hops=1, heads=4),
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
    types = setting_types()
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
