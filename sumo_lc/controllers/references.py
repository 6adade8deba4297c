"""References a controller hands to the MPC, in the road frame on the simulation clock.

Public helpers for writing controllers: a lane-keeping reference, and a planned manoeuvre
(made in its own frame, from t = 0 at the origin) placed where and when it starts.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sumo_lc.planning.trajectory import COLUMNS, Trajectory

_KEEP_LANE_TAU = np.linspace(0.0, 1.0, 11)  # [s] covers the MPC's 0.4 s horizon


def keep_lane_reference(time_s: float, x_m: float, speed_mps: float, accel_mps2: float,
                        speed_limit_mps: float) -> Trajectory:
    """Straight along the ego lane's centre (road frame y = 0), speed changing at ``accel``.

    Built every step while the ego keeps its lane, so straight into a row array: speed is
    linear in time (until clipped to [0, ``speed_limit_mps``]), which the MPC's linear
    interpolation follows exactly. Covers one second from ``time_s``.
    """
    tau = _KEEP_LANE_TAU
    rows = np.zeros((len(COLUMNS), tau.size))
    speed = np.clip(speed_mps + accel_mps2 * tau, 0.0, speed_limit_mps)
    rows[0] = time_s + tau
    rows[1, 0] = x_m
    rows[1, 1:] = x_m + np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(tau))
    rows[5] = speed
    rows[6, :-1] = np.diff(speed) / np.diff(tau)
    rows[6, -1] = rows[6, -2]
    return Trajectory.from_rows(rows)


def placed_at(trajectory: Trajectory, start_time_s: float, origin_x_m: float) -> Trajectory:
    """A manoeuvre planned from t = 0 at the origin, started at ``start_time_s`` from road x
    ``origin_x_m`` on the ego lane's centre line.

    Putting the origin on the centre line (not at the ego's small lateral offset) makes the
    manoeuvre end on the target lane's centre.
    """
    return dataclasses.replace(trajectory, time_s=trajectory.time_s + start_time_s,
                               x_m=trajectory.x_m + origin_x_m)
