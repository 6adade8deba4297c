"""KPIs of one run, computed from its per-step records by the same code for every controller.

The records are the run's ``timeseries`` table (one row per SUMO step). Speed, accelerations
and jerks are taken from where SUMO has the ego's centre of mass (``road_x``, ``road_y``: the
points of ``sumo_ego_x``, ``sumo_ego_y`` in the road frame), differentiated numerically, so
that an ego driven by our MPC and one driven by SUMO's own models are measured the same way;
so are the limit violations of the driven motion (:mod:`sumo_lc.kpi.limits`), those of the
plan from the reference the MPC tracked (``ref_ax``, ``ref_ay``, ``ref_speed``). Comfort
figures are also given the way UN R79 measures them: lateral acceleration through a causal
4th-order Butterworth low-pass at 0.5 Hz (:func:`r79_lateral_acceleration` says why causal),
jerk as a 500 ms moving average. The R79 figures are the headline comfort measures (the
report's main KPIs): the raw second difference of positions reads a SUMO-driven ego's
lane-change jumps as accelerations of 10-16 m/s^2 that no vehicle had.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import pandas as pd

from sumo_lc.kpi import safety
from sumo_lc.kpi.filters import butter_lowpass_sos, sosfilt_from_rest
from sumo_lc.kpi.limits import MotionLimits, motion_excess
from sumo_lc.kpi.phases import LaneChangePhases, lane_change_phases, lane_end_overruns_m

R79_CUTOFF_HZ = 0.5
R79_JERK_WINDOW_S = 0.5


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
    """Lateral acceleration through a 4th-order Butterworth low-pass at 0.5 Hz (UN R79).

    The filter is causal (one forward pass, each output from the samples up to it), not
    zero-phase: R79 limits what the vehicle does as it drives, measured on board as the
    manoeuvre happens, which a real-time filter models; a forward-backward (zero-phase) pass
    uses the samples still to come and applies the filter's gain twice: it reads another
    peak, lower on most runs. The causal filter's delay shifts the peak in time."""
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


@dataclasses.dataclass(frozen=True)
class RunKpis:
    """The KPIs of one run (SI units in every name), each computed from the recorded motion by
    the same code whatever controller drove. NaN where a figure does not apply: the manoeuvre
    KPIs (lane change, lateral acceleration and jerk, what the ego did to others) of a run
    that never crossed into the target lane, the tracking errors and the plan's limit
    violations of a run SUMO drove."""

    scenario: str
    seed: int
    controller: str
    world: str
    """The traffic world the run ran in (:class:`~sumo_lc.kpi.outcomes.World`): controllers
    are compared on a seed only within one world."""
    outcome: str
    collision_partner: str
    collision_check: str
    """Which check fired: ``overlap`` (sumo_lc's oriented rectangles, the stricter), ``sumo``
    (SUMO's own collision detection), ``both``; empty without a collision."""
    outcome_detail: str
    origin_lane: int
    """SUMO's index of the lane the change starts from (0 = rightmost)."""
    target_lane: int
    """SUMO's index of the lane it goes to (origin + 1: left, origin - 1: right)."""
    lane_choice: str
    """Why that target (:class:`~sumo_lc.controllers.lane_choice.Reason`): ``fixed``
    (``road.target_lane``), ``overtake_left``, ``keep_right``, ``only_choice``,
    ``mandatory``. The lateral KPIs are signed towards the target lane either way."""
    """Why the run ended so, in one line (the planner's reason for infeasible_plan, the
    collision partner, ...); empty for completed."""
    trigger_time_s: float
    """When the controller committed to the change (its own claim; NaN for SUMO's models)."""
    lane_change_start_s: float
    """From the motion (:mod:`sumo_lc.kpi.phases`): the ego begins the uninterrupted move
    across (lateral speed above 0.05 m/s) that takes it over the lane line."""
    lane_change_crossing_s: float
    lane_change_end_s: float
    lane_change_duration_s: float
    planned_manoeuvre_time_s: float
    """Duration of the planned manoeuvre (P1 + P2 for the Bezier plans) [s]."""
    v_max_mps: float
    """The speed limit the run was measured (and planned) against: ``planner.v_max``
    resolved against the road's limit [m/s]."""
    lane_change_distance_m: float
    lane_end_clearance_m: float
    """How near the end of the ego's own lane (an acceleration lane's) its footprint came
    while still in that lane: the least distance of its corners in the lane to the end, over
    the run (:func:`~sumo_lc.kpi.phases.lane_end_overruns_m`; negative: past it, the run
    ``off_lane_end``) [m]; NaN where the lane does not end."""
    max_abs_ay_mps2: float
    max_abs_ax_mps2: float
    max_abs_ay_r79_mps2: float
    max_abs_lateral_jerk_mps3: float
    max_abs_longitudinal_jerk_mps3: float
    max_abs_lateral_jerk_r79_mps3: float
    """UN R79: the 500 ms moving average of the derivative of the R79-filtered a_y."""
    max_abs_manoeuvre_ay_mps2: float
    """The manoeuvre's own part of the driven a_y: a_y (of the CoM's path, including the
    road's curvature, as ``max_abs_ay_mps2``) less what keeping the same offset from the
    ego lane's centre at the same speed takes, v^2 kappa_r / (1 - kappa_r d)
    (:func:`road_lateral_accel`); on a straight road the same as ``max_abs_ay_mps2``."""
    max_abs_manoeuvre_ay_r79_mps2: float
    """The same through the R79 low-pass."""
    max_abs_plan_ay_mps2: float
    """The largest |a_y| of the reference the MPC tracked during the manoeuvre (the plan
    laid along the road: the road's curvature included)."""
    max_abs_plan_manoeuvre_ay_mps2: float
    """Its manoeuvre's own part (``ref_manoeuvre_ay``: the road's part at the reference
    point taken off)."""
    ax_excess_time_s: float
    """How long the driven |a_x| (from positions, as ``max_abs_ax_mps2``) exceeded
    ``planner.ax_max`` (:mod:`sumo_lc.kpi.limits`), over the whole run."""
    ax_excess_max_mps2: float
    """By how much at most (0 if never)."""
    ay_excess_time_s: float
    """How long the driven |a_y| exceeded min(mu g, ``planner.ay_max``)."""
    ay_excess_max_mps2: float
    speed_excess_time_s: float
    """How long the driven speed exceeded ``planner.v_max``."""
    speed_excess_max_mps: float
    plan_ax_excess_time_s: float
    """The same six for the reference the MPC tracked (``ref_ax``, ``ref_ay``,
    ``ref_speed``); NaN when SUMO drove."""
    plan_ax_excess_max_mps2: float
    plan_ay_excess_time_s: float
    plan_ay_excess_max_mps2: float
    plan_speed_excess_time_s: float
    plan_speed_excess_max_mps: float
    rms_lateral_error_m: float
    max_lateral_error_m: float
    rms_speed_error_mps: float
    min_ttc_leader_s: float
    """1-D TTC to the leader while it overlaps the ego laterally (gap / closing speed)."""
    min_ttc_2d_leader_s: float
    """2-D TTC: oriented boxes extrapolated at constant velocity until they touch."""
    min_gap_m: float
    min_ttc_target_lane_s: float
    min_ttc_2d_target_lane_s: float
    min_time_gap_s: float
    """Bumper-to-bumper gap to the leader / ego speed."""
    min_time_headway_s: float
    """Front-to-front distance to the leader / ego speed."""
    max_drac_mps2: float
    max_drac_target_follower_mps2: float
    """DRAC the ego imposed on the target-lane follower (its closing speed^2 / 2 gap)."""
    max_decel_others_mps2: float
    """Strongest deceleration of any other vehicle within sensor range (the scripted leader
    aside) from the change's start to the end of the record."""
    pet_s: float
    pet_cut_off: bool
    """The target-lane follower had not reached the conflict point when recording stopped
    (``pet_s`` is then inf as a lower bound, not a measurement)."""
    ssm_min_ttc_s: float
    ssm_conflicts: int
    emergency_brakings_ego: int
    """SUMO's emergency brakings (its warnings) that involve the ego: by the ego, or by the
    vehicle that was the ego's target-lane follower at that moment."""
    emergency_brakings_all: int
    """Every emergency braking SUMO reported during the run."""
    max_pose_discrepancy_m: float
    mpc_solve_time_median_s: float
    mpc_solve_time_p99_s: float
    mpc_solve_time_max_s: float
    mpc_fallbacks: int
    mpc_qp_failures: int
    """Steps whose QP the solver did not solve (the ``qp_status`` column)."""
    plan_time_s: float
    max_decel_before_crossing_mps2: float
    """The ego's strongest deceleration before its centre crossed the lane line (the whole
    run without a crossing), from positions as ``max_abs_ax_mps2``: what keeping the lane
    cost while the change waited or was refused (0: no braking)."""
    replans: int
    """Re-plans a closed-loop controller adopted (0 for one that plans once)."""
    replan_time_median_s: float
    replan_time_p99_s: float
    """Wall time of its re-planning calls [s] (NaN: none)."""
    monitor_speed_replans: int
    monitor_cancels: int
    monitor_aborts: int
    monitor_emergency_brakes: int
    """How often its safety monitor switched to each decision (the time series' ``note``
    says when and why)."""
    monitor_vetoes: int
    """Changes planned but not started because the monitor would have cancelled them at
    once (each attempt; attempts are 0.5 s apart)."""
    wish_to_start_s: float
    """From the controller's first wish to change lane to the change's start (from the
    motion) [s] (NaN: no start, or a controller that does not say when it wished)."""
    gaps_considered: int
    gap_rechoices: int
    """Distinct target-lane gaps the controller's gap choice considered, and how often its
    choice changed (0 for a controller without one)."""
    planning_failures: int
    """Planning attempts that found no plan (a closed-loop controller keeps its lane behind
    its leader and tries again; a one-shot one ends the run ``infeasible_plan``)."""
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
                     "plan_time_s", "replan_time_median_s", "replan_time_p99_s",
                     "loop_wall_time_s", "wall_time_s", "real_time_factor")
"""Fields that measure the machine, not the simulation: they differ between identical runs."""


@dataclasses.dataclass(frozen=True)
class RunFacts:
    """What the loop knows about a run beyond its per-step table."""

    scenario: str
    seed: int
    controller: str
    world: str
    outcome: str
    collision_partner: str
    collision_check: str
    outcome_detail: str
    origin_lane: int
    target_lane: int
    lane_choice: str
    trigger_time_s: float
    planned_duration_s: float
    lane_width_m: float
    settle_time_s: float
    ego_length_m: float
    ego_width_m: float
    ego_cg_to_front_m: float
    ax_limit_mps2: float
    ay_limit_mps2: float
    speed_limit_mps: float
    """The limits the run's motion and plan are measured against (:mod:`sumo_lc.kpi.limits`):
    the planner's ax_max (Eq. 32), min(mu g, ay_max) (Eq. 30, 31) and vmax (Eq. 33)."""
    ssm_min_ttc_s: float
    ssm_conflicts: int
    emergency_brakings: tuple[EmergencyBrakingEvent, ...]
    plan_time_s: float
    loop_wall_time_s: float
    wall_time_s: float
    replans: int = 0
    replan_time_median_s: float = math.nan
    replan_time_p99_s: float = math.nan
    monitor_decisions: tuple[tuple[str, int], ...] = ()
    """``(decision, count)`` of the controller's safety monitor
    (:class:`~sumo_lc.controllers.interface.ControllerSummary`)."""
    planning_failures: int = 0
    first_wish_time_s: float = math.nan
    gaps_considered: int = 0
    gap_rechoices: int = 0
    lane_end_x_m: float = math.inf
    """Road x where the ego's own lane ends (inf: it does not)."""


def _lane_end_clearance_m(ts: pd.DataFrame, facts: RunFacts) -> float:
    """``lane_end_clearance_m`` of :class:`RunKpis` (NaN where the lane does not end, or no
    corner was ever in it)."""
    if not math.isfinite(facts.lane_end_x_m) or ts.empty:
        return math.nan
    over = lane_end_overruns_m(_col(ts, "road_x"), _col(ts, "road_y"), _col(ts, "road_yaw"),
                               facts.ego_length_m, facts.ego_width_m, facts.ego_cg_to_front_m,
                               facts.lane_end_x_m, facts.lane_width_m)
    worst = float(np.max(over)) if over.size else -math.inf
    return -worst if math.isfinite(worst) else math.nan


def qp_failures(ts: pd.DataFrame) -> int:
    """Rows whose ``qp_status`` is not ``solved`` (rows without a QP, NaN, do not count)."""
    if "qp_status" not in ts:
        return 0
    status = ts["qp_status"].dropna().astype(str)
    return int((status != "solved").sum())


def r79_lateral_jerk(t_s: np.ndarray, ay_mps2: np.ndarray) -> np.ndarray:
    """UN R79 lateral jerk [m/s^3]: filter a_y (:func:`r79_lateral_acceleration`), then
    differentiate, then take the 500 ms moving average (in that order)."""
    if t_s.size < 3:
        return np.full(t_s.size, np.nan)
    filtered = r79_lateral_acceleration(t_s, ay_mps2)
    return moving_average(t_s, np.gradient(filtered, t_s), R79_JERK_WINDOW_S)


def _col(ts: pd.DataFrame, name: str) -> np.ndarray:
    return ts[name].to_numpy(float)


def _ttc_2d(ts: pd.DataFrame, facts: RunFacts, prefix: str) -> np.ndarray:
    """Per-step 2-D TTC of the ego against the vehicle recorded under ``prefix``."""
    yaw = _col(ts, "road_yaw")
    shift = facts.ego_cg_to_front_m - 0.5 * facts.ego_length_m  # CoM to footprint centre
    return safety.ttc_2d_s(
        _col(ts, "road_x") + shift * np.cos(yaw), _col(ts, "road_y") + shift * np.sin(yaw),
        yaw, facts.ego_length_m, facts.ego_width_m, _col(ts, "ego_speed"),
        _col(ts, f"{prefix}_road_x"), _col(ts, f"{prefix}_road_y"),
        _col(ts, f"{prefix}_road_yaw"), _col(ts, f"{prefix}_length"),
        _col(ts, f"{prefix}_width"),
        _col(ts, "leader_speed") if prefix == "leader" else _col(ts, f"{prefix}_speed"))


class EmergencyBrakingEvent(Protocol):
    """An emergency braking SUMO reported (``veh_id``, ``time_s``)."""

    @property
    def veh_id(self) -> str: ...

    @property
    def time_s(self) -> float: ...


def _involving_ego(ts: pd.DataFrame, events: Sequence[EmergencyBrakingEvent]) -> int:
    """Events by the ego or by the recorded target-lane follower of that step."""
    if not events or ts.empty:
        return 0
    t = _col(ts, "time")
    follower = ts["target_follower_id"].astype(str).to_numpy()
    count = 0
    for event in events:
        k = min(int(np.searchsorted(t, event.time_s - 1e-9)), t.size - 1)
        count += event.veh_id in ("ego", follower[k])
    return count


def _max_decel(accel_mps2: np.ndarray) -> float:
    """The strongest deceleration [m/s^2] (0 if nobody braked) among finite accelerations."""
    finite = accel_mps2[np.isfinite(accel_mps2)]
    return max(0.0, -float(finite.min())) if finite.size else 0.0


def _pet(ts: pd.DataFrame, phases: LaneChangePhases) -> tuple[float, bool]:
    """PET against the target-lane follower at the crossing, and whether it was cut off."""
    if not phases.made:
        return math.nan, False
    follower = _col(ts, "target_follower_front_road_x")
    entry = phases.crossing_index
    assert entry is not None  # phases.made
    if np.isnan(follower[entry]):
        return math.inf, False  # no follower: nobody to encroach on
    ids = ts["target_follower_id"].astype(str).to_numpy()
    follower = np.where(ids == ids[entry], follower, np.nan)  # that car, not a later one
    pet = float(safety.lane_change_pet_s(_col(ts, "time"), _col(ts, "ego_rear_road_x"),
                                         follower, entry))
    return pet, math.isinf(pet)


def change_side(origin_lane: int, target_lane: int) -> int:
    """The road frame's side of a change from SUMO lane ``origin_lane`` to ``target_lane``:
    1 to the left (the target's index higher), -1 to the right (the mirrored frame)."""
    return 1 if target_lane >= origin_lane else -1


def cartesian_path(ts: pd.DataFrame, side: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Where the ego's CoM was, in a Cartesian frame of the road frame's handedness: the
    road frame (``road_x``, ``road_y``) when the road is straight (``lane_curvature`` 0
    throughout, or not recorded), where it is one; else SUMO's network coordinates
    (``sumo_ego_x``, ``sumo_ego_y``), since on a bend the road frame's (s, d) are not
    Cartesian, mirrored (y negated) for a change to the right (``side`` = -1, the road
    frame's y to the right), so that a_y is positive towards the target lane on any road."""
    if "lane_curvature" not in ts or not np.any(_col(ts, "lane_curvature")):
        return _col(ts, "road_x"), _col(ts, "road_y")
    if side == -1:
        return _col(ts, "sumo_ego_x"), -_col(ts, "sumo_ego_y")
    return _col(ts, "sumo_ego_x"), _col(ts, "sumo_ego_y")


def path_kinematics(t_s: np.ndarray, ts: pd.DataFrame, side: int = 1) -> Kinematics:
    """:func:`kinematics_from_positions` of the CoM's Cartesian path (:func:`cartesian_path`,
    of the road frame's handedness: ``side`` -1 for a change to the right).

    On a bent road the accelerations of the record's first two and last two samples are
    their inner neighbour's: the one-sided differences there read a fraction of the bend's
    v^2 kappa (half at the ends), which would start the R79 filter from a wrong value; the
    jerks follow from the mended accelerations. A straight road's path is taken as it is.
    """
    kin = kinematics_from_positions(t_s, *cartesian_path(ts, side))
    if t_s.size < 6 or "lane_curvature" not in ts or not np.any(_col(ts, "lane_curvature")):
        return kin
    ax, ay = kin.ax_mps2.copy(), kin.ay_mps2.copy()
    for values in (ax, ay):
        values[:2], values[-2:] = values[2], values[-3]
    return Kinematics(kin.speed_mps, ax, ay, np.gradient(ax, t_s), np.gradient(ay, t_s))


def road_lateral_accel(speed_mps: np.ndarray, lane_curvature_1pm: np.ndarray,
                       offset_m: np.ndarray) -> np.ndarray:
    """The road's part of a lateral acceleration: keeping offset d from a centre line of
    curvature kappa_r at speed v takes v^2 kappa_r / (1 - kappa_r d) [m/s^2]
    (:func:`sumo_lc.geometry.frenet.lateral_accel_parts`)."""
    return speed_mps**2 * lane_curvature_1pm / (1.0 - lane_curvature_1pm * offset_m)


def compute_run_kpis(ts: pd.DataFrame, facts: RunFacts) -> RunKpis:
    """All KPIs of a run from its ``timeseries`` and the loop's :class:`RunFacts`."""
    t = _col(ts, "time")
    kin = path_kinematics(t, ts, change_side(facts.origin_lane, facts.target_lane))
    phases = lane_change_phases(t, _col(ts, "road_y"), _col(ts, "road_yaw"), facts.lane_width_m,
                                facts.settle_time_s)
    made = phases.made
    if made and phases.end_index is not None:
        road_x = _col(ts, "road_x")
        distance = float(road_x[phases.end_index] - road_x[phases.start_index])
    else:
        distance = math.nan
    ay = np.nan_to_num(kin.ay_mps2)
    ay_r79 = r79_lateral_acceleration(t, ay)
    curvature = (_col(ts, "lane_curvature") if "lane_curvature" in ts
                 else np.zeros(t.size))
    own_ay = ay - np.nan_to_num(road_lateral_accel(kin.speed_mps, curvature,
                                                   _col(ts, "road_y")))
    jerk_r79 = r79_lateral_jerk(t, ay)
    after_start = np.zeros(t.size, dtype=bool)
    if made:
        after_start[phases.start_index:] = True
    solve = _col(ts, "solve_time_s")
    solve = solve[np.isfinite(solve)]
    sim_time = float(t[-1] - t[0]) if t.size else 0.0
    pet, pet_cut_off = _pet(ts, phases)
    limits = MotionLimits(facts.ax_limit_mps2, facts.ay_limit_mps2, facts.speed_limit_mps)
    driven = motion_excess(t, kin.ax_mps2, kin.ay_mps2, kin.speed_mps, limits)
    planned = motion_excess(t, _col(ts, "ref_ax"), _col(ts, "ref_ay"), _col(ts, "ref_speed"),
                            limits)

    decisions = dict(facts.monitor_decisions)

    def manoeuvre(value: float) -> float:
        return value if made else math.nan

    return RunKpis(
        scenario=facts.scenario,
        seed=facts.seed,
        controller=facts.controller,
        world=facts.world,
        outcome=facts.outcome,
        collision_partner=facts.collision_partner,
        collision_check=facts.collision_check,
        outcome_detail=facts.outcome_detail,
        origin_lane=facts.origin_lane,
        target_lane=facts.target_lane,
        lane_choice=facts.lane_choice,
        trigger_time_s=facts.trigger_time_s,
        lane_change_start_s=phases.start_s,
        lane_change_crossing_s=phases.crossing_s,
        lane_change_end_s=phases.end_s,
        lane_change_duration_s=phases.duration_s,
        planned_manoeuvre_time_s=facts.planned_duration_s,
        v_max_mps=facts.speed_limit_mps,
        lane_change_distance_m=distance,
        lane_end_clearance_m=_lane_end_clearance_m(ts, facts),
        max_abs_ay_mps2=manoeuvre(max_abs(kin.ay_mps2)),
        max_abs_ax_mps2=max_abs(kin.ax_mps2),
        max_abs_ay_r79_mps2=manoeuvre(max_abs(ay_r79)),
        max_abs_lateral_jerk_mps3=manoeuvre(max_abs(kin.jerk_y_mps3)),
        max_abs_longitudinal_jerk_mps3=max_abs(kin.jerk_x_mps3),
        max_abs_lateral_jerk_r79_mps3=manoeuvre(max_abs(jerk_r79)),
        max_abs_manoeuvre_ay_mps2=manoeuvre(max_abs(own_ay)),
        max_abs_manoeuvre_ay_r79_mps2=manoeuvre(max_abs(r79_lateral_acceleration(t, own_ay))),
        max_abs_plan_ay_mps2=manoeuvre(max_abs(_col(ts, "ref_ay")[after_start])),
        max_abs_plan_manoeuvre_ay_mps2=manoeuvre(max_abs(
            _col(ts, "ref_manoeuvre_ay")[after_start] if "ref_manoeuvre_ay" in ts
            else _col(ts, "ref_ay")[after_start])),
        **driven.kpi_fields(),
        **planned.kpi_fields("plan_"),
        rms_lateral_error_m=_rms(_col(ts, "lateral_error")),
        max_lateral_error_m=max_abs(_col(ts, "lateral_error")),
        rms_speed_error_mps=_rms(_col(ts, "speed_error")),
        min_ttc_leader_s=_min(_col(ts, "ttc_leader")),
        min_ttc_2d_leader_s=_min(_ttc_2d(ts, facts, "leader")),
        min_gap_m=_min(_col(ts, "gap_to_leader")),
        min_ttc_target_lane_s=_min(np.fmin(_col(ts, "ttc_target_leader"),
                                           _col(ts, "ttc_target_follower"))),
        min_ttc_2d_target_lane_s=_min(np.fmin(_ttc_2d(ts, facts, "target_leader"),
                                              _ttc_2d(ts, facts, "target_follower"))),
        min_time_gap_s=_min(_col(ts, "time_gap_leader")),
        min_time_headway_s=_min(_col(ts, "time_headway_leader")),
        max_drac_mps2=max_abs(_col(ts, "drac")),
        max_drac_target_follower_mps2=manoeuvre(max_abs(_col(ts, "drac_target_follower"))),
        max_decel_others_mps2=manoeuvre(_max_decel(_col(ts, "others_min_accel")[after_start])),
        pet_s=pet,
        pet_cut_off=pet_cut_off,
        ssm_min_ttc_s=facts.ssm_min_ttc_s,
        ssm_conflicts=facts.ssm_conflicts,
        emergency_brakings_ego=_involving_ego(ts, facts.emergency_brakings),
        emergency_brakings_all=len(facts.emergency_brakings),
        max_pose_discrepancy_m=max_abs(_col(ts, "pose_discrepancy")),
        mpc_solve_time_median_s=float(np.median(solve)) if solve.size else math.nan,
        mpc_solve_time_p99_s=float(np.percentile(solve, 99)) if solve.size else math.nan,
        mpc_solve_time_max_s=float(solve.max()) if solve.size else math.nan,
        mpc_fallbacks=int(ts["fallback"].fillna(False).astype(bool).sum()),
        mpc_qp_failures=qp_failures(ts),
        plan_time_s=facts.plan_time_s,
        max_decel_before_crossing_mps2=_max_decel(
            kin.ax_mps2[: phases.crossing_index] if phases.crossing_index is not None
            else kin.ax_mps2),
        replans=facts.replans,
        replan_time_median_s=facts.replan_time_median_s,
        replan_time_p99_s=facts.replan_time_p99_s,
        monitor_speed_replans=decisions.get("replan_speed", 0),
        monitor_cancels=decisions.get("cancel", 0),
        monitor_aborts=decisions.get("abort", 0),
        monitor_emergency_brakes=decisions.get("emergency_brake", 0),
        monitor_vetoes=decisions.get("veto", 0),
        wish_to_start_s=phases.start_s - facts.first_wish_time_s,
        gaps_considered=facts.gaps_considered,
        gap_rechoices=facts.gap_rechoices,
        planning_failures=facts.planning_failures,
        simulated_time_s=sim_time,
        loop_wall_time_s=facts.loop_wall_time_s,
        wall_time_s=facts.wall_time_s,
        real_time_factor=(sim_time / facts.loop_wall_time_s if facts.loop_wall_time_s > 0
                          else math.nan),
    )
