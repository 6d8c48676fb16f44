"""A to-scale top view of a quadcopter design (paper Fig. 8): arms, propeller disks, battery, payload.

Dimensions come straight from the design variables of :mod:`swarmjax.design.quadcopter`; the
battery's footprint follows from its energy at a typical LiPo energy density, so two designs can be
compared at a glance on the same axes.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

#: LiPo volumetric energy density, Wh/L (pouch packs: 350-450 Wh/L).
LIPO_WH_PER_L = 400.0
#: Pack thickness assumed to turn volume into a top-view footprint, m.
PACK_THICKNESS_M = 0.04
#: Nominal cell voltage, V.
CELL_VOLTAGE = 3.7
INCH_M = 0.0254


def draw_quadcopter(ax, design: Mapping[str, float], *, title: str = "", color: str = "tab:blue") -> None:
    """Draw ``design`` (a :func:`swarmjax.design.quadcopter.to_dict` mapping) in metres, top view."""
    from matplotlib.patches import Circle, Rectangle

    arm = float(design["arm_length_m"])
    width = float(design["arm_width_m"])
    prop_r = float(design["propeller_diameter_in"]) * INCH_M / 2
    energy_wh = float(design["battery_capacity_ah"]) * float(design["cells"]) * CELL_VOLTAGE
    footprint = energy_wh / LIPO_WH_PER_L / 1000.0 / PACK_THICKNESS_M
    pack_w = np.sqrt(footprint / 2.0)
    pack_l = 2.0 * pack_w
    for angle in np.deg2rad([45, 135, 225, 315]):
        tip = arm * np.array([np.cos(angle), np.sin(angle)])
        ax.plot([0, tip[0]], [0, tip[1]], color="0.25", lw=max(1.0, width * 250), solid_capstyle="butt", zorder=2)
        ax.add_patch(Circle(tip, prop_r, facecolor=color, alpha=0.18, edgecolor=color, lw=1.2, zorder=1))
        ax.add_patch(Circle(tip, 0.02, color="0.1", zorder=3))
    ax.add_patch(
        Rectangle((-pack_l / 2, -pack_w / 2), pack_l, pack_w, facecolor="#f2c14e", edgecolor="k", lw=0.8, zorder=4)
    )
    # The sensor pod hangs at the nose (+x), its size growing with its mass.
    payload_r = 0.02 + 0.025 * float(design["payload_kg"])
    ax.add_patch(
        Circle((pack_l / 2 + payload_r, 0), payload_r, facecolor="#7b2cbf", edgecolor="k", alpha=0.85, zorder=5)
    )
    extent = arm + prop_r + 0.05
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("m")
    label = (
        f"arm {arm * 100:.0f} cm x {width * 1000:.0f} mm, {float(design['motor_power_w']):.0f} W/motor\n"
        f"{float(design['battery_capacity_ah']):.1f} Ah {int(design['cells'])}S ({energy_wh:.0f} Wh), "
        f"{float(design['propeller_diameter_in']):.0f} in props, payload {float(design['payload_kg']):.2f} kg"
    )
    ax.set_title(f"{title}\n{label}" if title else label, fontsize=8)


def plot_quadcopters(designs: Mapping[str, Mapping[str, float]], *, ax=None):
    """Several designs side by side on a shared scale, on ``ax`` (one axis per design) if given, else
    on a new figure; returns the figure."""
    from swarmjax.figures import panels

    fig, axes = panels(ax, 1, len(designs), figsize=(4.2 * len(designs), 4.6), squeeze=False)
    colors = ("tab:green", "tab:orange", "tab:blue", "tab:red")
    limit = 0.0
    for ax, (name, design), color in zip(axes[0], designs.items(), colors):
        draw_quadcopter(ax, design, title=name, color=color)
        limit = max(limit, ax.get_xlim()[1])
    for ax in axes[0]:
        ax.set_xlim(-limit, limit)
        ax.set_ylim(-limit, limit)
    return fig
