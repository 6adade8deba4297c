"""The whole plan: two cubic 3-D Bezier curves, path by geometry and GA, speed by SQP.

``plan_manoeuvre(situation, config)`` runs Section 2 and 3 of the paper in order:
P1 from Eq. 9 and 15, (T, x23) of P2 by the GA of Eq. 20-23, then z12, z13 by the SQP of
Eq. 35 and z23 by the SQP of Eq. 41 (or every z = v0 for the constant-speed variant). The
result, :class:`Plan`, holds both curves' 4x3 control points (x, y in m, z in m/s) and maps
the Bezier parameter to physical time through d tau = |P'(t)| dt / Z(t).
"""

from __future__ import annotations

import dataclasses
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.integrate import cumulative_simpson

from sumo_lc.planning import bezier, velocity
from sumo_lc.planning.bezier import CubicBezier, FloatArray
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.lane_change import LaneChangeChoice, choose_lane_change
from sumo_lc.planning.path import (
    SafetyCircle,
    Situation,
    collision_avoidance_points,
    safety_circle,
)
from sumo_lc.planning.trajectory import Trajectory

_DENSE_SAMPLES = 1001


@dataclasses.dataclass(frozen=True)
class DenseProfile:
    """The plan on a dense grid of the Bezier parameter, both curves joined (SI units)."""

    time_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    curvature_1pm: FloatArray
    speed_mps: FloatArray
    ax_mps2: FloatArray
    ay_mps2: FloatArray
    joint_index: int  # first sample of P2 (the joint P13 = P20 is sampled twice); all: 1 curve

    def _rate(self, values: FloatArray) -> FloatArray:
        """Time derivative, taken on each curve apart (the joint's time appears twice)."""
        j = self.joint_index
        parts = (np.s_[:j], np.s_[j:]) if j < values.size else (np.s_[:],)
        return np.concatenate([np.gradient(values[p], self.time_s[p]) for p in parts])

    @property
    def lateral_jerk_mps3(self) -> FloatArray:
        """d a_y / d tau [m/s^3]."""
        return self._rate(self.ay_mps2)

    @property
    def longitudinal_jerk_mps3(self) -> FloatArray:
        """d a_x / d tau [m/s^3]."""
        return self._rate(self.ax_mps2)


class CurveSequence:
    """What a plan of cubic 3-D Bezier curves offers: the curves on a dense grid with their
    physical time axis (d tau = |P'(t)| dt / Z(t)), constraint maxima, and time samples for the
    tracking controller.

    A subclass provides ``curves``: one or two :class:`CubicBezier`, in driving order, each
    starting where the one before ends; the plan starts at time 0 at its first control point
    and ends on a straight line along x (the samples go on straight past the end).
    """

    if TYPE_CHECKING:  # a subclass's field or property (no class attribute: dataclasses)
        @property
        def curves(self) -> tuple[CubicBezier, ...]: ...

    @cached_property
    def dense(self) -> DenseProfile:
        """The curves on a dense parameter grid, joined, with their physical time axis."""
        t = np.linspace(0.0, 1.0, _DENSE_SAMPLES)
        parts = []
        start = 0.0
        for curve in self.curves:
            pts = curve.control_points
            xy = bezier.evaluate(pts[:, :2], t)
            speed, ax, ay = velocity.accelerations(pts[:, :2], pts[:, 2], t)
            d1 = bezier.evaluate(pts[:, :2], t, 1)
            dtau = np.hypot(d1[:, 0], d1[:, 1]) / speed
            tau = start + cumulative_simpson(dtau, x=t, initial=0.0)
            start = float(tau[-1])
            parts.append((tau, xy[:, 0], xy[:, 1], np.arctan2(d1[:, 1], d1[:, 0]),
                          bezier.curvature(pts[:, :2], t), speed, ax, ay))
        time_s, x_m, y_m, heading, curvature, speed, ax, ay = (
            np.concatenate(c) for c in zip(*parts, strict=True))
        return DenseProfile(time_s, x_m, y_m, heading, curvature, speed, ax, ay,
                            joint_index=_DENSE_SAMPLES)

    @property
    def manoeuvre_time_s(self) -> float:
        """Physical time from the start to the end of the last curve [s]."""
        return float(self.dense.time_s[-1])

    @property
    def max_lateral_accel_mps2(self) -> float:
        return float(np.abs(self.dense.ay_mps2).max())

    @property
    def max_longitudinal_accel_mps2(self) -> float:
        return float(np.abs(self.dense.ax_mps2).max())

    @property
    def max_curvature_1pm(self) -> float:
        return float(np.abs(self.dense.curvature_1pm).max())

    @property
    def max_lateral_jerk_mps3(self) -> float:
        return float(np.abs(self.dense.lateral_jerk_mps3).max())

    @property
    def max_longitudinal_jerk_mps3(self) -> float:
        return float(np.abs(self.dense.longitudinal_jerk_mps3).max())

    def sample(self, dt_s: float, tail_s: float = 0.0) -> Trajectory:
        """The plan at times 0, dt, 2 dt, ... up to its end (plus ``tail_s`` straight on).

        Positions, heading, curvature and speed are evaluated exactly on the curves at the
        parameter that corresponds to each time; past the end the ego drives straight on at
        the final speed.
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        end = self.manoeuvre_time_s
        n = int(np.floor((end + tail_s) / dt_s + 1e-9)) + 1
        times = np.arange(n) * dt_s
        dense = self.dense
        out = {name: np.empty(n) for name in (
            "x_m", "y_m", "heading_rad", "curvature_1pm", "speed_mps", "ax_mps2", "ay_mps2")}
        grid = np.linspace(0.0, 1.0, _DENSE_SAMPLES)
        previous_end = -np.inf
        for k, curve in enumerate(self.curves):
            tau = dense.time_s[k * _DENSE_SAMPLES:(k + 1) * _DENSE_SAMPLES]
            mask = times <= tau[-1]
            if k:
                mask &= times > previous_end
            previous_end = float(tau[-1])
            if not mask.any():
                continue
            t = np.interp(times[mask], tau, grid)
            pts = curve.control_points
            xy = bezier.evaluate(pts[:, :2], t)
            speed, ax, ay = velocity.accelerations(pts[:, :2], pts[:, 2], t)
            out["x_m"][mask], out["y_m"][mask] = xy[:, 0], xy[:, 1]
            out["heading_rad"][mask] = bezier.heading(pts[:, :2], t)
            out["curvature_1pm"][mask] = bezier.curvature(pts[:, :2], t)
            out["speed_mps"][mask], out["ax_mps2"][mask], out["ay_mps2"][mask] = speed, ax, ay
        tail = times > end
        if tail.any():
            last = self.curves[-1].control_points[3]
            out["x_m"][tail] = last[0] + last[2] * (times[tail] - end)
            out["y_m"][tail] = last[1]
            out["speed_mps"][tail] = last[2]
            for name in ("heading_rad", "curvature_1pm", "ax_mps2", "ay_mps2"):
                out[name][tail] = 0.0
        return Trajectory(time_s=times, **out)


@dataclasses.dataclass(frozen=True, eq=False)
class Plan(CurveSequence):
    """A lane-change collision-avoidance plan in the ego frame of docs/METHOD.md.

    Attributes:
        situation: what the planner was told.
        velocity_mode: 'variable' or 'constant'.
        circle: the safety circle of Eq. 15.
        danger_coefficient: kd used in Eq. 14.
        collision_avoidance: P1, control points P10..P13 as (x [m], y [m], z [m/s]).
        lane_change: P2, control points P20..P23.
        lane_change_choice: the GA's (T, x23) and J1.
        speed_costs: J2 and J3 reached (0 for the constant-speed variant).
    """

    situation: Situation
    velocity_mode: str
    circle: SafetyCircle
    danger_coefficient: float
    collision_avoidance: CubicBezier
    lane_change: CubicBezier
    lane_change_choice: LaneChangeChoice
    speed_costs: tuple[float, float]

    @property
    def curves(self) -> tuple[CubicBezier, CubicBezier]:
        return self.collision_avoidance, self.lane_change

    @property
    def collision_avoidance_time_s(self) -> float:
        """Physical time spent on P1 [s]."""
        return float(self.dense.time_s[self.dense.joint_index - 1])

    @property
    def lane_change_time_s(self) -> float:
        """T: physical time spent on P2, from the planned speed [s]."""
        return self.manoeuvre_time_s - self.collision_avoidance_time_s

    def to_dict(self) -> dict[str, Any]:
        """The plan as plain JSON-ready data, in the ego frame of docs/METHOD.md, SI units."""
        return {
            "collision_avoidance": {
                "control_points": self.collision_avoidance.control_points.tolist()},
            "lane_change": {"control_points": self.lane_change.control_points.tolist()},
            "lane_change_time": self.lane_change_time_s,
            "manoeuvre_time": self.manoeuvre_time_s,
            "ga_lane_change_time": self.lane_change_choice.time_s,
            "x23": self.lane_change_choice.x23_m,
            "max_lateral_accel": self.max_lateral_accel_mps2,
            "max_longitudinal_accel": self.max_longitudinal_accel_mps2,
            "max_curvature": self.max_curvature_1pm,
            "max_lateral_jerk": self.max_lateral_jerk_mps3,
            "max_longitudinal_jerk": self.max_longitudinal_jerk_mps3,
            "final_speed": float(self.lane_change.control_points[3, 2]),
            "velocity_mode": self.velocity_mode,
            "danger_coefficient": self.danger_coefficient,
            "reserved_distance": self.circle.reserved_distance_m,
            "safety_circle": {"centre": self.circle.centre.tolist(),
                              "radius": self.circle.radius_m},
            "costs": {"J1": self.lane_change_choice.cost, "J2": self.speed_costs[0],
                      "J3": self.speed_costs[1]},
            "units": {"length": "m", "speed": "m/s", "time": "s", "acceleration": "m/s^2",
                      "curvature": "1/m", "jerk": "m/s^3"},
        }


def plan_manoeuvre(
    situation: Situation, config: PlannerConfig, previous: Plan | None = None
) -> Plan:
    """Plan path and speed for the situation (Sections 2-3 of the paper).

    ``config`` must be resolved against the road (:meth:`PlannerConfig.resolved`: ``v_max``
    a speed). ``previous`` (a plan for a nearby situation) seeds the GA when re-planning.
    Raises :class:`~sumo_lc.errors.InfeasiblePlanError` naming the violated condition; a
    returned plan meets every constraint on a dense grid.
    """
    v0 = situation.ego_speed_mps
    limits = velocity.SpeedLimits.from_config(config)
    velocity.check_start_speed(v0, limits)
    kd = config.danger_coefficient_for(v0, situation.leader_speed_mps)
    circle = safety_circle(situation, kd, config.min_reserved_distance, config.safety_radius)
    p1 = collision_avoidance_points(situation, circle)
    choice = choose_lane_change(
        p1, situation, config, None if previous is None else previous.lane_change_choice)
    p2 = choice.control_points
    z1, z2, costs = speed_profiles(p1, p2, v0, v0, config, limits)
    return Plan(
        situation=situation,
        velocity_mode=config.velocity_mode,
        circle=circle,
        danger_coefficient=kd,
        collision_avoidance=CubicBezier(np.column_stack([p1, z1])),
        lane_change=CubicBezier(np.column_stack([p2, z2])),
        lane_change_choice=choice,
        speed_costs=costs,
    )


def speed_profiles(
    p1: FloatArray, p2: FloatArray, v0: float, z11: float, config: PlannerConfig,
    limits: velocity.SpeedLimits, guess: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, tuple[float, float]]:
    """Z control points of P1 and P2 (Eq. 26-41) and the costs J2, J3 they reach.

    z10 = v0 and z11 are fixed (Eq. 29: z11 = v0, zero start acceleration; a re-plan sets z11
    from the start acceleration), z12, z13 by the SQP of Eq. 35, z20 and z21 by Eq. 39, z22 =
    z23 by the SQP of Eq. 41. The constant-speed variant holds v0: (v0, z11, v0, v0) on P1,
    v0 on P2 (every z = v0 for the paper's start), costs 0. ``guess``, (z12, z13, z23), starts
    the SQPs (default: the paper's v0 and z20; a re-plan passes the previous plan's). Raises
    :class:`~sumo_lc.errors.InfeasiblePlanError` naming a limit the profile breaks.
    """
    if config.velocity_mode == "constant":
        z1, z2 = np.array([v0, z11, v0, v0]), np.full(4, v0)
        velocity.check_limits(p1, z1, limits, "collision-avoidance")
        velocity.check_limits(p2, z2, limits, "lane-change")
        return z1, z2, (0.0, 0.0)
    (x12, _), (x13, _) = p1[2], p1[3]
    ratio = (p2[1, 0] - p2[0, 0]) / (x13 - x12)
    first = velocity.optimise(
        p1, np.array([v0, z11, 0.0, 0.0]), np.array([[0, 0], [0, 0], [1, 0], [0, 1.0]]),
        np.array([v0, v0]) if guess is None else np.asarray(guess[:2], dtype=float),
        velocity.SpeedWeights(config.w21, config.w22, config.w23),
        limits, config.constraint_samples, "collision-avoidance",
        linked=np.array([[0.0, 0.0, -ratio, 1.0 + ratio]]))  # z21 = z13 + ratio (z13 - z12)
    z1 = first.z
    z21 = z1[3] + ratio * (z1[3] - z1[2])  # Eq. 39
    second = lane_change_speed(p2, z1[3], z21, config, limits,
                               None if guess is None else float(guess[2]))
    return z1, second.z, (first.cost, second.cost)


def lane_change_speed(
    p2: FloatArray, z20: float, z21: float, config: PlannerConfig,
    limits: velocity.SpeedLimits, guess: float | None = None,
) -> velocity.SpeedProfile:
    """Z of a lane-change curve after fixed z20, z21: z22 = z23 by the SQP of Eq. 41 (J3),
    started from ``guess`` (default z20), or for the constant-speed variant
    (z20, z21, z20, z20), which holds z20 (cost 0)."""
    if config.velocity_mode == "constant":
        z = np.array([z20, z21, z20, z20])
        velocity.check_limits(p2, z, limits, "lane-change")
        return velocity.SpeedProfile(z=z, cost=0.0, iterations=0)
    return velocity.optimise(
        p2, np.array([z20, z21, 0.0, 0.0]), np.array([[0.0], [0.0], [1.0], [1.0]]),
        np.array([z20 if guess is None else guess]),
        velocity.SpeedWeights(config.w31, config.w32, config.w33),
        limits, config.constraint_samples, "lane-change")
