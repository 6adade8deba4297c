"""Full-state conversion between network (Cartesian) states and a lane's Frenet frame.

A Cartesian state is a point moving along its path: position, heading, speed, tangential
acceleration and path curvature. Its Frenet state relative to a lane (see
:mod:`sumo_lc.geometry.lanes`) is the arc length ``s`` of its foot on the centre line and its
derivatives in time, and the offset ``d`` with its derivatives in ``s``
(d' = dd/ds, d'' = d^2d/ds^2), the parametrisation of Werling et al. (2010), which CommonRoad's
reactive planner also converts its states with. With ``kappa_r``, ``theta_r`` the centre line's
curvature and heading at s and ``dtheta = theta - theta_r``:

    d'      = (1 - kappa_r d) tan(dtheta)
    s_dot   = v cos(dtheta) / (1 - kappa_r d)
    d''     = -(kappa_r' d + kappa_r d') tan(dtheta)
              + (1 - kappa_r d) / cos^2(dtheta) * (kappa (1 - kappa_r d) / cos(dtheta) - kappa_r)
    s_ddot  = (a cos(dtheta) - s_dot^2 (d' dtheta' - (kappa_r' d + kappa_r d')))
              / (1 - kappa_r d),   dtheta' = (1 - kappa_r d) kappa / cos(dtheta) - kappa_r

and the inverse in :func:`to_cartesian`. Valid while the state moves forward along the lane
(|dtheta| < pi/2) on the near side of the centre of curvature (1 - kappa_r d > 0); outside
that a :class:`~sumo_lc.geometry.lanes.LaneDomainError` is raised. Everything broadcasts
over arrays (a whole trajectory at once).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sumo_lc.geometry.frames import RoadFrame, wrap_angle
from sumo_lc.geometry.lanes import ArrayLike, Lane, LaneDomainError, StraightLane


@dataclasses.dataclass(frozen=True)
class CartesianState:
    """A (CoM) state in network coordinates; fields are scalars or same-shape arrays.

    Attributes:
        x_m, y_m: position [m].
        yaw_rad: direction of motion, CCW from +x [rad].
        speed_mps: speed along the path [m/s].
        accel_mps2: tangential acceleration (dv/dt) [m/s^2].
        curvature_1pm: signed curvature of the path (positive turning left) [1/m].
    """

    x_m: ArrayLike
    y_m: ArrayLike
    yaw_rad: ArrayLike
    speed_mps: ArrayLike
    accel_mps2: ArrayLike
    curvature_1pm: ArrayLike

    @property
    def lateral_accel_mps2(self) -> np.ndarray:
        """Centripetal acceleration v^2 kappa (positive to the left) [m/s^2]."""
        return np.asarray(self.speed_mps) ** 2 * np.asarray(self.curvature_1pm)


@dataclasses.dataclass(frozen=True)
class FrenetState:
    """A state in a lane's Frenet frame; fields are scalars or same-shape arrays.

    Attributes:
        s_m: arc length of the foot point on the centre line [m].
        s_dot_mps, s_ddot_mps2: its first and second time derivatives [m/s, m/s^2].
        d_m: offset to the left of the centre line [m].
        d_prime: dd/ds [-].
        d_pprime_1pm: d^2d/ds^2 [1/m].
    """

    s_m: ArrayLike
    s_dot_mps: ArrayLike
    s_ddot_mps2: ArrayLike
    d_m: ArrayLike
    d_prime: ArrayLike
    d_pprime_1pm: ArrayLike

    @property
    def d_dot_mps(self) -> np.ndarray:
        """Lateral speed dd/dt = d' s_dot [m/s]."""
        return np.asarray(self.d_prime) * np.asarray(self.s_dot_mps)

    @property
    def d_ddot_mps2(self) -> np.ndarray:
        """Lateral acceleration in the frame, d^2d/dt^2 = d'' s_dot^2 + d' s_ddot [m/s^2]."""
        return (np.asarray(self.d_pprime_1pm) * np.asarray(self.s_dot_mps) ** 2
                + np.asarray(self.d_prime) * np.asarray(self.s_ddot_mps2))


def to_frenet(lane: Lane, state: CartesianState) -> FrenetState:
    """The Frenet state of ``state`` relative to ``lane`` (module docstring's equations)."""
    xy = np.stack(np.broadcast_arrays(np.asarray(state.x_m, dtype=float),
                                      np.asarray(state.y_m, dtype=float)), -1)
    sd = lane.local_coordinates(xy)
    s, d = sd[..., 0], sd[..., 1]
    ref = lane.centre_line_at(s)
    kr, dkr = ref.curvature_1pm, ref.curvature_rate_1pm2
    dtheta = wrap_angle(np.asarray(state.yaw_rad, dtype=float) - ref.heading_rad)
    cos_dt = np.cos(dtheta)
    if np.any(cos_dt <= 0.0):
        raise LaneDomainError("a state moves backwards or across the lane (|yaw - lane "
                              "heading| >= pi/2): no Frenet state")
    tan_dt = np.tan(dtheta)
    one_m = 1.0 - kr * d
    v, a = np.asarray(state.speed_mps, dtype=float), np.asarray(state.accel_mps2, dtype=float)
    kappa = np.asarray(state.curvature_1pm, dtype=float)
    d_prime = one_m * tan_dt
    krd_prime = dkr * d + kr * d_prime
    d_pprime = (-krd_prime * tan_dt
                + one_m / cos_dt**2 * (kappa * one_m / cos_dt - kr))
    s_dot = v * cos_dt / one_m
    dtheta_prime = one_m / cos_dt * kappa - kr
    s_ddot = (a * cos_dt - s_dot**2 * (d_prime * dtheta_prime - krd_prime)) / one_m
    return FrenetState(s, s_dot, s_ddot, d, d_prime, d_pprime)


def to_cartesian(lane: Lane, state: FrenetState) -> CartesianState:
    """The network state of a Frenet state on ``lane`` (inverse of :func:`to_frenet`)."""
    s = np.asarray(state.s_m, dtype=float)
    d = np.asarray(state.d_m, dtype=float)
    ref = lane.centre_line_at(s)
    kr, dkr, theta_r = ref.curvature_1pm, ref.curvature_rate_1pm2, ref.heading_rad
    one_m = 1.0 - kr * d
    if np.any(one_m <= 0.0):
        raise LaneDomainError("an offset d reaches past the lane's centre of curvature")
    x = ref.x_m - np.sin(theta_r) * d
    y = ref.y_m + np.cos(theta_r) * d
    d_prime = np.asarray(state.d_prime, dtype=float)
    d_pprime = np.asarray(state.d_pprime_1pm, dtype=float)
    s_dot = np.asarray(state.s_dot_mps, dtype=float)
    s_ddot = np.asarray(state.s_ddot_mps2, dtype=float)
    dtheta = np.arctan2(d_prime, one_m)
    cos_dt, tan_dt = np.cos(dtheta), d_prime / one_m
    krd_prime = dkr * d + kr * d_prime
    kappa = (((d_pprime + krd_prime * tan_dt) * cos_dt**2) / one_m + kr) * cos_dt / one_m
    v = np.hypot(one_m * s_dot, d_prime * s_dot)
    dtheta_prime = one_m / cos_dt * kappa - kr
    a = s_ddot * one_m / cos_dt + s_dot**2 / cos_dt * (d_prime * dtheta_prime - krd_prime)
    return CartesianState(x, y, wrap_angle(theta_r + dtheta), v, a, kappa)


def map_between(source: Lane, target: Lane, state: CartesianState,
                s_shift_m: float = 0.0, d_shift_m: float = 0.0) -> CartesianState:
    """``state``, given relative to lane ``source``, carried to the same Frenet state on
    ``target`` with s shifted by ``s_shift_m`` and d by ``d_shift_m`` (s_dot, s_ddot, d' and
    d'' kept)."""
    f = to_frenet(source, state)
    shifted = dataclasses.replace(f, s_m=np.asarray(f.s_m, dtype=float) + s_shift_m,
                                  d_m=np.asarray(f.d_m, dtype=float) + d_shift_m)
    return to_cartesian(target, shifted)


PLANNING_FRAME = StraightLane(RoadFrame(0.0, 0.0, 0.0), width_m=1.0)
"""The straight frame plans are made in, as a lane: s = x, d = y (no ends)."""


def mirrored(state: CartesianState) -> CartesianState:
    """``state`` reflected across its frame's x axis: y, yaw and curvature negated (a state
    of a mirrored frame, y to the right and yaw clockwise, in the unmirrored one, and back)."""
    return CartesianState(state.x_m, -np.asarray(state.y_m, dtype=float),
                          -np.asarray(state.yaw_rad, dtype=float), state.speed_mps,
                          state.accel_mps2, -np.asarray(state.curvature_1pm, dtype=float))


def lay_along(lane: Lane, plan: CartesianState, origin_s_m: float,
              origin_d_m: float = 0.0, side: int = 1) -> CartesianState:
    """A plan made in a straight frame (x along the origin lane, y to its left, as
    docs/METHOD.md's ego frame; y to its right and yaw clockwise for ``side`` = -1, the
    mirrored frame of a change to the right) laid along ``lane`` with its origin at
    (``origin_s_m``, ``origin_d_m``): plan point (x, y) goes to (s, d) = (origin_s + x,
    origin_d + side y), and its heading, speed, acceleration and curvature are those of the
    same Frenet state on the lane (:func:`to_cartesian`; for ``side`` = -1 the plan's
    heading and curvature mirrored first). So the plan's x-speed is the speed of its foot
    point along the lane's centre line, and its curvature adds to the lane's in the plan's
    frame: lane keeping in the plan (y, heading and curvature 0) is lane keeping on the
    lane, with a_y = v^2 kappa_lane. On a straight lane whose frame is the planning frame's
    image this is a rigid transform. The result is in network coordinates (unmirrored)."""
    if side == -1:
        plan = mirrored(plan)
    elif side != 1:
        raise ValueError(f"side {side!r}: expected 1 (left) or -1 (right)")
    return map_between(PLANNING_FRAME, lane, plan, origin_s_m, origin_d_m)


def read_along(lane: Lane, state: CartesianState, origin_s_m: float,
               origin_d_m: float = 0.0, side: int = 1) -> CartesianState:
    """The inverse of :func:`lay_along`: a network state as the plan state in the straight
    frame (mirrored for ``side`` = -1) whose laying along ``lane`` it is."""
    plan = map_between(lane, PLANNING_FRAME, state, -origin_s_m, -origin_d_m)
    return mirrored(plan) if side == -1 else plan


@dataclasses.dataclass(frozen=True)
class LateralAccel:
    """A state's lateral acceleration, split into the road's part and the manoeuvre's.

    Attributes:
        total_mps2: v^2 kappa of the vehicle's path (positive to the left) [m/s^2].
        road_mps2: what keeping the same offset d at the same speed would take: v^2 times
            the curvature of the lane's parallel at d, kappa_r / (1 - kappa_r d) [m/s^2].
        manoeuvre_mps2: the difference, the manoeuvre's own part [m/s^2].
    """

    total_mps2: np.ndarray
    road_mps2: np.ndarray
    manoeuvre_mps2: np.ndarray


def lateral_accel_parts(lane: Lane, state: CartesianState) -> LateralAccel:
    """The lateral acceleration of ``state`` and its road and manoeuvre parts on ``lane``
    (on a straight lane the manoeuvre's part is all of it; lane keeping on a bend has none)."""
    xy = np.stack(np.broadcast_arrays(np.asarray(state.x_m, dtype=float),
                                      np.asarray(state.y_m, dtype=float)), -1)
    sd = lane.local_coordinates(xy)
    kr = lane.curvature_at(sd[..., 0])
    v2 = np.asarray(state.speed_mps, dtype=float) ** 2
    total = v2 * np.asarray(state.curvature_1pm, dtype=float)
    road = v2 * kr / (1.0 - kr * sd[..., 1])
    return LateralAccel(total, road, total - road)
