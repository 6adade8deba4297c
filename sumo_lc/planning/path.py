"""The XY path: collision-avoidance curve P1 (Eq. 5-15) and lane-change curve P2 (Eq. 16-25).

Frame of docs/METHOD.md: origin at the ego's centre of mass at the trigger, x forward, y towards the
target lane, whose centre is at y = W. Functions here are pure; they take the situation as a
:class:`Situation` and return control points as ``(4, 2)`` arrays (P2's as ``(..., 4, 2)`` for
a batch of end points, which the genetic algorithm evaluates at once).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning.bezier import FloatArray


@dataclasses.dataclass(frozen=True)
class Situation:
    """What the planner is told at the trigger (SI units, frame of docs/METHOD.md).

    Attributes:
        ego_speed_mps: v0, the ego's speed.
        leader_speed_mps: vf, the leader's (constant) speed.
        gap_m: D, ego front bumper to leader rear bumper.
        cg_to_front_m: la, ego centre of mass to its front bumper.
        vehicle_width_m: w of Eq. 15 (the larger of the two vehicles' widths).
        lane_width_m: W, the lateral offset of the target lane's centre.
    """

    ego_speed_mps: float
    leader_speed_mps: float
    gap_m: float
    cg_to_front_m: float
    vehicle_width_m: float
    lane_width_m: float

    def __post_init__(self) -> None:
        if not self.ego_speed_mps > self.leader_speed_mps:
            raise InfeasiblePlanError(
                "ego not faster than leader",
                f"v0 = {self.ego_speed_mps:.3f} m/s <= vf = {self.leader_speed_mps:.3f} m/s; "
                "the method plans an avoidance of a slower leader")
        if not self.gap_m > 0.0:
            raise InfeasiblePlanError("gap", f"D = {self.gap_m:.3f} m must be positive")


@dataclasses.dataclass(frozen=True)
class SafetyCircle:
    """The safety circle of Eq. 15: centre (D + la - d, w/2), radius r [m]."""

    centre_x_m: float
    centre_y_m: float
    radius_m: float
    reserved_distance_m: float

    @property
    def centre(self) -> FloatArray:
        return np.array([self.centre_x_m, self.centre_y_m])


def reserved_distance(gap_m: float, danger_coefficient: float, min_reserved_m: float) -> float:
    """d of Eq. 14: kd (v0 - vf) tc + d0 with tc = D / (v0 - vf), i.e. kd D + d0 [m]."""
    return danger_coefficient * gap_m + min_reserved_m


def safety_circle(
    situation: Situation, danger_coefficient: float, min_reserved_m: float, radius_m: float
) -> SafetyCircle:
    """Centre and radius of the safety circle (Section 2.2, Eq. 14)."""
    d = reserved_distance(situation.gap_m, danger_coefficient, min_reserved_m)
    return SafetyCircle(
        centre_x_m=situation.gap_m + situation.cg_to_front_m - d,
        centre_y_m=situation.vehicle_width_m / 2.0,
        radius_m=radius_m,
        reserved_distance_m=d,
    )


def tangent_point(point: FloatArray, centre: FloatArray, radius: float) -> FloatArray:
    """Point where the tangent from ``point`` touches the circle, on its far side (Eq. 15).

    Of the two tangents from ``point`` this is the one turned counter-clockwise from the
    line to the centre (the larger slope for a circle ahead and to the left), so the line
    passes the circle on the side away from the leader. It satisfies |T - C| = r and
    |T - P|^2 + r^2 = |C - P|^2. Raises ValueError when ``point`` is not outside the circle.
    """
    to_centre = centre - point
    dist = float(np.hypot(*to_centre))
    if dist <= radius:
        raise ValueError("point inside the circle")
    tangent_len = math.sqrt(dist * dist - radius * radius)
    alpha = math.asin(radius / dist)
    ux, uy = to_centre / dist
    ca, sa = math.cos(alpha), math.sin(alpha)
    direction = np.array([ca * ux - sa * uy, sa * ux + ca * uy])
    return point + tangent_len * direction


def collision_avoidance_points(situation: Situation, circle: SafetyCircle) -> FloatArray:
    """XY control points P10..P13 of the collision-avoidance curve (Eq. 9, 13, 15).

    P10 = (0, 0), P11 = (v0/3, 0), P12 = (2 v0/3, 0) (start on the lane centre, straight, no
    lateral velocity or acceleration); P13 is the tangent point from P12 to the safety circle.
    Raises :class:`InfeasiblePlanError` if P12 lies inside the circle or if Eq. 13,
    v0 < x13 < D + la - d, fails.
    """
    v0 = situation.ego_speed_mps
    p12 = np.array([2.0 * v0 / 3.0, 0.0])
    centre = circle.centre
    clearance = float(np.hypot(*(centre - p12)))
    if clearance <= circle.radius_m:
        raise InfeasiblePlanError(
            "P12 inside safety circle",
            f"|C - P12| = {clearance:.3f} m <= r = {circle.radius_m:.3f} m "
            f"(P12 = ({p12[0]:.2f}, 0), C = ({centre[0]:.2f}, {centre[1]:.2f}))")
    p13 = tangent_point(p12, centre, circle.radius_m)
    x13, upper = float(p13[0]), circle.centre_x_m
    if not v0 < x13 < upper:
        raise InfeasiblePlanError(
            "Eq. 13 (v0 < x13 < D + la - d)",
            f"x13 = {x13:.3f} m not in ({v0:.3f}, {upper:.3f}) m with D = "
            f"{situation.gap_m:.2f} m, d = {circle.reserved_distance_m:.2f} m")
    if not p13[1] > 0.0:
        raise InfeasiblePlanError("y13 > 0", f"y13 = {p13[1]:.4f} m")
    if not p13[1] < situation.lane_width_m:
        raise InfeasiblePlanError(
            "y13 < W", f"y13 = {p13[1]:.3f} m not below the lane width "
                       f"W = {situation.lane_width_m:.3f} m")
    return np.array([[0.0, 0.0], [v0 / 3.0, 0.0], p12, p13])


def second_control_point(p1: FloatArray, lane_width_m: float) -> FloatArray:
    """P21 (Eq. 18-19): on the line P12-P13 (heading continuity) at y = W."""
    (x12, _), (x13, y13) = p1[2], p1[3]
    return np.array([x13 + (lane_width_m - y13) * (x13 - x12) / y13, lane_width_m])


def lane_change_points(p1: FloatArray, lane_width_m: float, x23: np.ndarray | float) -> FloatArray:
    """XY control points P20..P23 of the lane-change curve for end point(s) ``x23``.

    P20 = P13 (Eq. 16), P21 from Eq. 19, P22 = ((x21 + x23)/2, W) and P23 = (x23, W) (Eq. 25,
    the end state on the target-lane centre, straight, no lateral velocity or acceleration).
    ``x23`` may be an array; the result then has shape ``(len(x23), 4, 2)``.
    """
    x23 = np.asarray(x23, dtype=float)
    p20 = p1[3]
    p21 = second_control_point(p1, lane_width_m)
    out = np.empty((*x23.shape, 4, 2))
    out[..., 0, :] = p20
    out[..., 1, :] = p21
    out[..., 2, 0] = 0.5 * (p21[0] + x23)
    out[..., 2, 1] = lane_width_m
    out[..., 3, 0] = x23
    out[..., 3, 1] = lane_width_m
    return out
