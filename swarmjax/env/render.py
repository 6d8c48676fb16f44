"""Mission replays: the map, each platoon's route, adversaries, suspects and the goal.

An evaluation records the orders of the episodes it is asked to (:func:`record_orders`, on the
way, so a replay plays no episode of its own: :func:`swarmjax.study.evaluate.evaluate_entrants`),
:func:`trajectory` turns them into each platoon's routes, :func:`plot_replay` draws the finished
episode as a matplotlib figure and :func:`animate` writes it decision by decision as a GIF (or MP4).
"""

from __future__ import annotations

import dataclasses
import os

import jax.numpy as jnp
import numpy as np

from swarmjax.env.types import DEAD
from swarmjax.io import atomic_path
from swarmjax.maps.citymap import CityMap
from swarmjax.scenario.routes import PATH_CLASSES
from swarmjax.scenario.types import ADV_BOMB, ADV_DYNAMIC, ADV_SMOKE


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """One played episode, as host arrays.

    Attributes:
        routes: per platoon slot, a list of ``(path_class, [node, ...])`` legs in order.
        dead: ``bool[P]`` platoons that ended non-functional.
        n_uav: UAV slots (the first ones).
        scenario: the scenario's arrays (numpy), routes included.
        success, time_s, reward, survival: the outcome.
        decisions: decisions taken.
        order: the platoon each decision ordered, in time order (to replay the routes step by step).
    """

    routes: list
    dead: np.ndarray
    n_uav: int
    scenario: dict
    success: bool
    time_s: float
    reward: float
    survival: float
    decisions: int
    order: tuple[int, ...]


def _leg(route_next: np.ndarray, cls: int, start: int, slot: int, stop: int | None) -> list[int]:
    nodes = [start]
    while len(nodes) <= route_next.shape[1]:
        nxt = int(route_next[cls, nodes[-1], slot])
        if nxt < 0 or nxt == nodes[-1] or nodes[-1] == stop:
            break
        nodes.append(nxt)
    return nodes


#: Orders a recorded episode keeps (episodes end on mission time; the test banks' take 10-60).
MAX_ORDERS = 512


def record_orders(before, after, orders: jnp.ndarray) -> jnp.ndarray:
    """Append the order one decision executed to ``orders`` (``i32[MAX_ORDERS, 4]``: platoon,
    path class, start node, goal slot), given the episode's states before and after the step;
    nothing is written once the episode has ended. Jittable and ``vmap``-able over episodes."""
    who = before.acting
    order = jnp.stack([who, after.platoons.path[who], before.platoons.node[who], after.platoons.goal[who]])
    row = jnp.where(before.done, MAX_ORDERS, before.steps)  # out of range: dropped
    return orders.at[row].set(order.astype(jnp.int32), mode="drop")


def trajectory(env, scenario, orders: np.ndarray, final) -> Trajectory:
    """The :class:`Trajectory` of an episode of ``scenario`` from its recorded ``orders``
    (:func:`record_orders`) and its ``final`` state (host or device arrays)."""
    route_next = np.asarray(scenario.route_next)
    status = np.asarray(final.platoons.status)
    final_node = np.asarray(final.platoons.node)
    taken = [tuple(int(v) for v in row) for row in np.asarray(orders)[: min(int(final.steps), MAX_ORDERS)]]
    routes: list[list] = [[] for _ in range(status.shape[0])]
    last_order = {who: i for i, (who, *_rest) in enumerate(taken)}
    for i, (who, cls, node, slot) in enumerate(taken):
        stop = int(final_node[who]) if (last_order[who] == i and status[who] == DEAD) else None
        routes[who].append((cls, _leg(route_next, cls, node, slot, stop)))
    return Trajectory(
        routes=routes,
        dead=status == DEAD,
        n_uav=env.config.n_uav,
        scenario={f.name: np.asarray(getattr(scenario, f.name)) for f in dataclasses.fields(scenario)},
        success=bool(final.search.rescued),
        time_s=float(final.time),
        reward=float(env.final_reward(final)),
        survival=float(env.survival(final)),
        decisions=int(final.steps),
        order=tuple(who for who, *_rest in taken),
    )


def plot_replay(city: CityMap, trajectory: Trajectory, title: str = "", *, ax=None):
    """Draw ``trajectory`` on ``city``: routes by path class, adversaries, suspects, the goal and the
    outcome. Draws on ``ax`` if given, else on a new figure; returns the figure."""
    from swarmjax.figures import panels

    fig, ax = panels(ax, figsize=(9, 8), dpi=110)
    _draw_replay(ax, city, trajectory, title, len(trajectory.order))
    return fig


def animate(
    path: str | os.PathLike, city: CityMap, trajectory: Trajectory, title: str = "", *, fps: float = 2.0
) -> str:
    """Write the episode as an animation, one frame per decision (its routes so far) and a last
    frame held on the outcome: a GIF (Pillow), or an MP4 when ``path`` ends in ``.mp4`` and ffmpeg
    is installed. Written atomically; returns the file name.

    Raises:
        SwarmjaxError: an MP4 without ffmpeg, or another suffix.
    """
    from matplotlib import animation

    from swarmjax.errors import SwarmjaxError
    from swarmjax.figures import new_figure

    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    elif suffix == ".mp4" and animation.FFMpegWriter.isAvailable():
        writer = animation.FFMpegWriter(fps=fps)
    elif suffix == ".mp4":
        raise SwarmjaxError(f"writing {os.fspath(path)!r} needs ffmpeg on the PATH; write a .gif instead")
    else:
        raise SwarmjaxError(f"an animation is a .gif or an .mp4, not {os.fspath(path)!r}")
    fig = new_figure((9, 8), dpi=80)
    ax = fig.add_subplot()
    # One frame per decision, then the final picture twice as long (a GIF viewer loops it).
    frames = [*range(len(trajectory.order) + 1), len(trajectory.order)]
    with atomic_path(path, suffix=suffix) as tmp, writer.saving(fig, str(tmp), dpi=80):
        for upto in frames:
            ax.clear()
            _draw_replay(ax, city, trajectory, title, upto)
            writer.grab_frame()
    return os.path.basename(os.fspath(path))


def _draw_replay(ax, city: CityMap, trajectory: Trajectory, title: str, upto: int) -> None:
    """The replay after its first ``upto`` recorded decisions (all of them: the finished episode)."""
    from matplotlib import colormaps
    from matplotlib.patches import Circle

    xy = np.asarray(city.node_xy)
    edges = np.argwhere(np.isfinite(np.asarray(city.edge_len)) & ~np.eye(city.n_max, dtype=bool))
    sc = trajectory.scenario
    ax.plot(*np.stack([xy[edges[:, 0]], xy[edges[:, 1]]], axis=1).transpose(2, 1, 0), color="0.82", lw=1.2, zorder=1)
    bmask = np.asarray(city.bld_mask)
    ax.scatter(*np.asarray(city.bld_xy)[bmask].T, s=14, marker="s", color="0.65", zorder=2, label="buildings")

    styles = {ADV_SMOKE: ("smoke", "0.45"), ADV_BOMB: ("bomb", "crimson"), ADV_DYNAMIC: ("dynamic", "darkorange")}
    seen = set()
    for j, kind in enumerate(sc["adv_type"]):
        if int(kind) not in styles:
            continue
        name, color = styles[int(kind)]
        for k, wp in enumerate(sc["patrol"][j]):
            if k and int(kind) != ADV_DYNAMIC:
                break
            label = name if name not in seen else None
            seen.add(name)
            ax.add_patch(Circle(wp, float(sc["adv_radius"][j]), color=color, alpha=0.18, zorder=2, label=label))
        if int(kind) == ADV_DYNAMIC:
            ax.plot(*sc["patrol"][j].T, color=color, lw=1.5, ls="--", zorder=3)
        ax.scatter(*sc["patrol"][j][0], color=color, marker="X", s=60, zorder=5)

    sus = np.asarray(city.bld_xy)[sc["bld"][sc["bld_mask"]]]
    ax.scatter(*sus.T, s=90, facecolors="none", edgecolors="royalblue", lw=2, zorder=4, label="suspects")
    goal = np.asarray(city.bld_xy)[sc["bld"][sc["goal"]]]
    ax.scatter(*goal, s=260, marker="*", color="gold", edgecolors="k", zorder=6, label="victim (goal)")
    depot = xy[int(sc["depot"])]
    ax.scatter(*depot, s=120, marker="P", color="k", zorder=6, label="depot")

    cmap_uav, cmap_ugv = colormaps["Blues"], colormaps["Greens"]
    u = trajectory.n_uav
    finished = upto >= len(trajectory.order)
    legs_so_far = np.bincount(np.asarray(trajectory.order[:upto], int), minlength=len(trajectory.routes))
    for p, legs in enumerate(trajectory.routes):
        legs = legs[: legs_so_far[p]]
        if not legs:
            continue
        is_uav = p < u
        color = (cmap_uav if is_uav else cmap_ugv)(0.55 + 0.4 * ((p if is_uav else p - u) / max(u, 1)))
        offset = (p - len(trajectory.routes) / 2) * 2.5  # keep overlapping routes apart
        for i, (cls, nodes) in enumerate(legs):
            pts = xy[nodes] + offset
            ls = {0: "-", 1: "-.", 2: ":"}[cls]
            label = f"{'UAV' if is_uav else 'UGV'} {p if is_uav else p - u}" if i == 0 else None
            ax.plot(*pts.T, color=color, lw=2.4, ls=ls, zorder=4, label=label)
        if finished and trajectory.dead[p]:
            ax.scatter(*(xy[legs[-1][1][-1]] + offset), marker="x", color="k", s=80, zorder=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    outcome = "rescued" if trajectory.success else "failed"
    if finished:
        status = (
            f"{outcome} at {trajectory.time_s:.0f} s, reward {trajectory.reward:.2f}, survival "
            f"{trajectory.survival:.0%}, {trajectory.decisions} decisions"
        )
    else:
        status = f"decision {upto} of {trajectory.decisions}"
    styles = ", ".join(f"{s} {n}" for s, n in zip(("solid", "dash-dot", "dotted"), PATH_CLASSES))
    sub = f"{status}\nline style = path class ({styles}); x = lost platoon"
    ax.set_title(f"{title}\n{sub}" if title else sub, fontsize=9)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.85, ncol=2)
