"""Figures of a plan: the paper's Fig. 1-3 (one plan) and Fig. 5, 8, 9 (families of plans).

Everything here draws with matplotlib's Agg backend into a file and returns its path. Panels
in the XY plane that show a safety circle are drawn at equal scale on both axes (a circle is
a circle; ``ax.get_aspect() == 1``), which makes them flat strips: a lane change is tens of
metres long and one lane wide.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from sumo_lc.planning import bezier
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.lane_change import lane_change_time
from sumo_lc.planning.path import Situation, lane_change_points
from sumo_lc.planning.planner import Plan, plan_manoeuvre

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
TITLE_Y = 1.0
"""A 2-D panel's title sits on its top edge, placed so explicitly (matplotlib would measure
the panel's tick labels on every draw to find that nothing is above it)."""
PNG_DPI = 110
"""Resolution of the figures' PNGs."""
PNG_COMPRESSION = {"compress_level": 1}
"""PIL's PNG options: zlib level 1 (a tenth larger than the default level 6, in two thirds of
its time)."""


def _curve_xyz(plan: Plan, n: int = 200) -> list[np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    return [curve(t) for curve in plan.curves]


def _draw_leader(ax: plt.Axes, plan: Plan, length_m: float, width_m: float) -> None:
    s = plan.situation
    rear = s.gap_m + s.cg_to_front_m
    ax.add_patch(Rectangle((rear, -width_m / 2), length_m, width_m, color="0.6", alpha=0.7,
                           label="leader at the trigger"))


def _draw_lanes(ax: plt.Axes, lane_width_m: float, x_min: float, x_max: float) -> None:
    for y in (-lane_width_m / 2, lane_width_m / 2, 1.5 * lane_width_m):
        ax.axhline(y, color="0.3", lw=0.8, ls="-" if y != lane_width_m / 2 else "--", zorder=0)
    ax.set_xlim(x_min, x_max)


def _draw_circle(ax: plt.Axes, plan: Plan, colour: str = "tab:red", label: str | None = None,
                 **kwargs: object) -> None:
    c = plan.circle
    ax.add_patch(Circle((c.centre_x_m, c.centre_y_m), c.radius_m, fill=False, color=colour,
                        lw=1.5, label=label, **kwargs))
    ax.plot(c.centre_x_m, c.centre_y_m, "+", color=colour, ms=5)


def _draw_path(ax: plt.Axes, plan: Plan, xyz: list[np.ndarray], annotate: bool) -> None:
    for k, (pts, curve) in enumerate(zip(xyz, plan.curves, strict=True)):
        cp = curve.control_points
        ax.plot(pts[:, 0], pts[:, 1], color=_COLOURS[k], lw=2,
                label=("collision avoidance P1", "lane change P2")[k])
        ax.plot(cp[:, 0], cp[:, 1], "o--", color=_COLOURS[k], lw=0.8, ms=4)
        if not annotate:
            continue
        for i, (x, y) in enumerate(cp[:, :2]):
            if k == 1 and i == 0:
                continue  # the joint P20 = P13 is labelled once
            name = "P13 = P20" if (k, i) == (0, 3) else f"P{k + 1}{i}"
            ax.annotate(name, (x, y), textcoords="offset points", xytext=(3, 5), fontsize=7)


def _save(fig: plt.Figure, path: Path | str) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=PNG_DPI, pil_kwargs=PNG_COMPRESSION)
    plt.close(fig)
    return path


def plot_plan(plan: Plan, path: Path | str, *, leader_length_m: float = 4.6,
              leader_width_m: float = 1.8, title: str = "") -> Path:
    """Write :func:`plan_figure` to ``path``; returns it."""
    return _save(plan_figure(plan, leader_length_m=leader_length_m,
                             leader_width_m=leader_width_m, title=title), path)


def plan_figure(plan: Plan, *, leader_length_m: float = 4.6, leader_width_m: float = 1.8,
                title: str = "") -> plt.Figure:
    """Fig. 1-3 analogues: the 3-D curve, the speed over X, the XY path with leader, safety
    circle and control polygons (equal scale), and a close-up of the tangent to the circle."""
    xyz = _curve_xyz(plan)
    s = plan.situation
    w = s.lane_width_m
    # fixed margins: a constrained layout measures every tick label twice (~40 % of the time)
    fig = plt.figure(figsize=(13, 11))
    grid = fig.add_gridspec(3, 2, height_ratios=(3.4, 1.5, 2.6), left=0.06, right=0.83,
                            bottom=0.05, top=0.92, hspace=0.3, wspace=0.15)
    ax3 = fig.add_subplot(grid[0, 0], projection="3d")
    for k, (pts, curve) in enumerate(zip(xyz, plan.curves, strict=True)):
        cp = curve.control_points
        ax3.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=_COLOURS[k], lw=2, label=f"P{k + 1}")
        ax3.plot(cp[:, 0], cp[:, 1], cp[:, 2], "o--", color=_COLOURS[k], lw=0.8, ms=4)
    ax3.set_xlabel("X [m]")
    ax3.set_ylabel("Y [m]")
    ax3.set_zlabel("Z = speed [m/s]", labelpad=8)
    ax3.set_box_aspect(None, zoom=0.85)  # room for the z label inside the panel
    ax3.set_title("Fig. 1: cubic 3-D Bezier curve")  # matplotlib places a 3-D title
    ax3.legend(loc="upper left")

    axz = fig.add_subplot(grid[0, 1])
    for k, pts in enumerate(xyz):
        axz.plot(pts[:, 0], pts[:, 2], color=_COLOURS[k], lw=2, label=f"Z{k + 1}")
    axz.set_xlabel("X [m]")
    axz.set_ylabel("speed [m/s]")
    axz.set_title("Fig. 3: speed in the XZ plane", y=TITLE_Y)
    axz.grid(alpha=0.3)
    axz.legend()

    ax = fig.add_subplot(grid[1, :])
    x_max = float(plan.lane_change.control_points[3, 0]) + 5.0
    _draw_lanes(ax, w, -3.0, x_max)
    _draw_leader(ax, plan, leader_length_m, leader_width_m)
    c = plan.circle
    _draw_circle(ax, plan, label=f"safety circle (r = {c.radius_m:.2f} m)")
    _draw_path(ax, plan, xyz, annotate=True)
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title("Fig. 2: path in the XY plane (equal scale)", y=TITLE_Y)
    ax.set_ylim(-w / 2 - 0.5, 1.5 * w + 0.5)
    ax.set_aspect("equal", adjustable="box")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)

    zoom = fig.add_subplot(grid[2, :])
    p1 = plan.collision_avoidance.control_points
    x_lo = c.centre_x_m - 12.0
    x_hi = s.gap_m + s.cg_to_front_m + leader_length_m + 3.0
    _draw_lanes(zoom, w, x_lo, x_hi)
    _draw_leader(zoom, plan, leader_length_m, leader_width_m)
    _draw_circle(zoom, plan)
    _draw_path(zoom, plan, xyz, annotate=True)
    zoom.annotate("P1 ends on the tangent to the circle (P13)", (p1[3, 0], p1[3, 1]),
                  xytext=(-150, 25), textcoords="offset points", fontsize=8,
                  arrowprops={"arrowstyle": "->", "lw": 0.6})
    zoom.set_xlim(x_lo, x_hi)
    zoom.set_ylim(-w / 2 - 0.2, w + 0.3)
    zoom.set_aspect("equal", adjustable="box")
    zoom.set_xlabel("X [m]")
    zoom.set_ylabel("Y [m]")
    zoom.set_title("Fig. 2, close-up at the safety circle (equal scale)", y=TITLE_Y)
    for a in (ax, zoom):
        a.grid(alpha=0.3)
    summary = (f"T = {plan.lane_change_time_s:.2f} s (P2), manoeuvre {plan.manoeuvre_time_s:.2f} s,"
               f" max |a_y| = {plan.max_lateral_accel_mps2:.2f} m/s^2, "
               f"max |a_x| = {plan.max_longitudinal_accel_mps2:.2f} m/s^2")
    fig.suptitle(f"{title}\n{summary}" if title else summary, fontsize=10)
    return fig


def lane_change_violation(situation: Situation, config: PlannerConfig, plan: Plan,
                          x23_m: float) -> str:
    """What a lane-change curve ending at ``x23_m`` violates of Eq. 23, given P1 and the time
    placement (lam) of ``plan`` ("" when nothing): curvature, lateral acceleration (at the
    speed S / T), the bounds of T and S."""
    p1 = plan.collision_avoidance.control_points[:, :2]
    pts = lane_change_points(p1, situation.lane_width_m, x23_m)
    k_max = float(np.abs(bezier.curvature(pts, np.linspace(0.0, 1.0, 401))).max())
    length = float(bezier.arc_length(pts))
    genes = np.array([[x23_m, plan.lane_change_choice.lam]])
    time_s = float(lane_change_time(genes, p1, situation)[0])
    ay = k_max * (length / time_s) ** 2
    checks = (
        (k_max > config.curvature_max, f"|K2| = {k_max:.3g} 1/m > Km = {config.curvature_max:g}"),
        (ay > config.lateral_accel_limit_mps2,
         f"|a_y| = {ay:.2g} m/s^2 > {config.lateral_accel_limit_mps2:.2g}"),
        (not config.time_min <= time_s <= config.time_max, f"T = {time_s:.2f} s out of range"),
        (not config.length_min <= length <= config.length_max, f"S = {length:.1f} m out of range"),
    )
    return "; ".join(text for failed, text in checks if failed)


def plot_family(situation: Situation, config: PlannerConfig, path: Path | str,
                gaps_m: Sequence[float] = (25.0, 30.0, 35.0),
                x23_offsets_m: Sequence[float] = (-15.0, 0.0, 15.0, 30.0),
                speed_weights: Sequence[float] = (0.5, 3.0, 10.0)) -> Path:
    """Write :func:`family_figure` to ``path``; returns it."""
    return _save(family_figure(situation, config, gaps_m, x23_offsets_m, speed_weights), path)


def family_figure(situation: Situation, config: PlannerConfig,
                  gaps_m: Sequence[float] = (25.0, 30.0, 35.0),
                  x23_offsets_m: Sequence[float] = (-15.0, 0.0, 15.0, 30.0),
                  speed_weights: Sequence[float] = (0.5, 3.0, 10.0)) -> plt.Figure:
    """Fig. 5 (P1 for several D, with their safety circles, equal scale), Fig. 8 (P2 for
    several x23; members that violate Eq. 23 dashed, marked and named) and Fig. 9 (speed
    curves for several lateral-acceleration weights w22 = w32) around one situation."""
    fig = plt.figure(figsize=(11, 10.5), layout="constrained")
    grid = fig.add_gridspec(3, 1, height_ratios=(1.3, 2.2, 2.2))
    axes = [fig.add_subplot(grid[i]) for i in range(3)]
    t = np.linspace(0.0, 1.0, 200)
    w = situation.lane_width_m

    ax = axes[0]
    x_end = 0.0
    radii = []
    for k, gap in enumerate(gaps_m):
        plan = plan_manoeuvre(dataclasses.replace(situation, gap_m=gap), config)
        pts = plan.collision_avoidance(t)
        ax.plot(pts[:, 0], pts[:, 1], color=_COLOURS[k % 5], lw=2, label=f"D = {gap:g} m")
        _draw_circle(ax, plan, colour=_COLOURS[k % 5], ls="--")
        radii.append(plan.circle.radius_m)
        x_end = max(x_end, plan.circle.centre_x_m + plan.circle.radius_m)
    _draw_lanes(ax, w, -1.0, x_end + 2.0)
    radius = f"r = {radii[0]:.2f} m" if np.ptp(radii) < 1e-9 else "r per D"
    ax.legend(handles=[*ax.get_legend_handles_labels()[0],
                       Line2D([], [], color="0.3", ls="--", lw=1.5, marker="o", ms=9, mfc="none",
                              label=f"safety circle of each D\n({radius}), + its centre")],
              loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    ax.set_ylim(-w / 2 - 0.3, w / 2 + 0.6)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title("Fig. 5: collision-avoidance path P1 for several initial gaps D (equal scale)")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.grid(alpha=0.3)

    ax = axes[1]
    base = plan_manoeuvre(situation, config)
    p1 = base.collision_avoidance.control_points[:, :2]
    ax.plot(*base.collision_avoidance(t)[:, :2].T, color="0.4", lw=2, label="P1")
    x21 = float(base.lane_change.control_points[1, 0])
    for k, offset in enumerate(x23_offsets_m):
        x23 = max(base.lane_change_choice.x23_m + offset, x21 + 1.0)
        xy = bezier.evaluate(lane_change_points(p1, w, x23), t)
        violation = lane_change_violation(situation, config, base, x23)
        tag = " (GA's choice)" if offset == 0 else ""
        colour = _COLOURS[k % 5]
        if violation:
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=2, ls="--",
                    label=f"x23 = {x23:.1f} m: infeasible ({violation})")
            ax.plot(xy[-1, 0], xy[-1, 1], "X", color=colour, ms=10, mec="k", mew=0.6)
        else:
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=2, label=f"x23 = {x23:.1f} m{tag}")
    ax.set_title("Fig. 8: lane-change path P2 for several end points x23 (X: violates Eq. 23)")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)

    ax = axes[2]
    for k, weight in enumerate(speed_weights):
        cfg = dataclasses.replace(config, velocity_mode="variable", w22=weight, w32=weight)
        plan = plan_manoeuvre(situation, cfg)
        for j, curve in enumerate(plan.curves):
            pts = curve(t)
            ax.plot(pts[:, 0], pts[:, 2], color=_COLOURS[k % 5], lw=2,
                    label=f"w22 = w32 = {weight:g}" if j == 0 else None)
    const = plan_manoeuvre(situation, dataclasses.replace(config, velocity_mode="constant"))
    xs = np.concatenate([c(t)[:, 0] for c in const.curves])
    ax.plot(xs, np.full_like(xs, situation.ego_speed_mps), "k--", lw=1, label="constant speed")
    ax.set_title("Fig. 9: planned speed for several lateral-acceleration weights")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("speed [m/s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig
