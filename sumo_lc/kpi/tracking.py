"""KPIs of a closed loop without SUMO (``sumo-lc track``): tracking errors, bounds, solve times.

Motion KPIs share their definition (and names) with the co-simulation's, :mod:`sumo_lc.kpi.run`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from sumo_lc.control.config import MpcConfig
from sumo_lc.kpi.run import kinematics_from_positions, max_abs


@dataclasses.dataclass(frozen=True)
class TrackingKpis:
    """Summary of one closed loop (SI units)."""

    rms_lateral_error_m: float
    max_lateral_error_m: float
    rms_speed_error_mps: float
    max_abs_ay_mps2: float
    max_abs_ax_mps2: float
    max_abs_lateral_jerk_mps3: float
    bound_violations: int
    """Steps whose command or command increment leaves the MpcConfig bounds."""
    mpc_fallbacks: int
    mpc_solve_time_median_s: float
    mpc_solve_time_p99_s: float
    mpc_solve_time_max_s: float

    def to_frame(self) -> pd.DataFrame:
        """The KPIs as a one-row table."""
        return pd.DataFrame([dataclasses.asdict(self)])



def compute_kpis(timeseries: pd.DataFrame, config: MpcConfig) -> TrackingKpis:
    """KPIs of a closed loop's table (:data:`sumo_lc.control.tracking.TIMESERIES_COLUMNS`);
    bounds are those of ``config``.

    Accelerations and jerk come from the positions, by the same function and with the same
    names as the co-simulation's (:func:`sumo_lc.kpi.run.kinematics_from_positions`).

    Command increments are taken against the previous row's command, the first one against
    the initial actual actuator state (clipped to the bounds), as the controller does.
    """
    ts = timeseries
    t = ts["time"].to_numpy(float)
    lat = ts["lateral_error"].to_numpy(float)
    dv = ts["speed_error"].to_numpy(float)
    motion = kinematics_from_positions(t, ts["ego_x"].to_numpy(float),
                                       ts["ego_y"].to_numpy(float))
    steer = ts["steering"].to_numpy(float)
    acc = ts["accel_cmd"].to_numpy(float)
    lim = config.max_steering_angle
    steer0 = float(np.clip(ts["ego_steering"].iloc[0], -lim, lim))
    acc0 = float(np.clip(ts["ego_accel"].iloc[0], config.min_accel, config.max_accel))
    tol = 1e-6
    d_steer = np.diff(steer, prepend=steer0)
    d_acc = np.diff(acc, prepend=acc0)
    bad = (
        (np.abs(steer) > config.max_steering_angle + tol)
        | (acc < config.min_accel - tol)
        | (acc > config.max_accel + tol)
        | (np.abs(d_steer) > config.max_steering_increment_rad + tol)
        | (np.abs(d_acc) > config.max_accel_increment_mps2 + tol)
    )
    solve = ts["solve_time_s"].to_numpy(float)
    return TrackingKpis(
        rms_lateral_error_m=float(np.sqrt(np.mean(lat**2))),
        max_lateral_error_m=float(np.max(np.abs(lat))),
        rms_speed_error_mps=float(np.sqrt(np.mean(dv**2))),
        max_abs_ay_mps2=max_abs(motion.ay_mps2),
        max_abs_ax_mps2=max_abs(motion.ax_mps2),
        max_abs_lateral_jerk_mps3=max_abs(motion.jerk_y_mps3),
        bound_violations=int(np.count_nonzero(bad)),
        mpc_fallbacks=int(ts["fallback"].astype(bool).sum()),  # as the co-simulation counts
        mpc_solve_time_median_s=float(np.median(solve)),
        mpc_solve_time_p99_s=float(np.percentile(solve, 99)),
        mpc_solve_time_max_s=float(np.max(solve)),
    )
