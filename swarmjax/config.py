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
        sweep_speed: UAV flight speed along a facade while sweeping it, m/s (each UAV flies the
            perimeter in passes, one band of floors per pass).
        sweep_band: height of facade one pass covers at search-speed talent 0 and 1, m (the
            sensor's rows times the ground sample distance that shows a person; see
            ``docs/simulator.md``). Outdoor progress per UAV is ``sweep_speed * min(band /
            floor_height, floors)`` floor-metres per second.
        floor_height: metres per floor (the map importer's too).
        sweep_power_coef: sweep power over cruise power as a linear function of the talents
            ``(1, search, cruise m/s, range km)``, fitted on the designs of the shipped Pareto front
            (:func:`swarmjax.design.quadcopter.fit_sweep_power`): a second of sweeping spends
            ``cruise * ratio`` metres of range.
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
    sweep_speed: float = 2.0
    sweep_band: tuple[float, float] = (6.0, 25.6)
    floor_height: float = 3.0
    sweep_power_coef: tuple[float, float, float, float] = (0.36768, 0.085169, -0.010701, 0.0074194)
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
        positive = ("dt", "ugv_speed", "ugv_range", "sweep_speed", "floor_height", "v_in", "approach_effort")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SwarmjaxError(f"EnvConfig.{name} must be a positive number, got {value}")
        if not (0 < self.sweep_band[0] <= self.sweep_band[1] and math.isfinite(self.sweep_band[1])):
            raise SwarmjaxError(f"EnvConfig.sweep_band must be positive metres, low <= high, got {self.sweep_band}")
        if len(self.sweep_power_coef) != 4 or not all(math.isfinite(c) for c in self.sweep_power_coef):
            raise SwarmjaxError(f"EnvConfig.sweep_power_coef must be four finite numbers, got {self.sweep_power_coef}")
        for name in ("hit_prob", "engage_rate", "adversary_dps"):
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
