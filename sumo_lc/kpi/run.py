"""KPIs of one run, computed from its per-step records by the same code for every controller.

The records are the run's ``timeseries`` table (one row per SUMO step). Accelerations and
jerks are taken from where SUMO has the ego's centre of mass (``sumo_ego_x``, ``sumo_ego_y``),
differentiated numerically, so that an ego driven by our MPC and one driven by SUMO's own
models are measured the same way. Comfort figures are also given the way UN R79 measures
them: lateral acceleration through a 4th-order Butterworth low-pass at 0.5 Hz, jerk as a
500 ms moving average.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from sumo_lc.kpi.filters import butter_lowpass_sos, sosfilt_from_rest

R79_CUTOFF_HZ = 0.5
R79_JERK_WINDOW_S = 0.5
LANE_CENTRE_TOLERANCE_M = 0.1
"""The ego has reached the target lane once its CoM stays within this of the lane centre."""


@dataclasses.dataclass(frozen=True)
class Kinematics:
    """Tangential and normal acceleration and jerk along a sampled planar path (SI units)."""

    speed_mps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    jerk_x_mps3: np.ndarray
    jerk_y_mps3: np.ndarray


def kinematics_from_positions(t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> Kinematics:
    """Speed, tangential/normal acceleration and their rates from positions over time.

    v = dr/dt, a = dv/dt (second-order central differences); a_x = a . v/|v|,
    a_y = (v x a)/|v| (positive to the left of the motion).
    """
    if t_s.size < 3:
        nan = np.full(t_s.size, np.nan)
        return Kinematics(nan, nan, nan, nan, nan)
    vx, vy = np.gradient(x_m, t_s), np.gradient(y_m, t_s)
    accx, accy = np.gradient(vx, t_s), np.gradient(vy, t_s)
    speed = np.hypot(vx, vy)
    safe = np.where(speed > 1e-6, speed, np.inf)
    ax = (accx * vx + accy * vy) / safe
    ay = (vx * accy - vy * accx) / safe
    return Kinematics(speed, ax, ay, np.gradient(ax, t_s), np.gradient(ay, t_s))


def r79_lateral_acceleration(t_s: np.ndarray, ay_mps2: np.ndarray) -> np.ndarray:
    """Lateral acceleration through a causal 4th-order Butterworth low-pass at 0.5 Hz (R79)."""
    if t_s.size < 2:
        return ay_mps2.copy()
    fs = 1.0 / float(np.median(np.diff(t_s)))
    sos = butter_lowpass_sos(4, R79_CUTOFF_HZ, fs)
    # start the filter at rest on the first value so that it does not ring from zero
    out = sosfilt_from_rest(sos, ay_mps2 - ay_mps2[0])
    return out + ay_mps2[0]


def moving_average(t_s: np.ndarray, values: np.ndarray, window_s: float) -> np.ndarray:
    """Trailing moving average over ``window_s`` (R79's 500 ms jerk window)."""
    if t_s.size < 2:
        return values.copy()
    n = max(1, round(window_s / float(np.median(np.diff(t_s)))))
    kernel = np.ones(n) / n
    padded = np.concatenate([np.full(n - 1, values[0]), values])
    return np.convolve(padded, kernel, mode="valid")


def max_abs(values: np.ndarray) -> float:
    """Largest |value| among the finite ones (NaN if none)."""
    finite = values[np.isfinite(values)]
    return float(np.abs(finite).max()) if finite.size else math.nan


def _min(values: np.ndarray) -> float:
    v = values[~np.isnan(values)]
    return float(v.min()) if v.size else math.inf


def _rms(values: np.ndarray) -> float:
    v = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(v**2))) if v.size else math.nan


def lane_change_window(
    t_s: np.ndarray, target_offset_m: np.ndarray, start_index: int | None,
    tolerance_m: float = LANE_CENTRE_TOLERANCE_M,
) -> tuple[float, float]:
    """(start, end) of the lane change [s]; NaN where it did not start or end.

    It starts at ``start_index`` (the trigger for a planned change; for SUMO's own models,
    where the ego first leaves its lane centre) and ends at the first time after which the
    ego's CoM stays within ``tolerance_m`` of the target-lane centre to the end of the run.
    """
    if start_index is None:
        return math.nan, math.nan
    inside = np.abs(target_offset_m) <= tolerance_m
    inside[:start_index] = False
    if not inside[-1]:
        return float(t_s[start_index]), math.nan
    outside = np.flatnonzero(~inside)
    end = int(outside[-1]) + 1 if outside.size else start_index
    return float(t_s[start_index]), float(t_s[end])


@dataclasses.dataclass(frozen=True)
class RunKpis:
    """The KPIs of one run (SI units in every name). NaN where a figure does not apply."""

    scenario: str
    seed: int
    controller: str
    outcome: str
    collision_partner: str
    outcome_detail: str
    """Why the run ended so, in one line (the planner's reason for infeasible_plan, the
    collision partner, ...); empty for completed."""
    lane_change_start_s: float
    lane_change_end_s: float
    lane_change_duration_s: float
    planned_lane_change_duration_s: float
    lane_change_distance_m: float
    max_abs_ay_mps2: float
    max_abs_ax_mps2: float
    max_abs_ay_r79_mps2: float
    max_abs_lateral_jerk_mps3: float
    max_abs_longitudinal_jerk_mps3: float
    max_abs_lateral_jerk_r79_mps3: float
    rms_lateral_error_m: float
    max_lateral_error_m: float
    rms_speed_error_mps: float
    min_ttc_leader_s: float
    min_gap_m: float
    min_ttc_target_lane_s: float
    min_time_headway_s: float
    max_drac_mps2: float
    pet_s: float
    ssm_min_ttc_s: float
    ssm_conflicts: int
    max_pose_discrepancy_m: float
    mpc_solve_time_median_s: float
    mpc_solve_time_p99_s: float
    mpc_solve_time_max_s: float
    mpc_fallbacks: int
    plan_time_s: float
    simulated_time_s: float
    loop_wall_time_s: float
    wall_time_s: float
    real_time_factor: float
    """Simulated seconds per wall second of the control loop (start-up and warm-up aside:
    those are in ``wall_time_s``)."""

    def to_row(self) -> dict[str, float | int | str]:
        """The KPIs as one flat row (column names as the field names)."""
        return dataclasses.asdict(self)

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame([self.to_row()])


WALL_CLOCK_FIELDS = ("mpc_solve_time_median_s", "mpc_solve_time_p99_s", "mpc_solve_time_max_s",
                     "plan_time_s", "loop_wall_time_s", "wall_time_s", "real_time_factor")
"""Fields that measure the machine, not the simulation: they differ between identical runs."""


@dataclasses.dataclass(frozen=True)
class RunFacts:
    """What the loop knows about a run beyond its per-step table."""

    scenario: str
    seed: int
    controller: str
    outcome: str
    collision_partner: str
    outcome_detail: str
    trigger_time_s: float
    """When the controller committed to the lane change [s]; NaN: never, or unknown
    (SUMO's models), then the change starts where the ego first leaves its lane centre."""
    planned_duration_s: float
    pet_s: float
    ssm_min_ttc_s: float
    ssm_conflicts: int
    plan_time_s: float
    loop_wall_time_s: float
    wall_time_s: float


def compute_run_kpis(ts: pd.DataFrame, facts: RunFacts) -> RunKpis:
    """All KPIs of a run from its ``timeseries`` and the loop's :class:`RunFacts`."""
    t = ts["time"].to_numpy(float)
    kin = kinematics_from_positions(t, ts["road_x"].to_numpy(float),
                                    ts["road_y"].to_numpy(float))
    start_index = (None if math.isnan(facts.trigger_time_s)
                   else int(np.searchsorted(t, facts.trigger_time_s - 1e-9)))
    if start_index is None:
        # SUMO's own models: the change starts where the ego first leaves its lane centre
        moved = np.flatnonzero(np.abs(ts["ego_lane_offset"].to_numpy(float))
                               > LANE_CENTRE_TOLERANCE_M)
        start_index = int(moved[0]) if moved.size else None
    start, end = lane_change_window(t, ts["target_lane_offset"].to_numpy(float), start_index)
    if math.isnan(end):
        distance = math.nan
    else:
        road_x = ts["road_x"].to_numpy(float)
        distance = float(np.interp(end, t, road_x) - np.interp(start, t, road_x))
    ay_r79 = r79_lateral_acceleration(t, np.nan_to_num(kin.ay_mps2))
    jerk_r79 = moving_average(t, np.nan_to_num(kin.jerk_y_mps3), R79_JERK_WINDOW_S)
    solve = ts["solve_time_s"].to_numpy(float)
    solve = solve[np.isfinite(solve)]
    sim_time = float(t[-1] - t[0]) if t.size else 0.0
    return RunKpis(
        scenario=facts.scenario,
        seed=facts.seed,
        controller=facts.controller,
        outcome=facts.outcome,
        collision_partner=facts.collision_partner,
        outcome_detail=facts.outcome_detail,
        lane_change_start_s=start,
        lane_change_end_s=end,
        lane_change_duration_s=end - start,
        planned_lane_change_duration_s=facts.planned_duration_s,
        lane_change_distance_m=distance,
        max_abs_ay_mps2=max_abs(kin.ay_mps2),
        max_abs_ax_mps2=max_abs(kin.ax_mps2),
        max_abs_ay_r79_mps2=max_abs(ay_r79),
        max_abs_lateral_jerk_mps3=max_abs(kin.jerk_y_mps3),
        max_abs_longitudinal_jerk_mps3=max_abs(kin.jerk_x_mps3),
        max_abs_lateral_jerk_r79_mps3=max_abs(jerk_r79),
        rms_lateral_error_m=_rms(ts["lateral_error"].to_numpy(float)),
        max_lateral_error_m=max_abs(ts["lateral_error"].to_numpy(float)),
        rms_speed_error_mps=_rms(ts["speed_error"].to_numpy(float)),
        min_ttc_leader_s=_min(ts["ttc_leader"].to_numpy(float)),
        min_gap_m=_min(ts["gap_to_leader"].to_numpy(float)),
        min_ttc_target_lane_s=_min(np.fmin(ts["ttc_target_leader"].to_numpy(float),
                                           ts["ttc_target_follower"].to_numpy(float))),
        min_time_headway_s=_min(ts["time_headway"].to_numpy(float)),
        max_drac_mps2=max_abs(ts["drac"].to_numpy(float)),
        pet_s=facts.pet_s,
        ssm_min_ttc_s=facts.ssm_min_ttc_s,
        ssm_conflicts=facts.ssm_conflicts,
        max_pose_discrepancy_m=max_abs(ts["pose_discrepancy"].to_numpy(float)),
        mpc_solve_time_median_s=float(np.median(solve)) if solve.size else math.nan,
        mpc_solve_time_p99_s=float(np.percentile(solve, 99)) if solve.size else math.nan,
        mpc_solve_time_max_s=float(solve.max()) if solve.size else math.nan,
        mpc_fallbacks=int(ts["fallback"].fillna(False).astype(bool).sum()),
        plan_time_s=facts.plan_time_s,
        simulated_time_s=sim_time,
        loop_wall_time_s=facts.loop_wall_time_s,
        wall_time_s=facts.wall_time_s,
        real_time_factor=(sim_time / facts.loop_wall_time_s if facts.loop_wall_time_s > 0
                          else math.nan),
    )
