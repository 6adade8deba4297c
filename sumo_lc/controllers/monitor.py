"""The safety monitor of a closed-loop lane change: predict the others, check RSS, decide.

**What the monitor is.** The closed loop's one safety arbiter: no change starts (the veto),
continues, re-plans, is cancelled or aborted along a motion it finds RSS-unsafe against the
vehicles it predicts; every choice between those options is made on what it predicts (its
margins, and the braking each option asks of the vehicles behind, :func:`imposed_braking`).
It is not a second gap acceptance (which judges the gaps now by time gaps and TTC) and not
the last line of defence alone: its RSS distances use the ego's own braking and each
follower's normal vType braking, so a gap it accepts asks no follower that responds as RSS
models it for more than that (SUMO's Krauss follower wants its own secure gap, which exceeds
RSS's when it closes fast: :func:`imposed_braking` predicts that response).

Every control period while a change is in progress (``planner.replan_period`` > 0), the
lane-change controller feeds :class:`AccelerationEstimator` with what perception sees and asks
:func:`check` whether the rest of its reference is still safe against the leader and the
target-lane leader and follower, and what to do if it is not; the same check of a candidate
reference (a new change before it starts, a re-plan, a cancel curve) decides whether it is
adopted. Everything is in the
road frame (x along the ego lane's centre, y to its left, the target lane's centre at y = W)
on the simulation clock. Pure functions plus the one small estimator; no SUMO, no solver.

What is modelled:

* **Prediction.** Each other vehicle at constant acceleration (the estimator's), never
  reversing (its speed floors at 0); a vehicle behind the ego at constant speed unless it is
  accelerating by at least :data:`BEHIND_ACCEL_DEADBAND_MPS2`, and from
  ``monitor.response_time`` after it first shares a lane with the ego **responding**: braking
  at :data:`FOLLOWER_RESPONSE_DECEL_MPS2` down to the ego's speed (the new follower adapts to
  the ego, as MOBIL's safe-braking criterion has it: :func:`responding_speed_mps`), so that
  RSS is asked from the moment the ego enters its lane, not of a follower closing in blindly
  to the end of the change; keeping its lateral position unless the tracker sees it
  moving sideways (lateral speed at least :data:`CUT_IN_LATERAL_SPEED_MPS`): then it moves on
  at that lateral speed for one lane width at most, so a cut-in is predicted from its lateral
  motion, not only once over the line; such a vehicle in range is checked even when it is
  none of the three neighbours (:attr:`Role.CUT_IN_AHEAD`, :attr:`Role.CUT_IN_BEHIND`); the
  ego along its reference.
* **Lanes.** A footprint occupies every lane its lateral extent overlaps (lane k spans
  ((k - 1/2) W, (k + 1/2) W); touching a lane line is not occupying). The ego's extent at
  each time is that of its oriented rectangle on the reference (y, heading, length, width,
  cg_to_front). Two vehicles are in longitudinal conflict only while they share a lane.
* **Criterion.** Where they share a lane, the bumper gap must stay at least the RSS
  longitudinal safe distance (Shalev-Shwartz, Shammah, Shashua 2017, Definition 1; the
  closed form of /work/shared/KPI-DEFINITIONS.md) at every sample from now to
  min(now + ``monitor.horizon``, end of the change): the ego is the rear vehicle behind the
  leader and the target-lane leader, the front vehicle ahead of the target-lane follower.
  Ahead of the follower it is the **follower's** response that RSS assumes: it reacts within
  ``monitor.response_time``, may accelerate at ``monitor.max_accel`` until then and brakes
  at least at its b_min after, while the ego might brake at ``monitor.max_brake``. The
  follower's b_min is its own normal braking, its SUMO vType's ``decel`` (4.5 m/s^2 for the
  background traffic), capped at ``monitor.min_brake``
  (:func:`follower_min_brake_mps2`): a gap the monitor calls safe never asks a follower for
  more than its normal braking, let alone its ``emergencyDecel``. Behind a vehicle ahead the
  ego is the rear vehicle: its b_min is ``monitor.min_brake`` (its own braking, within the
  MPC's ``controller.min_accel``) and the front's b_max is ``monitor.max_brake``. The leader
  being evaded is the exception: it is held to the plan's own reserved distance
  (``leader_margin_m``), since the manoeuvre exists because the ego is closer to it than it
  could follow.
* **Decision** (:class:`Decision`), from the most severe conflict: EMERGENCY_BRAKE when the
  gap to a vehicle ahead in a lane the ego occupies is already below
  :func:`emergency_distance_m` and the planned motion does not escape it; else
  REPLAN_SPEED when the conflict is with a vehicle ahead of the ego (braking on the same
  path clears it); else (the target-lane follower, or a
  vehicle alongside) CANCEL while the ego's centre has not crossed the lane line y = W / 2
  and the conflict is in the target lane, ABORT (finish the change, adapting speed)
  otherwise; CONTINUE without conflict.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
from collections.abc import Mapping

import numpy as np

from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.planning.trajectory import Trajectory

ArrayLike = np.ndarray | float

SAMPLE_PERIOD_S = 0.1
"""Spacing of the times at which :func:`check` compares gap and safe distance [s]: the gaps
and distances are smooth in time, and 0.1 s keeps an 8 s horizon at 81 samples."""
_REFERENCE_COLUMNS = ("x_m", "y_m", "heading_rad", "speed_mps")


FOLLOWER_RESPONSE_DECEL_MPS2 = 2.0
"""How a vehicle behind the ego is predicted to respond once the ego is in its lane [m/s^2]:
from ``monitor.response_time`` after it first shares a lane with the ego (now, if it already
does) it brakes at this rate, down to the ego's speed (:func:`responding_speed_mps`). The
new follower of a lane change adapts to the ego as MOBIL's safe-braking criterion assumes
(its braking at most b_safe); 2 m/s^2 is well under the 3 m/s^2 a chosen gap may ask of its
follower and the 4.5 m/s^2 of its vType's ``decel``. RSS is then required at every sample of that
responding motion: at entry the follower is an RSS distance behind, and the braking it then
applies keeps it one (so it could still stop at its b_min behind the ego braking at b_max)."""
BEHIND_ACCEL_DEADBAND_MPS2 = 1.0
"""A vehicle behind the ego is predicted at constant speed until it responds unless its
tracked acceleration is at least this [m/s^2]: its braking is never counted on before its
response (the tracker's estimate of a new track swings by more than 1 m/s^2 either way), and
SUMO's drivers dawdle (their speed lowered at random every 0.1 s action step), so that the
estimate of a car keeping its speed swings by about +-0.7 m/s^2; held constant over the 2 s
before a follower responds, that would move the RSS distance of a follower at 28 m/s by
+-8 m from one period to the next and cancel a change the period after it started. RSS's
a_accel during rho covers the follower's acceleration below the deadband; one accelerating
harder is predicted doing so."""
CUT_IN_LATERAL_SPEED_MPS = 0.6
"""A vehicle in range whose tracked lateral speed is at least this [m/s] is predicted moving
sideways (a cut-in), one lane width at most, and checked like the three neighbours."""


class Role(enum.Enum):
    """Which of the ego's neighbours a vehicle is (:class:`Surroundings`' fields), or a
    vehicle moving sideways ahead of or behind the ego."""

    LEADER = "leader"
    TARGET_LEADER = "target-lane leader"
    TARGET_FOLLOWER = "target-lane follower"
    CUT_IN_AHEAD = "vehicle moving in ahead"
    CUT_IN_BEHIND = "vehicle moving in behind"

    @property
    def ahead(self) -> bool:
        """Whether the ego is the rear vehicle of the pair."""
        return self not in (Role.TARGET_FOLLOWER, Role.CUT_IN_BEHIND)


class Decision(enum.Enum):
    """What the monitor asks of the lane-change controller (values: the time series')."""

    CONTINUE = "continue"
    """No conflict: follow the reference."""
    REPLAN_SPEED = "replan_speed"
    """A vehicle ahead is predicted too close: a new speed profile on the same path clears it."""
    CANCEL = "cancel"
    """A conflict in the target lane before the ego's centre crossed the lane line: return
    smoothly to the origin lane's centre."""
    ABORT = "abort"
    """A conflict braking cannot clear, after the crossing (or one in the origin lane): finish
    the change, adapting speed."""
    EMERGENCY_BRAKE = "emergency_brake"
    """The gap ahead is already below what the ego needs to stop in: brake at once."""

    @property
    def severity(self) -> int:
        """0 (continue) to 3 (emergency brake); CANCEL and ABORT share 2."""
        return _SEVERITY[self]


_SEVERITY = {Decision.CONTINUE: 0, Decision.REPLAN_SPEED: 1, Decision.CANCEL: 2,
             Decision.ABORT: 2, Decision.EMERGENCY_BRAKE: 3}


@dataclasses.dataclass(frozen=True)
class Conflict:
    """A gap predicted below what it must be.

    Attributes:
        veh_id: the other vehicle.
        role: what it is to the ego.
        time_s: when (simulation clock) the shortfall is largest [s].
        gap_m: the bumper gap then (negative: the footprints overlap along the road) [m].
        required_m: the RSS safe distance then, or for EMERGENCY_BRAKE the gap the ego needs
            to stop behind the vehicle (:func:`emergency_distance_m`) [m].
    """

    veh_id: str
    role: Role
    time_s: float
    gap_m: float
    required_m: float

    @property
    def shortfall_m(self) -> float:
        """required_m - gap_m [m], positive in a conflict."""
        return self.required_m - self.gap_m


@dataclasses.dataclass(frozen=True)
class MonitorVerdict:
    """The monitor's answer for one control period: the decision, the conflict that drove it
    (None for CONTINUE) and one line naming the vehicle and the numbers."""

    decision: Decision
    conflict: Conflict | None
    reason: str
    margin_m: float = math.inf
    """The worst predicted margin over every neighbour and sample where it shares a lane with
    the ego: gap minus required distance [m] (negative in a conflict; inf: nobody shares a
    lane). What the closed loop compares its options by."""
    behind_margin_m: float = math.inf
    """The same over the vehicles behind the ego alone (the target-lane follower, a vehicle
    moving in behind) [m]: what a change must have to spare before it starts."""
    ahead_margin_m: float = math.inf
    """The same over the vehicles ahead of the ego alone [m]: the ego's own safety, by which
    the closed loop ranks its options once none asks a vehicle behind for more than its
    normal braking (:func:`imposed_braking`)."""
    ahead_gap_m: float = math.inf
    """The smallest predicted bumper gap to a vehicle ahead in a lane the ego shares with it
    [m] (negative: a collision predicted; inf: none shares a lane)."""


# ------------------------------------------------------------------------------ the maths


def rss_safe_distance_m(rear_speed_mps: ArrayLike, front_speed_mps: ArrayLike,
                        config: MonitorConfig,
                        rear_min_brake_mps2: ArrayLike | None = None) -> ArrayLike:
    """RSS longitudinal safe distance [m] of a rear vehicle behind a front vehicle.

    d_min = [v_r rho + a_accel rho^2 / 2 + (v_r + rho a_accel)^2 / (2 b_min)
    - v_f^2 / (2 b_max)]_+ (Shalev-Shwartz et al. 2017, Definition 1), with rho, a_accel,
    b_min, b_max from ``[monitor]``; ``rear_min_brake_mps2`` replaces b_min where given (a
    follower's own normal braking, :func:`follower_min_brake_mps2`). Speeds >= 0 [m/s];
    arrays broadcast (a float for floats).
    """
    rho, accel = config.response_time, config.max_accel
    b = config.min_brake if rear_min_brake_mps2 is None else rear_min_brake_mps2
    if (type(rear_speed_mps) is float and type(front_speed_mps) is float
            and type(b) is float and b > 0.0 and config.max_brake > 0.0):
        # floats: the same operations in plain Python (numpy's 0-d arrays cost more)
        rear, front = rear_speed_mps, front_speed_mps
        ahead = rear + rho * accel
        d_min = (rear * rho + 0.5 * accel * rho * rho + ahead * ahead / (2.0 * b)
                 - front * front / (2.0 * config.max_brake))
        return d_min if d_min > 0.0 or d_min != d_min else 0.0  # np.maximum's, NaN kept
    v_r = np.asarray(rear_speed_mps, dtype=float)
    v_f = np.asarray(front_speed_mps, dtype=float)
    b_min = (config.min_brake if rear_min_brake_mps2 is None
             else np.asarray(rear_min_brake_mps2, dtype=float))
    reach = v_r + rho * accel
    d_min = (v_r * rho + 0.5 * accel * rho * rho + reach * reach / (2.0 * b_min)
             - v_f * v_f / (2.0 * config.max_brake))
    out = np.maximum(d_min, 0.0)
    return float(out) if out.ndim == 0 else out


def follower_min_brake_mps2(follower: Neighbour, config: MonitorConfig) -> float:
    """b_min of a vehicle behind the ego [m/s^2]: ``monitor.min_brake``, but never more than
    the braking its driver applies normally (its SUMO vType's ``decel``, when known), so that a
    gap the monitor calls safe asks no follower for more than its normal braking."""
    decel = follower.decel_mps2
    return min(config.min_brake, decel) if math.isfinite(decel) and decel > 0 else (
        config.min_brake)


def predict_speed_mps(speed_mps: ArrayLike, accel_mps2: ArrayLike,
                      after_s: ArrayLike) -> np.ndarray:
    """Speed after ``after_s`` [s] at constant acceleration, floored at 0 [m/s]."""
    v = np.asarray(speed_mps, dtype=float)
    return np.maximum(v + np.asarray(accel_mps2, dtype=float) * np.asarray(after_s, dtype=float),
                      0.0)


def predict_travel_m(speed_mps: ArrayLike, accel_mps2: ArrayLike,
                     after_s: ArrayLike) -> np.ndarray:
    """Distance covered in ``after_s`` [s] from ``speed_mps`` at constant acceleration; a
    braking vehicle stops and stays (never reverses) [m]. Arrays broadcast."""
    v = np.asarray(speed_mps, dtype=float)
    a = np.asarray(accel_mps2, dtype=float)
    braking = a < 0.0
    with np.errstate(over="ignore"):  # a deceleration near 0 stops at t = inf: that is right
        stop_s = np.where(braking, v / np.where(braking, -a, 1.0), np.inf)
    t = np.minimum(np.asarray(after_s, dtype=float), stop_s)
    return v * t + 0.5 * a * t * t


def responding_speed_mps(free_speed_mps: ArrayLike, ego_speed_mps: ArrayLike,
                         after_s: ArrayLike, respond_after_s: ArrayLike,
                         decel_mps2: float = FOLLOWER_RESPONSE_DECEL_MPS2) -> np.ndarray:
    """Speed of a vehicle behind the ego that responds to it [m/s]: its free prediction
    ``free_speed_mps`` until ``respond_after_s``, then braking at ``decel_mps2`` but never
    below the ego's speed then (nor above its free speed). Arrays broadcast."""
    free = np.asarray(free_speed_mps, dtype=float)
    braked = free - decel_mps2 * np.maximum(np.asarray(after_s, dtype=float)
                                            - np.asarray(respond_after_s, dtype=float), 0.0)
    return np.maximum(braked, np.minimum(free, np.asarray(ego_speed_mps, dtype=float)))


def travelled_m(speed_mps: np.ndarray, after_s: np.ndarray) -> np.ndarray:
    """Distance covered from ``after_s[0]`` at the sampled speeds (trapezoids along the last
    axis) [m]."""
    steps = 0.5 * (speed_mps[..., 1:] + speed_mps[..., :-1]) * np.diff(after_s)
    return np.concatenate([np.zeros((*speed_mps.shape[:-1], 1)), np.cumsum(steps, axis=-1)],
                          axis=-1)


def predict_front_x(neighbour: Neighbour, accel_mps2: float, after_s: ArrayLike) -> np.ndarray:
    """Road x of ``neighbour``'s front bumper ``after_s`` [s] from now [m]
    (:func:`predict_travel_m` from its speed)."""
    return neighbour.front_x_m + predict_travel_m(neighbour.speed_mps, accel_mps2, after_s)


def emergency_distance_m(ego_speed_mps: float, front_speed_mps: float, front_accel_mps2: float,
                         config: MonitorConfig) -> float:
    """The smallest gap [m] at which the ego stops behind a vehicle ahead: keeping its speed
    for the response time rho, then braking at b_max (``monitor.max_brake``) to a stop, while
    the vehicle ahead follows its prediction (constant acceleration, never reversing).

    A physical criterion: below it, waiting one more response time makes a collision
    unavoidable even at the ego's strongest braking, so the ego brakes now. It is
    max over t of (ego travel - front travel), found exactly among the piecewise-quadratic
    difference's break and stationary points (0, rho, either stop, equal speeds), >= 0.
    """
    rho, brake = config.response_time, config.max_brake
    v_e, v_f, a_f = ego_speed_mps, front_speed_mps, front_accel_mps2
    stop_s = rho + v_e / brake
    candidates = [0.0, rho, stop_s]
    if a_f < 0.0:
        candidates.append(v_f / -a_f)
    if a_f != 0.0:
        candidates.append((v_e - v_f) / a_f)  # equal speeds while the ego responds
    if brake + a_f != 0.0:
        candidates.append((v_e + brake * rho - v_f) / (brake + a_f))  # ... while it brakes
    needed = 0.0
    for t in candidates:  # plain Python: six points, fewer than numpy's overhead is worth
        t = min(max(t, 0.0), stop_s)
        ego = v_e * min(t, rho) + _travel_m(v_e, -brake, max(t - rho, 0.0))
        needed = max(needed, ego - _travel_m(v_f, a_f, t))
    return float(needed)


def _travel_m(speed_mps: float, accel_mps2: float, after_s: float) -> float:
    """:func:`predict_travel_m` of one vehicle at one time, in plain Python [m]."""
    if accel_mps2 < 0.0:
        after_s = min(after_s, speed_mps / -accel_mps2)
    return speed_mps * after_s + 0.5 * accel_mps2 * after_s * after_s


def _lane_span(low_m: float, high_m: float, lane_width_m: float) -> tuple[int, int]:
    """First and last index k of the lanes ((k - 1/2) W, (k + 1/2) W) that the lateral extent
    (low, high) overlaps: k > low / W - 1/2 and k < high / W + 1/2 (as vectorised in
    :func:`_worst_margins`)."""
    return (math.floor(low_m / lane_width_m - 0.5) + 1,
            math.ceil(high_m / lane_width_m + 0.5) - 1)


FOLLOWER_TAU_S = 1.0
"""The headway time of a vehicle behind in :func:`imposed_braking` [s]: SUMO's default
vType ``tau`` (perception does not read it)."""
FOLLOWER_MIN_GAP_M = 2.5
"""Its standstill gap [m]: SUMO's default vType ``minGap``."""


def krauss_safe_speed_mps(gap_m: float, leader_speed_mps: float, decel_mps2: float,
                          tau_s: float = FOLLOWER_TAU_S) -> float:
    """The Krauss model's safe speed [m/s] (Krauss 1998, as in SUMO's default car-following
    model): the largest v with v tau + v^2 / (2 b) <= gap + v_l^2 / (2 b), that is
    -tau b + sqrt((tau b)^2 + v_l^2 + 2 b gap) (a gap below 0 lowers it; 0 when
    v_l^2 + 2 b gap <= 0, or when it would be negative)."""
    b = decel_mps2
    root = (tau_s * b) ** 2 + leader_speed_mps ** 2 + 2.0 * b * gap_m
    return max(-tau_s * b + math.sqrt(root), 0.0) if root > 0.0 else 0.0


@dataclasses.dataclass(frozen=True)
class Imposition:
    """What a motion of the ego asks of one vehicle behind it (:func:`imposed_braking`)."""

    braking_mps2: float
    """Its strongest braking [m/s^2] (inf: it collides with the ego)."""
    excess_mps: float
    """The speed it sheds braking beyond its normal braking (its vType ``decel``): the
    integral of (braking - decel)+ over time [m/s] (inf: it collides)."""


def imposed_braking(reference: Trajectory, now_s: float, ego: EgoBody,
                    behind: Neighbour, lane_width_m: float,
                    config: MonitorConfig) -> Imposition:
    """The strongest braking [m/s^2] the ego following ``reference`` imposes on ``behind``, a
    vehicle behind it, predicted with the vehicle's own car-following model, SUMO's default
    Krauss model (:func:`krauss_safe_speed_mps` with its vType ``decel``, ``tau``
    :data:`FOLLOWER_TAU_S` and ``minGap`` :data:`FOLLOWER_MIN_GAP_M`): at every sample time
    of the monitor's horizon (now to now + ``monitor.horizon``, :data:`SAMPLE_PERIOD_S`
    apart; the ego stays where its reference ends: a finished change stays in the lane) at
    which the ego's centre is in its lane it drives at no more than its safe speed behind the
    ego, braking as hard as that takes, down to its ``emergencyDecel``; elsewhere it keeps its
    speed; one moving sideways (a tracked lateral speed of :data:`CUT_IN_LATERAL_SPEED_MPS` or
    more) moves on, one lane width at most, as in :func:`check`. SUMO's drivers follow the
    vehicle whose centre is in their lane: the ego, placed by ``moveToXY``, occupies one
    lane, and a footprint over the line is not followed. 0 if it
    never needs to brake; inf if even its emergency braking does not keep it behind the ego
    while their footprints share a lane (a collision); and the speed it sheds beyond its
    normal braking (:class:`Imposition`).

    A vehicle closer than its own model's secure gap brakes at once, harder than the minimum
    physics would ask: this is what SUMO's traffic does when the ego enters its lane, to
    compare with the vType's ``decel`` and ``emergencyDecel``
    (:func:`~sumo_lc.controllers.closed_loop.imposed_behind`)."""
    _require_footprint(behind)
    w = lane_width_m
    times = _sample_times(now_s, now_s + config.horizon)
    x, y, heading, speed = reference.columns_at(times, _REFERENCE_COLUMNS)
    rear_e = (x - (ego.length_m - ego.cg_to_front_m) * np.cos(heading)).tolist()
    low, high = _ego_lateral_extent(y, heading, ego)
    reach = _lateral_reach_m(behind)
    # a vehicle moving sideways moves on, one lane width at most (as in the check)
    vy = behind.lateral_speed_mps if _moving_sideways(behind) else 0.0
    after = times - now_s
    y_o = behind.y_m + vy * np.minimum(after, w / abs(vy) if vy else 0.0)
    first_e, last_e = _lane_spans(low, high, w)
    first_o, last_o = _lane_spans(y_o - reach, y_o + reach, w)
    shares = (np.maximum(first_e, first_o) <= np.minimum(last_e, last_o)).tolist()
    if not any(shares):
        return Imposition(0.0, 0.0)
    follows = (np.floor(y / w + 0.5) == np.floor(y_o / w + 0.5)).tolist()
    decel = behind.decel_mps2 if math.isfinite(behind.decel_mps2) else config.min_brake
    strongest = (behind.emergency_decel_mps2 if math.isfinite(behind.emergency_decel_mps2)
                 else config.max_brake)
    v, front = behind.speed_mps, behind.front_x_m
    worst = excess = 0.0
    ego_speed = speed.tolist()
    sample_s = times.tolist()
    for j in range(1, len(sample_s)):  # plain Python: some 80 steps of scalar arithmetic
        dt = sample_s[j] - sample_s[j - 1]
        v_next = v
        if follows[j - 1]:
            safe = krauss_safe_speed_mps(rear_e[j - 1] - front - FOLLOWER_MIN_GAP_M,
                                         ego_speed[j - 1], decel)
            v_next = max(min(v, safe), v - strongest * dt, 0.0)
            braking = (v - v_next) / dt
            worst = max(worst, braking)
            excess += max(braking - decel, 0.0) * dt
        front += v_next * dt
        v = v_next
        if shares[j] and front > rear_e[j]:
            return Imposition(math.inf, math.inf)
    return Imposition(worst, excess)


def _lane_spans(low_m: np.ndarray, high_m: np.ndarray,
                lane_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_lane_span` of arrays of lateral extents: first and last lane index [-]."""
    return (np.floor(low_m / lane_width_m - 0.5) + 1.0,
            np.ceil(high_m / lane_width_m + 0.5) - 1.0)


def _require_footprint(n: Neighbour) -> None:
    """Refuse a vehicle without its footprint, which the checks need."""
    if not all(math.isfinite(v) for v in (n.y_m, n.yaw_rad, n.length_m, n.width_m)):
        raise ValueError(f"neighbour {n.veh_id} lacks its footprint (y_m, yaw_rad, "
                         "length_m, width_m), which sumo_lc.cosim.perception fills")


def _ego_lateral_extent(y_m: ArrayLike, heading_rad: ArrayLike,
                        ego: EgoBody) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest road y of the ego's oriented rectangle with its CoM at y [m]."""
    sin, cos = np.sin(heading_rad), np.abs(np.cos(heading_rad))
    front, rear = ego.cg_to_front_m * sin, -(ego.length_m - ego.cg_to_front_m) * sin
    half = 0.5 * ego.width_m * cos
    return y_m + np.minimum(front, rear) - half, y_m + np.maximum(front, rear) + half


# ------------------------------------------------------------------------------ estimating


class AccelerationEstimator:
    """Accelerations of the perceived vehicles, which perception does not measure.

    Fed every control period with :meth:`update`; keyed by ``veh_id``. The estimate is the
    least-squares slope of the vehicle's speed over the last ``window_s``: with the default
    0.3 s, 16 samples at a 0.02 s step, the slope's standard deviation is 2.7 s^-1 times the
    speed noise's (0.27 m/s^2 for ``perception.speed_noise`` = 0.1 m/s, where a plain finite
    difference would give 7 m/s^2), and it lags a change of acceleration by about half the
    window. 0 until a vehicle has been seen twice. A vehicle not seen for longer than
    ``memory_s`` is forgotten (its history starts again when it reappears).

    When the observation carries a tracker's estimates
    (:attr:`~sumo_lc.controllers.interface.Neighbour.accel_mps2`, filled by the Kalman
    filters of :mod:`sumo_lc.cosim.tracking` in every co-simulation), those are the
    estimates and no slope is fitted.
    """

    def __init__(self, window_s: float = 0.3, memory_s: float = 0.5) -> None:
        if not window_s > 0.0 or not memory_s >= 0.0:
            raise ValueError(f"window_s > 0 and memory_s >= 0, got {window_s}, {memory_s}")
        self.window_s = window_s
        self.memory_s = memory_s
        self.reset()

    def reset(self) -> None:
        """Forget every vehicle (a new run)."""
        self._history: dict[str, collections.deque[tuple[float, float]]] = {}
        self._estimates: dict[str, float] = {}
        self._seen: dict[str, float] = {}
        self._time_s = -math.inf

    def update(self, surroundings: Surroundings, time_s: float) -> dict[str, float]:
        """Take this period's speeds; the accelerations of the vehicles seen now [m/s^2]."""
        if time_s < self._time_s:
            raise ValueError(f"time went back from {self._time_s} s to {time_s} s: reset() "
                             "before a new run")
        self._time_s = time_s
        seen: dict[str, float] = {}
        tracked = {n.veh_id: n.accel_mps2 for n in surroundings.tracked
                   if math.isfinite(n.accel_mps2)}
        for n in surroundings.slots:
            seen[n.veh_id] = n.speed_mps
        if tracked and all(veh_id in tracked for veh_id in seen):
            # a tracker upstream (sumo_lc.cosim.tracking) estimated them: take its estimates
            self._estimates = dict(tracked)
            self._history.clear()
            self._seen = {veh_id: tracked[veh_id] for veh_id in seen}
            return self._seen
        for veh_id, speed in seen.items():
            samples = self._history.setdefault(veh_id, collections.deque())
            if samples and samples[-1][0] == time_s:
                samples.pop()
            samples.append((time_s, speed))
            while samples[0][0] < time_s - self.window_s - 1e-9:
                samples.popleft()
            # a slope over a short history is mostly noise: trust it over half a window
            spanned = samples[-1][0] - samples[0][0] >= 0.5 * self.window_s - 1e-9
            self._estimates[veh_id] = _slope(samples) if spanned else 0.0
        for veh_id in [v for v, s in self._history.items()
                       if v not in seen and s[-1][0] < time_s - self.memory_s - 1e-9]:
            del self._history[veh_id]
            del self._estimates[veh_id]
        self._seen = {veh_id: self._estimates[veh_id] for veh_id in seen}
        return self._seen

    def estimates(self) -> dict[str, float]:
        """What the last :meth:`update` returned."""
        return self._seen

    def acceleration_mps2(self, veh_id: str) -> float:
        """The latest estimate for ``veh_id`` [m/s^2] (0 for a vehicle not known)."""
        return self._estimates.get(veh_id, 0.0)


def _slope(samples: collections.deque[tuple[float, float]]) -> float:
    """Least-squares slope of speed over time [m/s^2]; 0 for one sample. Plain Python: a
    handful of samples, for which numpy's per-call overhead would dominate."""
    n = len(samples)
    if n < 2:
        return 0.0
    t0 = samples[-1][0]
    mean_t = sum(t - t0 for t, _ in samples) / n
    mean_v = sum(v for _, v in samples) / n
    num = sum((t - t0 - mean_t) * (v - mean_v) for t, v in samples)
    den = sum((t - t0 - mean_t) ** 2 for t, _ in samples)
    return num / den if den > 0.0 else 0.0


# ------------------------------------------------------------------------------ checking


def _neighbours(surroundings: Surroundings) -> list[tuple[Role, Neighbour]]:
    """The perceived neighbours with their roles; each must carry its footprint."""
    pairs = ((Role.LEADER, surroundings.leader),
             (Role.TARGET_LEADER, surroundings.target_leader),
             (Role.TARGET_FOLLOWER, surroundings.target_follower))
    out = [(role, n) for role, n in pairs if n is not None]
    slots = {n.veh_id for _, n in out}
    out += [(Role.CUT_IN_AHEAD if n.ahead else Role.CUT_IN_BEHIND, n)
            for n in surroundings.vehicles
            if n.veh_id not in slots and _moving_sideways(n)]
    for _, n in out:
        _require_footprint(n)
    return out


def _moving_sideways(n: Neighbour) -> bool:
    """Whether the tracker sees ``n`` moving sideways (a cut-in to predict)."""
    return (math.isfinite(n.lateral_speed_mps)
            and abs(n.lateral_speed_mps) >= CUT_IN_LATERAL_SPEED_MPS)


def _sample_times(now_s: float, end_s: float) -> np.ndarray:
    """From now to ``end_s`` (both included) at most :data:`SAMPLE_PERIOD_S` apart."""
    span = max(end_s - now_s, 0.0)
    n = math.ceil(span / SAMPLE_PERIOD_S - 1e-9)
    return now_s + np.arange(n + 1) * (span / n) if n > 0 else np.array([now_s])


@dataclasses.dataclass(frozen=True)
class _NeighbourNow:
    """What the check needs of one neighbour now.

    Attributes:
        role: what it is to the ego.
        neighbour: as perceived.
        long_len_m: its footprint's length along the road (length times cos(yaw)) [m].
        accel_mps2: its estimated acceleration (0 if not estimated) [m/s^2].
        first_lane, last_lane: the lanes its footprint occupies (:func:`_lane_span`).
        gap_now_m: the bumper gap between it and the ego now [m].
        in_target_lane: whether it occupies the target lane (k = 1).
        shares_lane_now: whether it occupies a lane the ego's footprint occupies now.
    """

    role: Role
    neighbour: Neighbour
    long_len_m: float
    accel_mps2: float
    first_lane: int
    last_lane: int
    gap_now_m: float
    in_target_lane: bool
    shares_lane_now: bool


def _lateral_reach_m(n: Neighbour) -> float:
    """Half the lateral extent of ``n``'s footprint [m]."""
    return (0.5 * n.length_m * abs(math.sin(n.yaw_rad))
            + 0.5 * n.width_m * abs(math.cos(n.yaw_rad)))


def _neighbours_now(others: list[tuple[Role, Neighbour]], ego: EgoBody,
                    accelerations: Mapping[str, float],
                    lane_width_m: float) -> list[_NeighbourNow]:
    """The footprints, lanes and bumper gaps of the neighbours and the ego now."""
    w = lane_width_m
    low, high = _ego_lateral_extent(ego.y_m, ego.yaw_rad, ego)
    ego_first, ego_last = _lane_span(float(low), float(high), w)
    out = []
    for role, n in others:
        long_len = n.length_m * math.cos(n.yaw_rad)
        reach = (0.5 * n.length_m * abs(math.sin(n.yaw_rad))
                 + 0.5 * n.width_m * abs(math.cos(n.yaw_rad)))
        first, last = _lane_span(n.y_m - reach, n.y_m + reach, w)
        gap_now = float(n.front_x_m - long_len - ego.front_x_m if role.ahead
                        else ego.rear_x_m - n.front_x_m)
        out.append(_NeighbourNow(role, n, long_len, accelerations.get(n.veh_id, 0.0), first,
                                 last, gap_now, first <= 1 <= last,
                                 max(first, ego_first) <= min(last, ego_last)))
    return out


@dataclasses.dataclass(frozen=True)
class _Emergency:
    """A vehicle ahead already closer than the ego can stop behind, with its acceleration."""

    front_accel_mps2: float
    conflict: Conflict


def _emergency_candidates(facts: list[_NeighbourNow], ego: EgoBody, now_s: float,
                          config: MonitorConfig) -> list[_Emergency]:
    """The vehicles ahead in a lane the ego occupies now whose gap is already below
    :func:`emergency_distance_m` (whether the plan escapes them is the prediction's to say)."""
    v_e = ego.speed_mps
    stopping_m = v_e * config.response_time + v_e * v_e / (2.0 * config.max_brake)
    out = []
    for f in facts:
        if f.role.ahead and f.shares_lane_now and 0.0 < f.gap_now_m < stopping_m:  # else enough
            needed = emergency_distance_m(ego.speed_mps, f.neighbour.speed_mps, f.accel_mps2,
                                          config)
            if f.gap_now_m < needed:
                out.append(_Emergency(f.accel_mps2, Conflict(
                    f.neighbour.veh_id, f.role, float(now_s), f.gap_now_m, needed)))
    return out


@dataclasses.dataclass(frozen=True)
class _WorstMargin:
    """A neighbour's smallest predicted margin over the sample times and where it is.

    Attributes:
        margin_m: min over the samples where it shares a lane with the ego of gap - required
            (inf if it never does) [m].
        time_s: when (simulation clock) [s].
        gap_m: the bumper gap then [m].
        required_m: the RSS safe distance then (the leader: ``leader_margin_m``) [m].
        min_gap_m: the smallest bumper gap over those samples (inf if none) [m].
    """

    margin_m: float
    time_s: float
    gap_m: float
    required_m: float
    min_gap_m: float = math.inf


def _worst_margins(facts: list[_NeighbourNow], reference: Trajectory, ego: EgoBody,
                   times: np.ndarray, now_s: float, lane_width_m: float, config: MonitorConfig,
                   leader_margin_m: float) -> list[_WorstMargin]:
    """Gap minus required distance of every neighbour (predicted at constant acceleration)
    against the ego on its reference at every sample time, over the samples where they share a
    lane; each neighbour's worst. Vehicles along axis 0, time samples along axis 1."""
    w = lane_width_m
    x, y, heading, speed = reference.columns_at(times, _REFERENCE_COLUMNS)
    cos = np.cos(heading)
    front_e = x + ego.cg_to_front_m * cos
    rear_e = x - (ego.length_m - ego.cg_to_front_m) * cos
    low, high = _ego_lateral_extent(y, heading, ego)
    first_e, last_e = _lane_spans(low, high, w)
    rows = [(f.role.ahead, f.neighbour.front_x_m, f.long_len_m, f.neighbour.speed_mps,
             f.accel_mps2, f.neighbour.y_m, _lateral_reach_m(f.neighbour),
             f.neighbour.lateral_speed_mps if _moving_sideways(f.neighbour) else 0.0,
             config.min_brake if f.role.ahead else follower_min_brake_mps2(f.neighbour, config))
            for f in facts]
    ahead, front0, long_len, speed0, accel, y0, reach, vy, b_min = np.array(
        rows, dtype=float).T[:, :, np.newaxis]
    after = times - now_s
    # a vehicle behind: its braking is not counted on before it responds, and one keeping its
    # speed up to the dawdling of SUMO's drivers keeps it
    accel = np.where((ahead < 0.5) & (accel < BEHIND_ACCEL_DEADBAND_MPS2), 0.0, accel)
    # a vehicle moving sideways keeps moving, one lane width at most (a cut-in), the others
    # keep their lateral position
    with np.errstate(divide="ignore"):
        move_s = np.where(vy != 0.0, w / np.abs(np.where(vy != 0.0, vy, 1.0)), 0.0)
    y_o = y0 + vy * np.minimum(after, move_s)
    first_o, last_o = _lane_spans(y_o - reach, y_o + reach, w)
    shares = np.maximum(first_o, first_e) <= np.minimum(last_o, last_e)
    is_ahead = ahead > 0.5
    speed_o = np.maximum(speed0 + accel * after, 0.0)
    travel = predict_travel_m(speed0, accel, after)
    # a vehicle behind responds once it shares a lane with the ego (the new follower brakes)
    first_shared = np.where(shares.any(axis=1, keepdims=True),
                            after[np.argmax(shares, axis=1)][:, np.newaxis], np.inf)
    responding = responding_speed_mps(speed_o, speed, after,
                                      first_shared + config.response_time)
    speed_o = np.where(is_ahead, speed_o, responding)
    travel = np.where(is_ahead, travel, travelled_m(responding, after))
    front_o = front0 + travel
    gap = np.where(is_ahead, front_o - long_len - front_e, rear_e - front_o)
    required = rss_safe_distance_m(np.where(is_ahead, speed, speed_o),
                                   np.where(is_ahead, speed_o, speed), config, b_min)
    is_leader = np.array([f.role is Role.LEADER for f in facts])[:, np.newaxis]
    required = np.where(is_leader, leader_margin_m, required)
    margin = np.where(shares, gap - required, np.inf)
    at = np.argmin(margin, axis=1)
    worst = margin[np.arange(len(facts)), at].tolist()
    closest = np.where(shares, gap, np.inf).min(axis=1).tolist()
    return [_WorstMargin(m, float(times[j]), float(gap[i, j]), float(required[i, j]), c)
            for i, (m, j, c) in enumerate(zip(worst, at.tolist(), closest, strict=True))]


def _decision_for(role: Role, gap_now_m: float, in_target_lane: bool,
                  crossed: bool) -> Decision:
    """The answer to a predicted RSS conflict (not an emergency)."""
    if role.ahead and gap_now_m > 0.0:
        return Decision.REPLAN_SPEED
    return Decision.CANCEL if in_target_lane and not crossed else Decision.ABORT


@dataclasses.dataclass(frozen=True)
class _Conflicts:
    """The predicted RSS conflicts, each with its answer, and the closest of the neighbours
    that share a lane with the ego without conflict (None if none does)."""

    found: list[tuple[Decision, Conflict]]
    closest: Conflict | None


def _rss_conflicts(facts: list[_NeighbourNow], worst: list[_WorstMargin],
                   crossed: bool) -> _Conflicts:
    """The predicted RSS conflicts and the closest approach without one (:class:`_Conflicts`)."""
    conflicts: list[tuple[Decision, Conflict]] = []
    closest: Conflict | None = None
    for f, m in zip(facts, worst, strict=True):
        if m.margin_m == math.inf:
            continue  # never in a shared lane
        found = Conflict(f.neighbour.veh_id, f.role, m.time_s, m.gap_m, m.required_m)
        if m.margin_m < 0.0:
            conflicts.append((_decision_for(f.role, f.gap_now_m, f.in_target_lane, crossed),
                              found))
        elif closest is None or found.shortfall_m > closest.shortfall_m:
            closest = found
    return _Conflicts(conflicts, closest)


def _emergency_verdict(emergencies: list[_Emergency], ego: EgoBody,
                       config: MonitorConfig) -> MonitorVerdict:
    """EMERGENCY_BRAKE for the emergency of largest shortfall."""
    chosen = max(emergencies, key=lambda e: e.conflict.shortfall_m)
    worst = chosen.conflict
    return MonitorVerdict(
        Decision.EMERGENCY_BRAKE, worst,
        f"{worst.role.value} {worst.veh_id} ({chosen.front_accel_mps2:+.1f} m/s^2): gap "
        f"{worst.gap_m:.1f} m now, below the {worst.required_m:.1f} m the ego needs to "
        f"stop behind it from {ego.speed_mps:.1f} m/s ({config.response_time:g} s "
        f"response, then {config.max_brake:g} m/s^2) and the plan does not escape it: "
        "emergency brake")


def _clear_verdict(facts: list[_NeighbourNow], closest: Conflict | None,
                   until_s: float) -> MonitorVerdict:
    """CONTINUE, naming the neighbours and the closest approach to an RSS distance."""
    names = ", ".join(f"{f.role.value} {f.neighbour.veh_id}" for f in facts)
    detail = (f"; closest {closest.role.value} {closest.veh_id}, "
              f"{-closest.shortfall_m:.1f} m above the RSS distance at t = "
              f"{closest.time_s:.2f} s" if closest is not None else "")
    return MonitorVerdict(Decision.CONTINUE, None, f"clear until t = {until_s:.2f} s: "
                          f"{names}{detail}")


def _conflict_verdict(conflicts: list[tuple[Decision, Conflict]],
                      crossed: bool) -> MonitorVerdict:
    """The answer to the most severe conflict (then the largest shortfall, then the earliest)."""
    decision, worst = max(conflicts, key=lambda c: (c[0].severity, c[1].shortfall_m,
                                                    -c[1].time_s))
    what = {Decision.REPLAN_SPEED: "re-plan the speed",
            Decision.CANCEL: "before the crossing: cancel",
            Decision.ABORT: ("after the crossing" if crossed else "braking cannot clear it")
            + ": finish the change, adapting speed"}[decision]
    return MonitorVerdict(
        decision, worst,
        f"{worst.role.value} {worst.veh_id}: gap {worst.gap_m:.1f} m at t = "
        f"{worst.time_s:.2f} s, "
        f"{'the margin is' if worst.role is Role.LEADER else 'RSS needs'} "
        f"{worst.required_m:.1f} m: {what}")


def check(
    reference: Trajectory,
    now_s: float,
    ego: EgoBody,
    surroundings: Surroundings,
    accelerations: Mapping[str, float],
    lane_width_m: float,
    config: MonitorConfig,
    *,
    end_s: float = math.inf,
    leader_margin_m: float = 0.0,
) -> MonitorVerdict:
    """The monitor's verdict on following ``reference`` from ``now_s`` (see the module
    docstring for the model).

    Args:
        reference: the ego's reference, road frame, simulation clock.
        now_s: the current time [s].
        ego: the ego now (its pose and speed for the emergency criterion and the crossing;
            its dimensions for the planned footprint).
        surroundings: the leader and the target-lane leader and follower, as perceived.
        accelerations: estimated accelerations by ``veh_id`` [m/s^2]
            (:meth:`AccelerationEstimator.update`); a vehicle missing counts as 0.
        lane_width_m: W [m].
        config: ``[monitor]``.
        end_s: when the change ends (simulation clock) [s]; the check stops at
            min(now + horizon, end_s).
        leader_margin_m: the gap the planned motion must keep to the leader it evades
            (the lane-change controller passes the plan's own reserved distance d0). The
            leader is the one vehicle not held to RSS: the manoeuvre exists because the ego
            is already closer to it than it could follow, and it escapes sideways, which a
            longitudinal safe distance ignores.

    Every vehicle and time sample in one set of numpy operations: about 0.2 ms a call (three
    neighbours, a Bezier reference of 2166 samples, 34 time samples; 0.15-0.2 ms wall, 0.18-0.21
    ms CPU on the project's 2-core machine under load).
    """
    others = _neighbours(surroundings)
    horizon_end = min(now_s + config.horizon, end_s)
    if not others:
        return MonitorVerdict(Decision.CONTINUE, None,
                              f"clear until t = {max(horizon_end, now_s):.2f} s: no vehicle")
    facts = _neighbours_now(others, ego, accelerations, lane_width_m)
    # emergency: a vehicle ahead in a lane the ego occupies now, closer than it can stop
    # in, that the planned motion does not escape either
    emergencies = _emergency_candidates(facts, ego, now_s, config)
    times = _sample_times(now_s, horizon_end)
    worst = _worst_margins(facts, reference, ego, times, now_s, lane_width_m, config,
                           leader_margin_m)
    unescaped = {f.neighbour.veh_id for f, m in zip(facts, worst, strict=True)
                 if m.margin_m < 0.0}
    emergencies = [e for e in emergencies if e.conflict.veh_id in unescaped]
    margin_m = min(m.margin_m for m in worst)
    behind_margin_m = min((m.margin_m for f, m in zip(facts, worst, strict=True)
                           if not f.role.ahead), default=math.inf)
    ahead_margin_m = min((m.margin_m for f, m in zip(facts, worst, strict=True)
                          if f.role.ahead), default=math.inf)
    ahead_gap_m = min((m.min_gap_m for f, m in zip(facts, worst, strict=True)
                       if f.role.ahead), default=math.inf)
    crossed = ego.y_m >= 0.5 * lane_width_m
    conflicts = _rss_conflicts(facts, worst, crossed)
    if emergencies:
        verdict = _emergency_verdict(emergencies, ego, config)
    elif not conflicts.found:
        verdict = _clear_verdict(facts, conflicts.closest, float(times[-1]))
    else:
        verdict = _conflict_verdict(conflicts.found, crossed)
    return dataclasses.replace(verdict, margin_m=margin_m, behind_margin_m=behind_margin_m,
                               ahead_margin_m=ahead_margin_m, ahead_gap_m=ahead_gap_m)
