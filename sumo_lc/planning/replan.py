"""Re-planning from a general reference state, continuous with the old reference.

The paper plans once, from the lane centre with zero heading and curvature (Eq. 9). A re-plan
during a change starts from the current reference state: lateral offset y0 (road frame: origin
lane centre y = 0, target lane centre y = W), heading h0, curvature k0, speed v0, longitudinal
acceleration a0. The new reference continues the old one: its first sample has the old
position, heading, curvature, speed and longitudinal acceleration. Two constructions:

* the lane-change curve from the state to y = Y
  (:func:`~sumo_lc.planning.path.lane_change_from_state`, which derives it): Y = W finishes
  the change, Y = 0 cancels it; with a leader to avoid it must also stay outside the safety
  circle of Eq. 15. It exists only where k0 is within the curve's reach: not on the lane
  centre at the trigger (h0 = k0 = 0), and not for a cancel while the path still turns left
  (k0 >= 0 with the heading away from y = 0, i.e. anywhere on P1);
* with a leader to avoid, where that curve has no solution: P1 of Eq. 9 generalised,
  P10 = (0, y0), P11 = P10 + L t, P12 = P11 + L t + b n with t = (cos h0, sin h0), n its
  left normal, L = v0/3 (Eq. 9) and b = 1.5 k0 L^2. For a cubic
  K(0) = (2/3) cross(P11 - P10, P12 - 2 P11 + P10) / |P11 - P10|^3 = (2/3) b / L^2 = k0.
  P13 is the tangent point from P12 (Eq. 15), P2 the paper's (Eq. 16-25; Eq. 19 with y13 - y12
  for y13), (x23, T) by the GA. From y0 = h0 = k0 = 0 this is the paper's plan, bit for bit.
  It is the second choice because from a state on P1 it re-plans the paper's one-second P1,
  whose tangent from a raised P12 to the circle (which moves on with the leader) grows
  flat: long P2s (T up to Tmax) with a new curvature step at the joint.

Speed (Eq. 26-41 generalised): z0 = v0 and z1 = z0 + a0 |P1 - P0| / z0, because at t = 0
a_x = Z' Z / |P'| = (z1 - z0) z0 / |P1 - P0|: speed and acceleration continue. The free z's are
the paper's (z12, z13 by Eq. 35, z22 = z23 by Eq. 41, z20 and z21 of P2 after P1 by Eq. 39).
'Constant' speed for a re-plan holds the speed at the switch: z = (v0, z1, v0, v0) on the first
curve and v0 on P2; with a0 = 0 (every state of a constant-speed plan) that is every z = v0,
the paper's variant. Nothing is optimised, so a start acceleration that the return to v0
cannot absorb within the limits makes the re-plan infeasible.

Warm start (``previous``): the previous plan's (x23, lam), moved into the new frame, seeds a
GA whose x23 range is the seed's +-10 % and which runs 10 % of ``planner.ga_generations``
(2 of 20; :class:`~sumo_lc.planning.lane_change.WarmStart`). A re-plan has to fit the control
period, and one period later the optimum has moved little, so a short local search from the
last answer does the full search's job. For the single curve, end points screened before the
GA compete with the seed (``choose_state_lane_change``). Measured on the re-plans every 0.1 s
along eight paper cases (437): J1 within 0.3 % of planning the same state afresh with 40
generations for 90 %, lower for half, at worst 12 % higher (a P1 + P2); for 58 of the single
curves, within 1 % of the optimum of a 36 000-point grid search, within 0.3 % for 95 %.
Where nothing near the seed is feasible the GA runs again cold. The previous plan seeds only
a plan of its kind: what is left of a P1 + P2 is a P1 + P2, of a P2 or a single curve a
single curve; the first single curve after P1 + P2 starts from the screening. A plan to
another lane centre (a cancel after a finish) is no seed. The SQPs start from the previous
plan's z12, z13 and z23.

Frame: x from the start state's position (P10 = (0, y0)), y the road frame's; the samples
start at x = 0, time 0 and the caller places them (``controllers.references.placed_at``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier, velocity
from sumo_lc.planning.bezier import CubicBezier, FloatArray
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.lane_change import (
    LaneChangeChoice,
    WarmStart,
    choose_lane_change,
    choose_state_lane_change,
    clearance_m,
)
from sumo_lc.planning.path import SafetyCircle, Situation, safety_circle, tangent_end
from sumo_lc.planning.planner import CurveSequence, Plan, lane_change_speed, speed_profiles
from sumo_lc.planning.trajectory import Trajectory

_CHECK_SAMPLES = 1001
_STATE_COLUMNS = ("x_m", "y_m", "heading_rad", "curvature_1pm", "speed_mps", "ax_mps2")


@dataclasses.dataclass(frozen=True)
class StartState:
    """The reference state a re-plan starts from (SI units).

    Attributes:
        x_m: position along x in the frame of the plan it was taken from (``previous`` of
            :func:`replan`, whose samples start at x = 0); the re-plan's frame is that one
            moved forward by ``x_m``.
        y_m: lateral offset in the road frame (origin lane centre 0, target lane centre W).
        heading_rad: path heading, counter-clockwise from +x.
        curvature_1pm: signed path curvature (positive turning left).
        speed_mps: speed along the path.
        accel_mps2: longitudinal (tangential) acceleration.
    """

    x_m: float
    y_m: float
    heading_rad: float
    curvature_1pm: float
    speed_mps: float
    accel_mps2: float

    @classmethod
    def on(cls, reference: Trajectory, time_s: float) -> StartState:
        """The state of ``reference`` at ``time_s`` (exact at a sample, linear in between)."""
        values = reference.columns_at(time_s, _STATE_COLUMNS)[:, 0]
        return cls(*(float(v) for v in values))


@dataclasses.dataclass(frozen=True, eq=False)
class Replan(CurveSequence):
    """A plan from a start state: one or two cubic 3-D Bezier curves (x [m], y [m], z [m/s]).

    Attributes:
        start: the state it starts from (its first sample, at x = 0 and time 0).
        target_y_m: Y, the lane centre it ends on (W: the change finished; 0: cancelled).
        curves: (the lane-change curve,), or (P1, P2) where a leader to avoid left no such
            curve (:func:`replan`).
        lane_change_choice: the GA's (T, x23) and J1 for the last curve, in this frame.
        circle: the safety circle avoided (None without a leader to avoid).
        velocity_mode: 'variable' or 'constant'.
        speed_costs: J2 and J3 reached (J3 alone with one curve; 0 for constant speed).
    """

    start: StartState
    target_y_m: float
    curves: tuple[CubicBezier, ...]
    lane_change_choice: LaneChangeChoice
    circle: SafetyCircle | None
    velocity_mode: str
    speed_costs: tuple[float, ...]

    @property
    def collision_avoidance_time_s(self) -> float:
        """Physical time on P1, until the joint [s] (0 with one curve)."""
        if len(self.curves) == 1:
            return 0.0
        return float(self.dense.time_s[self.dense.joint_index - 1])

    @property
    def end_curvature_1pm(self) -> float:
        """Curvature where the last curve ends [1/m]: (8/3) (y21 - Y) / (x23 - x21)^2, zero
        only with y21 = Y (Eq. 25); the samples after the end are straight."""
        return float(self.curves[-1].curvature([1.0])[0])


def collision_avoidance_points_from(
    start: StartState, situation: Situation, circle: SafetyCircle
) -> FloatArray:
    """XY control points P10..P13 of P1 from ``start`` (Eq. 9 generalised, Eq. 13, 15).

    P10 = (0, y0), P11 = P10 + L t, P12 = P11 + L t + b n (module docstring); with
    y0 = h0 = k0 = 0 exactly the points of Eq. 9. Raises :class:`InfeasiblePlanError` when
    P12 is inside the circle or Eq. 13 fails: 2 x12 - x11 < x13 (X1''(1) > 0, which is v0 <
    x13 for Eq. 9) and x13 < D + la - d; or unless y12 < y13 < W.
    """
    v0 = start.speed_mps
    tangent = np.array([math.cos(start.heading_rad), math.sin(start.heading_rad)])
    normal = np.array([-tangent[1], tangent[0]])
    bend = 1.5 * start.curvature_1pm * (v0 / 3.0) ** 2
    p10 = np.array([0.0, start.y_m])
    p11 = p10 + v0 / 3.0 * tangent
    p12 = p10 + 2.0 * v0 / 3.0 * tangent + bend * normal
    p13 = tangent_end(situation, circle, p12, 2.0 * p12[0] - p11[0], "2 x12 - x11")
    return np.array([p10, p11, p12, p13])


def replan(
    start: StartState,
    target_y_m: float,
    situation: Situation | None,
    config: PlannerConfig,
    previous: Plan | Replan | None = None,
) -> Replan:
    """Plan path and speed from ``start`` to the lane centre y = ``target_y_m``.

    ``situation`` is the leader to avoid, as the planner sees it at the start (gap D from the
    ego's front bumper, leader speed; its ego speed is the start's and its lane width
    ``target_y_m``): pass it while the ego is before the previous plan's joint, and None after
    the joint, without a leader to avoid, or for a cancel. With it the plan is the lane-change
    curve outside the safety circle or, where there is none, P1 + P2; without it the
    lane-change curve (module docstring). ``previous``, the plan ``start`` was taken from,
    warm-starts the GA and the SQPs. ``config`` must be resolved (``v_max`` a speed).
    Raises :class:`InfeasiblePlanError` naming the violated condition; a returned re-plan
    meets every constraint on a dense grid.
    """
    limits = velocity.SpeedLimits.from_config(config)
    velocity.check_start_speed(start.speed_mps, limits)
    warm = _Warm.of(previous, start, target_y_m)
    if situation is None:
        return _lane_change_only(start, target_y_m, None, config, warm)
    if not (target_y_m == situation.lane_width_m
            and math.isclose(situation.ego_speed_mps, start.speed_mps, rel_tol=1e-9)):
        raise ValueError("a situation goes with target_y_m = its lane width and its ego "
                         "speed = the start's")
    kd = config.danger_coefficient_for(start.speed_mps, situation.leader_speed_mps)
    circle = safety_circle(situation, kd, config.min_reserved_distance, config.safety_radius)
    try:
        return _lane_change_only(start, target_y_m, circle, config, warm)
    except InfeasiblePlanError as first:
        try:
            return _avoidance_and_lane_change(start, situation, circle, config, warm)
        except InfeasiblePlanError as second:
            raise InfeasiblePlanError(
                second.condition, f"{second.detail}; as one curve: {first}") from second


def _avoidance_and_lane_change(
    start: StartState, situation: Situation, circle: SafetyCircle, config: PlannerConfig,
    warm: _Warm,
) -> Replan:
    """P1 from the start, P2 by the GA, speed by Eq. 35, 39 and 41."""
    v0 = start.speed_mps
    p1 = collision_avoidance_points_from(start, situation, circle)
    choice = choose_lane_change(p1, situation, config, *warm.seeding(2, config),
                                x23_max_m=warm.x23_max_m)
    z11 = v0 + start.accel_mps2 * (v0 / 3.0) / v0  # |P11 - P10| = v0/3
    z1, z2, costs = speed_profiles(p1, choice.control_points, v0, z11, config,
                                   velocity.SpeedLimits.from_config(config), warm.speeds)
    return Replan(
        start=start, target_y_m=situation.lane_width_m,
        curves=(CubicBezier(np.column_stack([p1, z1])),
                CubicBezier(np.column_stack([choice.control_points, z2]))),
        lane_change_choice=choice, circle=circle, velocity_mode=config.velocity_mode,
        speed_costs=costs)


def _lane_change_only(
    start: StartState, target_y_m: float, circle: SafetyCircle | None, config: PlannerConfig,
    warm: _Warm,
) -> Replan:
    """The lane-change curve from the start (outside ``circle`` if given), speed by Eq. 41."""
    v0 = start.speed_mps
    choice = choose_state_lane_change(
        np.array([0.0, start.y_m]), start.heading_rad, start.curvature_1pm, target_y_m, v0,
        config, *warm.seeding(1, config), circle=circle, x23_max_m=warm.x23_max_m)
    p2 = choice.control_points
    if circle is not None:
        _check_clearance(p2, circle)
    z21 = v0 + start.accel_mps2 * float(np.hypot(*(p2[1] - p2[0]))) / v0
    profile = lane_change_speed(p2, v0, z21, config, velocity.SpeedLimits.from_config(config),
                                None if warm.speeds is None else float(warm.speeds[2]))
    return Replan(
        start=start, target_y_m=target_y_m,
        curves=(CubicBezier(np.column_stack([p2, profile.z])),), lane_change_choice=choice,
        circle=circle, velocity_mode=config.velocity_mode, speed_costs=(profile.cost,))


def _check_clearance(points: FloatArray, circle: SafetyCircle) -> None:
    """Raise :class:`InfeasiblePlanError` if the path enters the circle (dense grid)."""
    clearance = float(clearance_m(points[None], circle.centre,
                                  bezier.uniform_grid(_CHECK_SAMPLES))[0])
    if clearance < circle.radius_m * (1.0 - 1e-9):
        raise InfeasiblePlanError(
            "Eq. 15 outside the safety circle",
            f"the lane-change curve comes {clearance:.3f} m from the circle's centre, "
            f"r = {circle.radius_m:.3f} m")


@dataclasses.dataclass(frozen=True)
class _Warm:
    """What a re-plan takes from the previous plan: its GA choice in the new frame (None if it
    ended on another lane centre), how many of its curves lie ahead of the start, and guesses
    (z12, z13, z23) for the SQPs."""

    choice: LaneChangeChoice | None
    curves: int
    speeds: FloatArray | None

    @classmethod
    def of(cls, previous: Plan | Replan | None, start: StartState, target_y_m: float) -> _Warm:
        if previous is None:
            return cls(None, 0, None)
        target = (previous.target_y_m if isinstance(previous, Replan)
                  else previous.situation.lane_width_m)
        z_first = previous.curves[0].control_points[:, 2]
        z_last = previous.curves[-1].control_points[:, 2]
        speeds = np.array([*(z_first if len(previous.curves) == 2 else z_last)[2:], z_last[3]])
        choice = (previous.lane_change_choice.shifted(start.x_m) if target == target_y_m
                  else None)
        ahead = 1 if start.x_m >= previous.curves[-1].control_points[0, 0] else 2
        return cls(choice, min(ahead, len(previous.curves)), speeds)

    @property
    def x23_max_m(self) -> float:
        """The latest end a re-plan may have: the previous plan's (inf without one). A chain
        of re-plans each free to choose the smoothest, longest, curve from where the ego is
        would push the end ahead of the ego for ever."""
        return self.choice.x23_m if self.choice is not None else math.inf

    def seeding(self, curves: int, config: PlannerConfig
                ) -> tuple[LaneChangeChoice | None, WarmStart | None]:
        """(previous, warm) for the GA of a plan of ``curves`` curves: a warm start where the
        previous plan has as many curves ahead (what is left of them is a plan of that kind);
        otherwise its end point only seeds a cold GA (it says little: a single curve from a
        state on P1 ends 15-40 % beyond the P2 of P1 + P2)."""
        if self.choice is None or self.curves != curves:
            return self.choice, None
        return None, WarmStart.near(self.choice.x23_m, self.choice.lam, config)
