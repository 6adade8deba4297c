"""Figures of a plan: the paper's Fig. 1-3 (one plan) and Fig. 5, 8, 9 (families of plans).

Everything here draws with matplotlib's Agg backend into a file and returns its path.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Rectangle

from sumo_lc.planning import bezier
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation, lane_change_points
from sumo_lc.planning.planner import Plan, plan_manoeuvre

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def _curve_xyz(plan: Plan, n: int = 200) -> list[np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    return [curve(t) for curve in plan.curves]


def _draw_leader(ax: plt.Axes, plan: Plan, length_m: float, width_m: float) -> None:
    s = plan.situation
    rear = s.gap_m + s.cg_to_front_m
    ax.add_patch(Rectangle((rear, -width_m / 2), length_m, width_m, color="0.6", alpha=0.7,
                           label="leader at the trigger"))


def _draw_lanes(ax: plt.Axes, lane_width_m: float, x_max: float) -> None:
    for y in (-lane_width_m / 2, lane_width_m / 2, 1.5 * lane_width_m):
        ax.axhline(y, color="0.3", lw=0.8, ls="-" if y != lane_width_m / 2 else "--")
    ax.set_xlim(-5.0, x_max)


def plot_plan(plan: Plan, path: Path | str, *, leader_length_m: float = 4.6,
              leader_width_m: float = 1.8, title: str = "") -> Path:
    """Fig. 1-3 analogues: the 3-D curve, the XY path with leader, safety circle and control
    polygons, and the speed over X."""
    path = Path(path)
    xyz = _curve_xyz(plan)
    fig = plt.figure(figsize=(13, 8.5))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    for k, (pts, curve) in enumerate(zip(xyz, plan.curves, strict=True)):
        cp = curve.control_points
        ax3.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=_COLOURS[k], lw=2, label=f"P{k + 1}")
        ax3.plot(cp[:, 0], cp[:, 1], cp[:, 2], "o--", color=_COLOURS[k], lw=0.8, ms=4)
    ax3.set_xlabel("X [m]")
    ax3.set_ylabel("Y [m]")
    ax3.set_zlabel("Z = speed [m/s]")
    ax3.set_title("Fig. 1: cubic 3-D Bezier curve")
    ax3.legend(loc="upper left")

    ax = fig.add_subplot(2, 1, 2)
    s = plan.situation
    x_max = float(plan.lane_change.control_points[3, 0]) + 10.0
    _draw_lanes(ax, s.lane_width_m, x_max)
    _draw_leader(ax, plan, leader_length_m, leader_width_m)
    c = plan.circle
    ax.add_patch(Circle((c.centre_x_m, c.centre_y_m), c.radius_m, fill=False, color="tab:red",
                        lw=1.5, label=f"safety circle (r = {c.radius_m:.2f} m)"))
    for k, (pts, curve) in enumerate(zip(xyz, plan.curves, strict=True)):
        cp = curve.control_points
        ax.plot(pts[:, 0], pts[:, 1], color=_COLOURS[k], lw=2,
                label=("collision avoidance P1", "lane change P2")[k])
        ax.plot(cp[:, 0], cp[:, 1], "o--", color=_COLOURS[k], lw=0.8, ms=4)
        for i, (x, y) in enumerate(cp[:, :2]):
            if k == 1 and i == 0:
                continue  # the joint P20 = P13 is labelled once
            label = "P13 = P20" if (k, i) == (0, 3) else f"P{k + 1}{i}"
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(3, 5), fontsize=7)
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title("Fig. 2: path in the XY plane")
    ax.set_ylim(-s.lane_width_m, 2.0 * s.lane_width_m)
    ax.legend(loc="lower right", fontsize=8)

    axz = fig.add_subplot(2, 2, 2)
    for k, pts in enumerate(xyz):
        axz.plot(pts[:, 0], pts[:, 2], color=_COLOURS[k], lw=2, label=f"Z{k + 1}")
    axz.set_xlabel("X [m]")
    axz.set_ylabel("speed [m/s]")
    axz.set_title("Fig. 3: speed in the XZ plane")
    axz.grid(alpha=0.3)
    axz.legend()
    summary = (f"T = {plan.lane_change_time_s:.2f} s (P2), manoeuvre {plan.manoeuvre_time_s:.2f} s,"
               f" max |a_y| = {plan.max_lateral_accel_mps2:.2f} m/s^2, "
               f"max |a_x| = {plan.max_longitudinal_accel_mps2:.2f} m/s^2")
    fig.suptitle(f"{title}\n{summary}" if title else summary, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_family(situation: Situation, config: PlannerConfig, path: Path | str,
                gaps_m: Sequence[float] = (25.0, 30.0, 35.0),
                x23_offsets_m: Sequence[float] = (-15.0, 0.0, 15.0, 30.0),
                speed_weights: Sequence[float] = (0.5, 3.0, 10.0)) -> Path:
    """Fig. 5 (P1 for several D), Fig. 8 (P2 for several x23) and Fig. 9 (speed curves for
    several lateral-acceleration weights w22 = w32) around one situation."""
    path = Path(path)
    fig, axes = plt.subplots(3, 1, figsize=(11, 11))
    t = np.linspace(0.0, 1.0, 200)

    ax = axes[0]
    for k, gap in enumerate(gaps_m):
        plan = plan_manoeuvre(dataclasses.replace(situation, gap_m=gap), config)
        pts = plan.collision_avoidance(t)
        ax.plot(pts[:, 0], pts[:, 1], color=_COLOURS[k % 5], lw=2, label=f"D = {gap:g} m")
        c = plan.circle
        ax.add_patch(Circle((c.centre_x_m, c.centre_y_m), c.radius_m, fill=False,
                            color=_COLOURS[k % 5], ls=":"))
    ax.set_title("Fig. 5: collision-avoidance path P1 for several initial gaps D")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_aspect("auto")
    ax.legend()
    ax.grid(alpha=0.3)

    ax = axes[1]
    base = plan_manoeuvre(situation, config)
    p1 = base.collision_avoidance.control_points[:, :2]
    ax.plot(*base.collision_avoidance(t)[:, :2].T, color="0.4", lw=2, label="P1")
    x21 = float(base.lane_change.control_points[1, 0])
    for k, offset in enumerate(x23_offsets_m):
        x23 = max(base.lane_change_choice.x23_m + offset, x21 + 1.0)
        xy = bezier.evaluate(lane_change_points(p1, situation.lane_width_m, x23), t)
        tag = " (GA's choice)" if offset == 0 else ""
        ax.plot(xy[:, 0], xy[:, 1], color=_COLOURS[k % 5], lw=2, label=f"x23 = {x23:.1f} m{tag}")
    ax.set_title("Fig. 8: lane-change path P2 for several end points x23")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[2]
    for k, w in enumerate(speed_weights):
        cfg = dataclasses.replace(config, velocity_mode="variable", w22=w, w32=w)
        plan = plan_manoeuvre(situation, cfg)
        for j, curve in enumerate(plan.curves):
            pts = curve(t)
            ax.plot(pts[:, 0], pts[:, 2], color=_COLOURS[k % 5], lw=2,
                    label=f"w22 = w32 = {w:g}" if j == 0 else None)
    const = plan_manoeuvre(situation, dataclasses.replace(config, velocity_mode="constant"))
    xs = np.concatenate([c(t)[:, 0] for c in const.curves])
    ax.plot(xs, np.full_like(xs, situation.ego_speed_mps), "k--", lw=1, label="constant speed")
    ax.set_title("Fig. 9: planned speed for several lateral-acceleration weights")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("speed [m/s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
