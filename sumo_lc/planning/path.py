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
    first = np.array([[0.0, 0.0], [v0 / 3.0, 0.0], [2.0 * v0 / 3.0, 0.0]])
    return np.vstack([first, tangent_end(situation, circle, first[2], v0, "v0")])


def tangent_end(
    situation: Situation, circle: SafetyCircle, p12: FloatArray, x13_min_m: float,
    x13_min_name: str,
) -> FloatArray:
    """P13 (Eq. 15): the tangent point from P12 to the safety circle, checked.

    Eq. 13 keeps X1''(1) > 0: x13 > 2 x12 - x11 (``x13_min_m``, named ``x13_min_name``; v0 for
    the paper's P1) and x13 < D + la - d; P21 of Eq. 19 needs y12 < y13 < W. Raises
    :class:`InfeasiblePlanError` naming the condition that fails, or P12 inside the circle.
    """
    centre = circle.centre
    clearance = float(np.hypot(*(centre - p12)))
    if clearance <= circle.radius_m:
        raise InfeasiblePlanError(
            "P12 inside safety circle",
            f"|C - P12| = {clearance:.3f} m <= r = {circle.radius_m:.3f} m "
            f"(P12 = ({p12[0]:.2f}, {p12[1]:.2f}), C = ({centre[0]:.2f}, {centre[1]:.2f}))")
    p13 = tangent_point(p12, centre, circle.radius_m)
    x13, upper = float(p13[0]), circle.centre_x_m
    if not x13_min_m < x13 < upper:
        raise InfeasiblePlanError(
            f"Eq. 13 ({x13_min_name} < x13 < D + la - d)",
            f"x13 = {x13:.3f} m not in ({x13_min_m:.3f}, {upper:.3f}) m with D = "
            f"{situation.gap_m:.2f} m, d = {circle.reserved_distance_m:.2f} m")
    if not p13[1] > p12[1]:
        raise InfeasiblePlanError("y13 > y12", f"y13 = {p13[1]:.4f} m, y12 = {p12[1]:.4f} m")
    if not p13[1] < situation.lane_width_m:
        raise InfeasiblePlanError(
            "y13 < W", f"y13 = {p13[1]:.3f} m not below the lane width "
                       f"W = {situation.lane_width_m:.3f} m")
    return p13


def second_control_point(p1: FloatArray, lane_width_m: float) -> FloatArray:
    """P21 (Eq. 18-19): on the line P12-P13 (heading continuity) at y = W."""
    (x12, y12), (x13, y13) = p1[2], p1[3]
    return np.array([x13 + (lane_width_m - y13) * (x13 - x12) / (y13 - y12), lane_width_m])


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


MIN_STATE_STEP_M = 0.1
"""Shortest P20-P21 of a curve from a state (keeps |P'(0)| = 3 L2 away from 0) and shortest
x23 - x21 (keeps X' > 0): short enough for what is left of a P2 near its end [m]."""


@dataclasses.dataclass(frozen=True)
class StateCurves:
    """Lane-change curves from one state to y = Y, one per end point x23 (SI units).

    Attributes:
        points: ``(n, 4, 2)`` control points P20..P23.
        tangent_m: L2 = |P21 - P20| of each curve.
        curvature_gap_1pm: how far the start curvature k0 lies outside the start curvatures
            that curves with that x23 can have (0 where the curve starts with k0 exactly);
            where it is positive the curve is the one whose start curvature comes closest.
        end_curvature_1pm: K(1) of each curve.
    """

    points: FloatArray
    tangent_m: FloatArray
    curvature_gap_1pm: FloatArray
    end_curvature_1pm: FloatArray


def lane_change_from_state(
    p20: FloatArray, heading_rad: float, curvature_1pm: float, target_y_m: float,
    x23: np.ndarray | float,
) -> StateCurves:
    """The lane-change curve of Eq. 16-25 generalised to start from a state, for end point(s)
    ``x23``: P20 = (x20, y0) with heading h0 and curvature k0, to P23 = (x23, Y).

    P21 = P20 + L2 t with t = (cos h0, sin h0) (heading continuity, as Eq. 17-18),
    P22 = ((x21 + x23)/2, Y) and P23 = (x23, Y) (Eq. 25: ends on y = Y, heading 0). L2 makes
    the start curvature k0. With P21 - P20 parallel to t,
        K(0) = (2/3) cross(P21 - P20, P22 - 2 P21 + P20) / L2^3 = (2/3) cross(t, P22 - P20) / L2^2,
    and cross(t, P22 - P20) = c dY - s (L2 c + X)/2 (c, s = cos h0, sin h0, dY = Y - y0,
    X = x23 - x20), so K(0) = k0 is the quadratic
        3 k0 L2^2 + s c L2 + (s X - 2 c dY) = 0,
    solved in its cancellation-free form. A root is admissible when
    1 m <= L2 <= (X - 1 m)/c: then x20 < x21 < x22 < x23, X' > 0 on [0, 1], and the curve is
    regular and monotone in x. Of two admissible roots the one with the smaller end curvature
    K(1) = (8/3) (y21 - Y) / (x23 - x21)^2 is taken (Eq. 25's straight end needs y21 = Y; the
    rest of a paper P2 after any point is such a curve, with its x23).
    The end curvature is not zero in general: it is whatever y21 = y0 + L2 s gives.

    Not every k0 is reachable: K(L2) = (2/3) (N0 - b L2) / L2^2 with N0 = c dY - s X/2 and
    b = s c/2 is extreme at the ends of the admissible interval or at L2 = 2 N0/b. A return to
    y = 0 (dY < 0) with the heading away from it (s >= 0) has K(0) < 0 for every L2, so it
    never starts with k0 >= 0. Where no root is admissible, ``curvature_gap_1pm`` is the
    distance from k0 to the reachable start curvatures. Raises :class:`InfeasiblePlanError`
    when |h0| >= 90 deg.
    """
    x23 = np.atleast_1d(np.asarray(x23, dtype=float))
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    if not c > 0.0:
        raise InfeasiblePlanError(
            "start heading within +-90 deg",
            f"h0 = {math.degrees(heading_rad):.1f} deg: the curve is monotone in x")
    x20, y20 = float(p20[0]), float(p20[1])
    reach, dy = x23 - x20, target_y_m - y20
    a, b, q = 3.0 * curvature_1pm, s * c, s * reach - 2.0 * c * dy
    lo, hi = MIN_STATE_STEP_M, np.maximum((reach - MIN_STATE_STEP_M) / c, MIN_STATE_STEP_M)

    def end_curvature(tangent: FloatArray) -> FloatArray:
        return (8.0 / 3.0) * (y20 + tangent * s - target_y_m) / (reach - tangent * c) ** 2

    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = b * b - 4.0 * a * q
        half = -0.5 * (b + math.copysign(1.0, b) * np.sqrt(disc))  # NaN: no real root
        if a == 0.0 and b == 0.0:  # straight on the target already: any L2; the uniform one
            first = second = np.where(q == 0.0, reach / (3.0 * c), np.nan)
        else:
            first, second = half / a, q / half
        ok1 = (first >= lo) & (first <= hi)  # False for NaN and inf
        ok2 = (second >= lo) & (second <= hi)
        end1, end2 = end_curvature(first), end_curvature(second)
        take_first = ok1 & ~(ok2 & (np.abs(end2) < np.abs(end1)))
    found = ok1 | ok2
    length = np.where(take_first, first, second)
    end = np.where(take_first, end1, end2)
    if not found.all():
        # K(L2) = (2/3) (N0 - b L2 / 2) / L2^2 is extreme at lo, hi or L2 = 4 N0 / b
        with np.errstate(over="ignore"):
            extreme = (np.clip(4.0 * (c * dy - s * reach / 2.0) / b, lo, hi) if b != 0.0
                       else np.full_like(reach, lo))
        best, gap = np.full_like(reach, lo), np.full_like(reach, np.inf)
        for tangent in (np.full_like(reach, lo), hi, extreme):
            k = (2.0 / 3.0) * (c * dy - s * (tangent * c + reach) / 2.0) / tangent**2
            miss = np.abs(k - curvature_1pm)
            better = miss < gap
            best, gap = np.where(better, tangent, best), np.where(better, miss, gap)
        length, gap = np.where(found, length, best), np.where(found, 0.0, gap)
        end = end_curvature(length)
    else:
        gap = np.zeros_like(reach)
    out = np.empty((*x23.shape, 4, 2))
    out[..., 0, 0], out[..., 0, 1] = x20, y20
    out[..., 1, 0] = x20 + length * c
    out[..., 1, 1] = y20 + length * s
    out[..., 2, 0] = 0.5 * (out[..., 1, 0] + x23)
    out[..., 2, 1] = target_y_m
    out[..., 3, 0] = x23
    out[..., 3, 1] = target_y_m
    return StateCurves(points=out, tangent_m=length, curvature_gap_1pm=gap,
                       end_curvature_1pm=end)


def straight_end_x23(
    p20: FloatArray, heading_rad: float, curvature_1pm: float, target_y_m: float
) -> float | None:
    """The end point x23 whose curve from the state (:func:`lane_change_from_state`) ends
    straight, K(1) = 0 as Eq. 25's: y21 = Y, so L2 = dY / sin h0, and the quadratic, linear in
    x23, gives x23 = x20 + dY cot h0 - 3 k0 dY^2 / sin^3 h0 (the x23 of a paper P2 for any
    point on it). None when the heading does not point towards Y (L2 would not be positive).
    The curve it names may still be inadmissible (x21 beyond x23)."""
    dy, s = target_y_m - float(p20[1]), math.sin(heading_rad)
    if s == 0.0 or not dy / s > 0.0:
        return None
    return float(p20[0]) + dy * math.cos(heading_rad) / s - 3.0 * curvature_1pm * dy**2 / s**3
