"""The cancel manoeuvre: a quintic-in-time lateral return from a state to a lane's centre.

A cancelled change must go back to the origin lane's centre from wherever the reference is,
continuing it. The Bezier lane-change curve from a state cannot: while the path still turns
towards the target lane (all of P1, k0 >= 0) a cubic whose heading points away from y = 0
starts with negative curvature (:mod:`sumo_lc.planning.replan`), so no curvature-continuous
Bezier return exists there. The classic polynomial return does (Werling et al. 2010): in the
road frame, with the start's lateral position, velocity and acceleration

    y(0) = y0,  y'(0) = v sin h0,  y''(0) = a sin h0 + v^2 k0 cos h0,
    y(T) = Y,   y'(T) = y''(T) = 0,

y(t) is the quintic through these six conditions, and the longitudinal velocity
u(t) = u0 + u0' t (1 - t / (2 T)) (u0 = v cos h0, u0' = a cos h0 - v^2 k0 sin h0) eases the
start's longitudinal acceleration to zero. Position, heading, curvature, speed and a_x are then
continuous at the start (exactly: the derivatives are the start's), and the curve ends on
y = Y straight. T is the shortest on a 0.1 s grid from :data:`MIN_DURATION_S` whose peak
|a_y| and |a_x| stay within the planner's limits. Pure functions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.replan import StartState
from sumo_lc.planning.trajectory import Trajectory

MIN_DURATION_S = 1.0
MAX_DURATION_S = 10.0
_DURATION_STEP_S = 0.1
_CHECK_SAMPLES = 201
_MARGIN = 0.99


@dataclasses.dataclass(frozen=True)
class LateralReturn:
    """A quintic lateral move from ``start`` to y = ``target_y_m`` in ``duration_s``, in the
    frame of :mod:`~sumo_lc.planning.replan` (x from the start, y the road frame's)."""

    start: StartState
    target_y_m: float
    duration_s: float

    @property
    def manoeuvre_time_s(self) -> float:
        return self.duration_s

    collision_avoidance_time_s = 0.0
    """A return has no collision-avoidance curve (for the closed loop's bookkeeping)."""

    def sample(self, dt_s: float, tail_s: float = 0.0) -> Trajectory:
        """The move at 0, dt, 2 dt, ... then ``tail_s`` straight on at its final speed."""
        n = math.floor((self.duration_s + tail_s) / dt_s + 1e-9) + 1
        return _evaluate(self.start, self.target_y_m, self.duration_s, np.arange(n) * dt_s)


def _coefficients(start: StartState, target_y_m: float, big_t: float) -> np.ndarray:
    """c0..c5 of y(t) = sum c_i t^i meeting the six boundary conditions."""
    v, h, k, a = start.speed_mps, start.heading_rad, start.curvature_1pm, start.accel_mps2
    y0, yd0 = start.y_m, v * math.sin(h)
    ydd0 = a * math.sin(h) + v * v * k * math.cos(h)
    t = big_t
    m = np.array([[t**3, t**4, t**5], [3 * t**2, 4 * t**3, 5 * t**4],
                  [6 * t, 12 * t**2, 20 * t**3]])
    rhs = np.array([target_y_m - (y0 + yd0 * t + 0.5 * ydd0 * t * t),
                    -(yd0 + ydd0 * t), -ydd0])
    return np.concatenate([[y0, yd0, 0.5 * ydd0], np.linalg.solve(m, rhs)])


def _evaluate(start: StartState, target_y_m: float, big_t: float,
              times: np.ndarray) -> Trajectory:
    c = _coefficients(start, target_y_m, big_t)
    v, h, k, a = start.speed_mps, start.heading_rad, start.curvature_1pm, start.accel_mps2
    u0, ud0 = v * math.cos(h), a * math.cos(h) - v * v * k * math.sin(h)
    tc = np.minimum(times, big_t)
    inside = times <= big_t
    powers = tc[:, None] ** np.arange(6)
    y = powers @ c
    yd = np.where(inside, powers[:, :5] @ (c[1:] * np.arange(1, 6)), 0.0)
    ydd = np.where(inside, powers[:, :4] @ (c[2:] * np.array([2, 6, 12, 20])), 0.0)
    u = u0 + ud0 * tc * (1.0 - tc / (2.0 * big_t))
    ud = np.where(inside, ud0 * (1.0 - tc / big_t), 0.0)
    x = u0 * tc + ud0 * (tc**2 / 2.0 - tc**3 / (6.0 * big_t)) + u * (times - tc)
    speed = np.hypot(u, yd)
    curvature = (u * ydd - ud * yd) / speed**3
    return Trajectory(time_s=times, x_m=x, y_m=y, heading_rad=np.arctan2(yd, u),
                      curvature_1pm=curvature, speed_mps=speed,
                      ax_mps2=(u * ud + yd * ydd) / speed, ay_mps2=curvature * speed**2)


def lateral_return(start: StartState, target_y_m: float, config: PlannerConfig) -> LateralReturn:
    """The shortest quintic return from ``start`` to y = ``target_y_m`` within the planner's
    |a_y| (min(mu g, ay_max)) and |a_x| limits; :class:`InfeasiblePlanError` if none up to
    :data:`MAX_DURATION_S` (or the start is too slow to move sideways)."""
    if not start.speed_mps > config.v_min:
        raise InfeasiblePlanError(
            "return speed", f"v0 = {start.speed_mps:.2f} m/s not above planner.v_min")
    ay_max, ax_max = config.lateral_accel_limit_mps2, config.ax_max
    for big_t in np.arange(MIN_DURATION_S, MAX_DURATION_S + 1e-9, _DURATION_STEP_S):
        check = _evaluate(start, target_y_m, float(big_t),
                          np.linspace(0.0, float(big_t), _CHECK_SAMPLES))
        # a 1 % margin on the check grid keeps the peaks between its samples within the limits
        if (np.abs(check.ay_mps2).max() <= _MARGIN * ay_max
                and np.abs(check.ax_mps2).max() <= max(_MARGIN * ax_max, abs(start.accel_mps2))
                and check.speed_mps.min() > 0.0):
            return LateralReturn(start, target_y_m, float(big_t))
    raise InfeasiblePlanError(
        "Eq. 30 on the return", f"no return to y = {target_y_m:g} m within {MAX_DURATION_S:g} s "
        f"keeps |a_y| <= {ay_max:g} m/s^2 from y0 = {start.y_m:.2f} m at {start.speed_mps:.1f} m/s")
