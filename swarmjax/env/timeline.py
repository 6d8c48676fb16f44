"""The critical path of an episode: how its mission time splits between the platoons' activities,
whose work bound it, and why a failed mission failed (``docs/simulator.md``).

A successful mission's critical path is the *detector*'s timeline from 0 to the moment the victim's
building becomes known (``Search.detected``: a UAV saw the victim from outside, or a UGV reached
it inside), then the *rescuer*'s (the UGV platoon that reached the victim) from there to the rescue.
A failed mission's is the detector's up to detection, if any, then that of the UGV platoon that held
out longest: the one lost last, or, where UGVs are left, the busiest of those. Each part is split by
the platoon's status, so the split sums to the mission time: MOVING (UAV flight, UGV drive),
SEARCHING (UAV sweep, UGV indoor search or approach) and the rest, waiting (idle, parked).

:func:`record` is a few element-wise operations per tick on ``[P]`` arrays; :func:`episode_facts`
reads the record once, for the time step's extras.
"""

from __future__ import annotations

import jax.numpy as jnp

from swarmjax.config import EnvConfig
from swarmjax.env.types import (
    DEAD,
    LOST_TO_BOMB,
    LOST_TO_PATROL,
    LOST_TO_RANGE,
    MOVING,
    NO_FAILURE,
    NOT_LOST,
    SEARCHING,
    STUCK,
    TIME_LIMIT,
    Platoons,
    Search,
    State,
    Timeline,
)
from swarmjax.scenario.types import Scenario


def initial_timeline(config: EnvConfig) -> Timeline:
    """Nothing done yet, nobody lost, the victim not located."""
    nobody = jnp.zeros((config.n_platoons,), bool)
    return Timeline(
        busy_s=jnp.zeros((config.n_platoons, 2, 2), jnp.float32),
        detection_s=jnp.array(-1.0, jnp.float32),
        located_by=nobody,
        reached_by=nobody,
        lost_to=jnp.full((config.n_platoons,), NOT_LOST, jnp.int32),
        lost_s=jnp.full((config.n_platoons,), -1.0, jnp.float32),
    )


def record(
    config: EnvConfig,
    scenario: Scenario,
    timeline: Timeline,
    start: Platoons,
    end: Platoons,
    search_start: Search,
    search_end: Search,
    bombed: jnp.ndarray,
    time_end: jnp.ndarray,
    dt: jnp.ndarray,
) -> Timeline:
    """The record after a tick of ``dt`` seconds ending at ``time_end``, from the platoons and the
    search at its start and end and the UGV platoons a bomb destroyed during it (``bool[P]``)."""
    uav = jnp.arange(config.n_platoons) < config.n_uav
    activity = jnp.stack([start.status == MOVING, start.status == SEARCHING], axis=-1)  # [P, 2]
    phase = jnp.stack([~search_start.detected, search_start.detected])  # [2]
    busy_s = timeline.busy_s + jnp.where(phase[None, :, None] & activity[:, None, :], dt, 0.0)

    # Only platoons searching the goal move its progress, so they are the ones that found the victim:
    # UGVs if they reached it (which is the rescue too), else UAVs that saw it.
    at_goal = (start.status == SEARCHING) & (start.goal == scenario.goal)
    located = search_end.detected & ~search_start.detected
    rescued = search_end.rescued & ~search_start.rescued

    lost = (start.status != DEAD) & (end.status == DEAD)
    shot = (end.robots <= 0) | (end.health <= 0.0)
    cause = jnp.where(bombed, LOST_TO_BOMB, jnp.where(shot, LOST_TO_PATROL, LOST_TO_RANGE))
    return Timeline(
        busy_s=busy_s,
        detection_s=jnp.where(located, time_end, timeline.detection_s),
        located_by=jnp.where(located, at_goal & (uav != search_end.rescued), timeline.located_by),
        reached_by=jnp.where(rescued, at_goal & ~uav, timeline.reached_by),
        lost_to=jnp.where(lost, cause, timeline.lost_to),
        lost_s=jnp.where(lost, time_end, timeline.lost_s),
    )


def _lowest(mask: jnp.ndarray) -> jnp.ndarray:
    """``i32[]`` the lowest slot where ``mask`` holds, -1 where it holds nowhere."""
    return jnp.where(jnp.any(mask), jnp.argmax(mask), -1).astype(jnp.int32)


def _largest(values: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """``i32[]`` the slot of the largest of the non-negative ``values`` where ``mask`` holds (the
    lowest slot of a tie), -1 where it holds nowhere."""
    return _lowest(mask & (values == jnp.max(jnp.where(mask, values, -1.0))))


def episode_facts(config: EnvConfig, state: State) -> dict[str, jnp.ndarray]:
    """The critical path of ``state``'s episode so far (its final one once ``state.done``).

    Returns:
        ``split_s`` ``f32[5]`` seconds in the order of :data:`~swarmjax.env.types.SPLIT_NAMES`
        (non-negative, summing to ``state.time``); ``detection_s`` ``f32[]`` (-1: never located);
        ``detector`` and ``finisher`` ``i32[]``, the slots whose timelines make the path (the
        detector's up to detection, the finisher's after; -1 for none); ``critical_platoon``
        ``i32[]``, of the two the one with the longer part; ``failure_cause`` ``i32[]`` (one of
        :data:`~swarmjax.env.types.FAILURE_CAUSES`, ``NO_FAILURE`` while the episode runs or when
        it ended in a rescue); ``lost_to`` ``i32[P]``.
    """
    tl, p, rescued = state.timeline, state.platoons, state.search.rescued
    uav = jnp.arange(config.n_platoons) < config.n_uav
    detector = _lowest(tl.located_by)
    ugv_left = ~uav & (p.status != DEAD)
    last_lost = _largest(tl.lost_s, ~uav & (tl.lost_to != NOT_LOST))
    busiest_left = _largest(jnp.sum(tl.busy_s, axis=(1, 2)), ugv_left)
    finisher = jnp.where(rescued, _lowest(tl.reached_by), jnp.where(jnp.any(ugv_left), busiest_left, last_lost))

    detected = detector >= 0
    before = jnp.where(detected, tl.busy_s[jnp.maximum(detector, 0), 0], 0.0)  # [2] moving, searching
    closing = tl.busy_s[jnp.maximum(finisher, 0)]  # [2, 2]
    after = jnp.where(finisher >= 0, closing[1] + jnp.where(detected, 0.0, closing[0]), 0.0)
    by_uav = detected & (detector < config.n_uav)
    busy_path = jnp.stack(
        [
            jnp.where(by_uav, before[0], 0.0),
            jnp.where(by_uav, before[1], 0.0),
            after[0] + jnp.where(by_uav, 0.0, before[0]),
            after[1] + jnp.where(by_uav, 0.0, before[1]),
        ]
    )
    # The parts' seconds were summed tick by tick apart from the mission time: rounding alone can
    # put them a hair above it.
    waiting = jnp.maximum(state.time - jnp.sum(busy_path), 0.0)
    first_longer = detected & (tl.detection_s >= state.time - tl.detection_s)

    # A mission with no UGV platoon at all (never lost one) is over from the start: nothing can reach the victim.
    lost_last = jnp.where(last_lost >= 0, tl.lost_to[jnp.maximum(last_lost, 0)], STUCK)
    cause = jnp.where(
        ~jnp.any(ugv_left), lost_last, jnp.where(state.time >= state.scenario.t_max, TIME_LIMIT, STUCK)
    )
    return {
        "split_s": jnp.concatenate([busy_path, waiting[None]]),
        "detection_s": tl.detection_s,
        "detector": detector,
        "finisher": finisher,
        "critical_platoon": jnp.where(first_longer, detector, finisher),
        "failure_cause": jnp.where(state.done & ~rescued, cause, NO_FAILURE).astype(jnp.int32),
        "lost_to": tl.lost_to,
    }
