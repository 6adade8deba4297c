"""KPIs of a closed loop without SUMO (``sumo-lc track``): tracking errors, bounds, solve times,
limit violations.

Motion KPIs share their definition (and names) with the co-simulation's, :mod:`sumo_lc.kpi.run`;
the limit violations (:mod:`sumo_lc.kpi.limits`) share its names.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from sumo_lc.control.config import MpcConfig
from sumo_lc.kpi.limits import NO_LIMITS, MotionLimits, motion_excess
from sumo_lc.kpi.run import kinematics_from_positions, max_abs, qp_failures


@dataclasses.dataclass(frozen=True)
class TrackingKpis:
    """Summary of one closed loop (SI units); the limit violations (``*_excess_*``) are NaN
    when :func:`compute_kpis` was given no limits."""

    rms_lateral_error_m: float
    max_lateral_error_m: float
    rms_speed_error_mps: float
    max_abs_ay_mps2: float
    max_abs_ax_mps2: float
    max_abs_lateral_jerk_mps3: float
    ax_excess_time_s: float
    """How long the plant's |a_x| (``ego_ax``) exceeded ``planner.ax_max``."""
    ax_excess_max_mps2: float
    ay_excess_time_s: float
    """How long the plant's |a_y| (``ego_ay``) exceeded min(mu g, ``planner.ay_max``)."""
    ay_excess_max_mps2: float
    speed_excess_time_s: float
    """How long the plant's speed (``ego_speed``) exceeded ``planner.v_max``."""
    speed_excess_max_mps: float
    plan_ax_excess_time_s: float
    """The same six for the reference (``ref_ax``, ``ref_ay``, ``ref_speed``)."""
    plan_ax_excess_max_mps2: float
    plan_ay_excess_time_s: float
    plan_ay_excess_max_mps2: float
    plan_speed_excess_time_s: float
    plan_speed_excess_max_mps: float
    bound_violations: int
    """Steps whose command or command increment leaves the MpcConfig bounds."""
    mpc_fallbacks: int
    mpc_qp_failures: int
    """Steps whose QP the solver did not solve (``qp_status`` other than ``solved``; see
    :func:`qp_failures`)."""
    mpc_solve_time_median_s: float
    mpc_solve_time_p99_s: float
    mpc_solve_time_max_s: float

    def to_frame(self) -> pd.DataFrame:
        """The KPIs as a one-row table."""
        return pd.DataFrame([dataclasses.asdict(self)])


def compute_kpis(timeseries: pd.DataFrame, config: MpcConfig,
                 limits: MotionLimits | None = None) -> TrackingKpis:
    """KPIs of a closed loop's table (:data:`sumo_lc.control.tracking.TIMESERIES_COLUMNS`);
    bounds are those of ``config``, limit violations against ``limits`` (the planner's,
    :meth:`MotionLimits.of_planner`; NaN without).

    Accelerations and jerk come from the positions, by the same function and with the same
    names as the co-simulation's (:func:`sumo_lc.kpi.run.kinematics_from_positions`), and so
    do the limit violations of the driven motion: one definition for ``track`` and ``run``.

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
    if limits is None:
        driven = planned = NO_LIMITS
    else:
        driven = motion_excess(t, motion.ax_mps2, motion.ay_mps2, motion.speed_mps, limits)
        planned = motion_excess(t, ts["ref_ax"].to_numpy(float), ts["ref_ay"].to_numpy(float),
                                ts["ref_speed"].to_numpy(float), limits)
    return TrackingKpis(
        rms_lateral_error_m=float(np.sqrt(np.mean(lat**2))),
        max_lateral_error_m=float(np.max(np.abs(lat))),
        rms_speed_error_mps=float(np.sqrt(np.mean(dv**2))),
        max_abs_ay_mps2=max_abs(motion.ay_mps2),
        max_abs_ax_mps2=max_abs(motion.ax_mps2),
        max_abs_lateral_jerk_mps3=max_abs(motion.jerk_y_mps3),
        **driven.kpi_fields(),
        **planned.kpi_fields("plan_"),
        bound_violations=int(np.count_nonzero(bad)),
        mpc_fallbacks=int(ts["fallback"].astype(bool).sum()),  # as the co-simulation counts
        mpc_qp_failures=qp_failures(ts),
        mpc_solve_time_median_s=float(np.median(solve)),
        mpc_solve_time_p99_s=float(np.percentile(solve, 99)),
        mpc_solve_time_max_s=float(np.max(solve)),
    )
