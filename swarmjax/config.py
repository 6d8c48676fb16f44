"""Static configuration of the SWARM-CAE simulator.

:class:`EnvConfig` is a frozen, hashable dataclass of Python scalars: it fixes array shapes (slot
counts) and physical constants, so it is part of the compiled program (``jit`` static data), while
everything that varies per episode (scenario, talents) is traced. Changing a config value retraces;
changing a scenario or a talent does not.

Units: metres, seconds, metres per second. Search effort is measured in "floor-metres" of
perimeter (outdoor) and "floor-square-metres" of footprint (indoor).
"""

from __future__ import annotations

import dataclasses
import math

from swarmjax.errors import SwarmjaxError


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Slot counts, physics and bounds of the mission simulator.

    Attributes:
        n_uav: ``U``, UAV platoon slots.
        n_ugv: ``G``, UGV platoon slots.
        n_bld: ``B``, suspect-building slots (the action space is ``3 * B``).
        n_adv: ``A``, adversary slots.
        patrol_len: ``K``, waypoint slots of a dynamic adversary's patrol cycle.
        robots_min, robots_max: robots per active platoon (inclusive range the sampler draws from).
        dt: the longest simulation tick in seconds. Ticks end early at every event (a platoon
            reaching a node, a search threshold, range running out, a patrol waypoint), so ``dt``
            only bounds how stale positions are inside adversary-exposure and smoke checks.
        max_ticks: bound of the tick loop inside one decision step (a safety net; the invariant
            tests check it is never reached).
        ugv_speed: UGV platoon speed in m/s (fixed; the UAV cruise speed is a talent).
        ugv_range: UGV platoon range in metres driven.
        hover_burn: UAV range spent per second while hovering for an outdoor search (m/s).
        v_psi_min, v_psi_max: outdoor sweep speed per UAV (floor-metres of perimeter per second)
            at search-speed talent 0 and 1.
        v_in: indoor sweep rate per UGV (floor-square-metres per second).
        approach_effort: robot-seconds a UGV platoon needs to reach a victim that the UAVs
            have already located (replaces the indoor sweep).
        smoke_slowdown: UAV speed multiplier inside smoke.
        hit_prob: per-second probability that a dynamic adversary in range destroys one robot
            of a platoon it can see.
        engage_rate: health per robot-second a UGV platoon in range takes off a dynamic adversary.
        adversary_dps: health per second a dynamic adversary takes off an engaging UGV platoon.
        talent_low, talent_high: talent bounds (search, cruise m/s, range m), used to normalise
            the talents in the observation and for :meth:`SwarmEnv.default_params`.
    """

    n_uav: int = 4
    n_ugv: int = 4
    n_bld: int = 10
    n_adv: int = 6
    patrol_len: int = 3
    robots_min: int = 2
    robots_max: int = 6
    dt: float = 10.0
    max_ticks: int = 512
    ugv_speed: float = 7.0
    ugv_range: float = 30_000.0
    hover_burn: float = 5.0
    v_psi_min: float = 0.5
    v_psi_max: float = 4.0
    v_in: float = 25.0
    approach_effort: float = 60.0
    smoke_slowdown: float = 0.5
    hit_prob: float = 0.02
    engage_rate: float = 0.01
    adversary_dps: float = 0.01
    talent_low: tuple[float, float, float] = (0.0, 15.0, 2_000.0)
    talent_high: tuple[float, float, float] = (1.0, 30.0, 14_000.0)

    def __post_init__(self):
        for name in ("n_uav", "n_ugv", "n_bld", "n_adv", "patrol_len", "robots_min", "max_ticks"):
            if getattr(self, name) < 1:
                hint = " (the UGVs are the only platoons that can rescue)" if name == "n_ugv" else ""
                raise SwarmjaxError(f"EnvConfig.{name} must be at least 1, got {getattr(self, name)}{hint}")
        if self.robots_max < self.robots_min:
            raise SwarmjaxError(
                f"EnvConfig.robots_max ({self.robots_max}) is smaller than robots_min ({self.robots_min})"
            )
        positive = ("dt", "ugv_speed", "ugv_range", "v_psi_min", "v_psi_max", "v_in", "approach_effort")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SwarmjaxError(f"EnvConfig.{name} must be a positive number, got {value}")
        for name in ("hover_burn", "hit_prob", "engage_rate", "adversary_dps"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise SwarmjaxError(f"EnvConfig.{name} must be non-negative, got {getattr(self, name)}")
        if not (0 < self.smoke_slowdown <= 1):
            raise SwarmjaxError(f"EnvConfig.smoke_slowdown must be in (0, 1], got {self.smoke_slowdown}")
        if self.hit_prob >= 1:
            raise SwarmjaxError(f"EnvConfig.hit_prob is a per-second probability below 1, got {self.hit_prob}")
        if any(hi <= lo for lo, hi in zip(self.talent_low, self.talent_high)):
            raise SwarmjaxError("EnvConfig.talent_high must exceed talent_low for every talent")

    @property
    def n_platoons(self) -> int:
        """``P = U + G``: platoon slots, UAVs first."""
        return self.n_uav + self.n_ugv

    @property
    def num_actions(self) -> int:
        return 3 * self.n_bld
