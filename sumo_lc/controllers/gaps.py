"""Gap choice in the target lane, as a staged pipeline: enumerate, predict, filter, rank.

While the ego wishes to change lane (the closed loop's Bezier controllers), every period:

1. **Enumerate** (:func:`enumerate_gaps`): every gap between consecutive vehicles of the
   target lane within sensor range, and the open gaps behind the last and ahead of the first.
2. **Predict** (:func:`predict_gap`): each vehicle at constant speed; the ego at its speed in
   its own lane. The gap *fits* the ego at time t when the ego's rear is at least the
   follower's required distance ahead of the follower's front and the ego's front at least
   the leader's required distance behind the leader's rear (:func:`leader_distance_m`: the
   monitor's RSS distance, gap acceptance's time gap when it is on); the follower's required
   distance (:func:`follower_distance_m`) is what the monitor will ask from the moment the
   ego enters its lane (its RSS distance then and after, the follower braking once the ego is
   in its lane, plus what it gains before), and at least a comfortable stop behind the ego
   accelerating into the lane at :data:`COMFORT_DECEL_MPS2`. The **alignment time** is the
   first t in [0, :data:`HORIZON_S`] at which it fits (linear in t at constant speeds: solved
   exactly).
3. **Filter** (:func:`option_for`): a gap that never fits within the horizon is rejected
   (:class:`Rejection`); so is one whose follower would need more than the comfortable
   braking if the ego entered now at its speed, accelerating, while the gap is alongside.
4. **Rank** (:func:`choose`): cost = alignment time [s] + :data:`BRAKING_WEIGHT_S` times the
   braking imposed on the follower at alignment [m/s^2] + :data:`SPEED_WEIGHT_S` times the
   speed change the ego needs to match the gap; the cheapest is chosen, with hysteresis: the
   previous choice is kept unless rejected or dearer than the best by more than
   :data:`SWITCH_MARGIN_S`; every change of choice has a reason.

The ego then adjusts its speed in its own lane to line up with the chosen gap
(:func:`alignment_accel_mps2`, capped by its IDM behind its own leader by the caller, so it never
closes below a safe distance) and asks the monitor to start the change once the gap fits.
Pure functions of the step's :class:`~sumo_lc.controllers.interface.Surroundings`.
:func:`choose` computes the required distances of every gap's follower and leader at once
(:func:`options_for`: numpy over the vehicles and the change's sample times), then each gap's
few scalar stages; :func:`option_for` is the same for one gap, the readable definition the
vectorised one is tested against.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math

import numpy as np

from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.controllers.monitor import (
    FOLLOWER_RESPONSE_DECEL_MPS2,
    follower_min_brake_mps2,
    responding_speed_mps,
    rss_safe_distance_m,
    travelled_m,
)

TARGET_LANE = 1
HORIZON_S = 15.0
"""How far ahead gaps are predicted [s]."""
COMFORT_DECEL_MPS2 = 3.0
"""The most braking a chosen gap may ask of its follower [m/s^2] (the issue's p95 target;
below SUMO's default vType decel of 4.5)."""
RESPONSE_S = 1.0
"""The follower's response time in the fitting distance [s] (SUMO's default tau)."""
STANDSTILL_GAP_M = 2.5
"""The follower's standstill gap (SUMO's default minGap) [m]."""
ENTRY_FRACTION = 1.0 / 3.0
"""The part of a change after which the ego's footprint is in the target lane [-] (a quintic
or Bezier move across 3.2 m by a 1.8 m wide car first touches the line at about a third)."""
LEAD_TIME_GAP_S = 1.0
"""At least this times the closing speed is kept to the gap's leader [s]
(:func:`leader_distance_m`)."""
BRAKING_WEIGHT_S = 2.0
SPEED_WEIGHT_S = 0.1
SWITCH_MARGIN_S = 1.0
ALIGN_GAIN_POSITION_1PS2 = 0.04
ALIGN_GAIN_SPEED_1PS = 0.4
ALIGN_ACCEL_MPS2 = (-2.0, 1.5)
"""Bounds of the alignment acceleration [m/s^2]."""


class Rejection(enum.Enum):
    """Why a gap is not an option."""

    NEVER_FITS = "never fits within the horizon"
    FOLLOWER_BRAKING = "its follower would brake harder than is comfortable"


@dataclasses.dataclass(frozen=True)
class Gap:
    """A gap of the target lane: its follower and leader (None: open at that end)."""

    follower: Neighbour | None
    leader: Neighbour | None

    @functools.cached_property
    def name(self) -> str:
        """``follower/leader`` by their ids (``-``: open); computed once, asked every step."""
        return (f"{self.follower.veh_id if self.follower else '-'}"
                f"/{self.leader.veh_id if self.leader else '-'}")


@dataclasses.dataclass(frozen=True)
class GapOption:
    """A gap as predicted: when it fits [s from now] (inf: never), the braking it imposes on
    its follower then [m/s^2], the ego's speed change to match it [m/s], its cost [s] and why
    it is rejected (None: an option)."""

    gap: Gap
    align_s: float
    imposed_decel_mps2: float
    speed_change_mps: float
    cost: float
    rejection: Rejection | None
    follower_need_m: float = math.nan
    """:func:`follower_distance_m` of its follower (NaN: none, or not computed) [m]."""
    leader_need_m: float = math.nan
    """:func:`leader_distance_m` of its leader (NaN: none, or not computed) [m]."""

    def describe(self) -> str:
        if self.rejection is not None:
            return f"gap {self.gap.name}: {self.rejection.value}"
        return (f"gap {self.gap.name}: fits in {self.align_s:.1f} s, its follower brakes "
                f"{self.imposed_decel_mps2:.1f} m/s^2, cost {self.cost:.1f}")


@dataclasses.dataclass(frozen=True)
class GapChoice:
    """The result of one period's pipeline: the chosen option (None: none), how many gaps were
    considered, the note, and whether the choice changed from the previous one."""

    chosen: GapOption | None
    considered: tuple[str, ...]
    note: str
    changed: bool


def enumerate_gaps(surroundings: Surroundings, lane_width_m: float) -> list[Gap]:
    """Every gap of the target lane within range, rear to front (stage 1)."""
    cars = sorted(surroundings.in_lane(TARGET_LANE, lane_width_m), key=lambda n: n.front_x_m)
    bounds: list[Neighbour | None] = [None, *cars, None]
    return [Gap(bounds[i], bounds[i + 1]) for i in range(len(bounds) - 1)]


@dataclasses.dataclass(frozen=True)
class FitModel:
    """What a gap must offer behind the ego: the monitor's RSS settings (the follower's b_min
    its vType decel, :func:`~sumo_lc.controllers.monitor.follower_min_brake_mps2`), the
    change's expected duration [s], the ego's acceleration while entering [m/s^2] and the
    time gap gap acceptance asks of the gap's leader [s]."""

    monitor: MonitorConfig = dataclasses.field(default_factory=MonitorConfig)
    change_s: float = 4.0
    entry_accel_mps2: float = 2.0
    lead_time_gap_s: float = 0.0
    """The time gap at the ego's speed to keep to the gap's leader [s]: gap acceptance's
    ``simulation.min_time_gap_lead`` when it is on (the chosen gap must pass it), else 0."""


@functools.lru_cache(maxsize=8)
def _fit_times(change_s: float) -> tuple[np.ndarray, float]:
    """The sample times of :func:`follower_distance_m` over a change of ``change_s`` (every
    0.1 s and the entry), read-only, and the entry time [s]."""
    entry_s = ENTRY_FRACTION * change_s
    after = np.union1d(np.linspace(0.0, change_s, math.ceil(change_s / 0.1) + 1), [entry_s])
    after.setflags(write=False)
    return after, entry_s


def follower_distance_m(follower: Neighbour, ego_speed_mps: float, model: FitModel) -> float:
    """The gap [m] behind the ego that a start needs now so that the monitor accepts the
    change against ``follower`` (its model, :func:`~sumo_lc.controllers.monitor.check`): the
    ego accelerating at ``entry_accel_mps2`` for ``model.change_s``, its footprint in the
    follower's lane from :data:`ENTRY_FRACTION` of the change on, the follower at constant
    speed until ``monitor.response_time`` after that and then responding
    (:func:`~sumo_lc.controllers.monitor.responding_speed_mps`); from the entry on it must
    stay at the RSS distance (its b_min its vType decel) and at least
    :data:`STANDSTILL_GAP_M`. And at least a comfortable stop behind the accelerating ego,
    s0 + v_f rho + (v_f - v_e)^2 / (2 (b_comfort + a)), so that the follower needs no more
    than :data:`COMFORT_DECEL_MPS2` (:func:`imposed_decel_mps2`)."""
    a = model.entry_accel_mps2
    v_f, v_e = follower.speed_mps, ego_speed_mps
    after, entry_s = _fit_times(model.change_s)
    ego_speed = v_e + a * after
    follower_speed = responding_speed_mps(np.full_like(after, v_f), ego_speed, after,
                                          entry_s + model.monitor.response_time)
    closing_travel = travelled_m(follower_speed, after) - (v_e * after + 0.5 * a * after ** 2)
    rss = rss_safe_distance_m(follower_speed, ego_speed, model.monitor,
                              follower_min_brake_mps2(follower, model.monitor))
    need = np.maximum(rss, STANDSTILL_GAP_M) + closing_travel
    entered = after >= entry_s - 1e-9
    closing = max(v_f - v_e, 0.0)
    comfortable = (STANDSTILL_GAP_M + v_f * RESPONSE_S
                   + closing * closing / (2.0 * (COMFORT_DECEL_MPS2 + a)))
    return max(float(need[entered].max()), comfortable)


def leader_distance_m(leader: Neighbour, ego_speed_mps: float, model: FitModel) -> float:
    """The gap [m] a start needs ahead of the ego to the gap's leader: the monitor's RSS
    distance of the ego behind it (b_min, b_max from ``[monitor]``) at their speeds now, and
    at least :data:`LEAD_TIME_GAP_S` times the closing speed, ``model.lead_time_gap_s`` times
    the ego's speed and :data:`STANDSTILL_GAP_M`. Without gap acceptance a leader faster than
    the ego pulls away and needs little: a time gap at the ego's own speed would refuse a gap
    whose leader is leaving."""
    rss = float(rss_safe_distance_m(ego_speed_mps, leader.speed_mps, model.monitor))
    closing = max(ego_speed_mps - leader.speed_mps, 0.0)
    return max(rss, LEAD_TIME_GAP_S * closing, model.lead_time_gap_s * ego_speed_mps,
               STANDSTILL_GAP_M)


def imposed_decel_mps2(follower_speed_mps: float, ego_speed_mps: float, gap_m: float,
                       ego_accel_mps2: float = 0.0) -> float:
    """The constant braking [m/s^2] a follower at ``gap_m`` behind the ego needs to come down
    to the ego's speed after its response, :data:`STANDSTILL_GAP_M` behind it, while the ego
    accelerates at ``ego_accel_mps2`` (0 when not closing; inf when the room is gone)."""
    closing = follower_speed_mps - ego_speed_mps
    if closing <= 0.0:
        return 0.0
    room = gap_m - STANDSTILL_GAP_M - closing * RESPONSE_S
    if room <= 0.0:
        return math.inf
    return max(closing * closing / (2.0 * room) - ego_accel_mps2, 0.0)


def _fit_interval(offset_m: float, rate_mps: float, horizon_s: float) -> tuple[float, float]:
    """The times t in [0, horizon] with offset + rate t >= 0 (empty: (inf, -inf))."""
    if rate_mps == 0.0:
        return (0.0, horizon_s) if offset_m >= 0.0 else (math.inf, -math.inf)
    t0 = -offset_m / rate_mps
    if rate_mps > 0.0:
        return (max(t0, 0.0), horizon_s) if t0 <= horizon_s else (math.inf, -math.inf)
    return (0.0, min(t0, horizon_s)) if t0 >= 0.0 else (math.inf, -math.inf)


def _alignment_s(gap: Gap, ego: EgoBody, follower_need_m: float, leader_need_m: float,
                 horizon_s: float) -> float:
    """The first time [s from now] within ``horizon_s`` at which ``gap`` fits the ego, given
    its follower's and leader's required distances [m] (inf: never), everyone at constant
    speed."""
    v_e = ego.speed_mps
    low, high = 0.0, horizon_s
    if gap.follower is not None:
        f = gap.follower
        # ego rear - follower front - need >= 0, linear in t
        lo, hi = _fit_interval(ego.rear_x_m - f.front_x_m - follower_need_m,
                               v_e - f.speed_mps, horizon_s)
        low, high = max(low, lo), min(high, hi)
    if gap.leader is not None:
        lead = gap.leader
        rear = lead.front_x_m - lead.length_m * math.cos(lead.yaw_rad)
        lo, hi = _fit_interval(rear - ego.front_x_m - leader_need_m, lead.speed_mps - v_e,
                               horizon_s)
        low, high = max(low, lo), min(high, hi)
    return low if low <= high else math.inf


def predict_gap(gap: Gap, ego: EgoBody, model: FitModel,
                horizon_s: float = HORIZON_S) -> float:
    """The first time [s from now] within ``horizon_s`` at which ``gap`` fits the ego (stage
    2; inf: never), everyone at constant speed."""
    f_need, l_need = _needs(gap, ego, model)
    return _alignment_s(gap, ego, f_need, l_need, horizon_s)


def _needs(gap: Gap, ego: EgoBody, model: FitModel) -> tuple[float, float]:
    """(:func:`follower_distance_m`, :func:`leader_distance_m`) of ``gap`` (NaN: open end)."""
    return (follower_distance_m(gap.follower, ego.speed_mps, model)
            if gap.follower is not None else math.nan,
            leader_distance_m(gap.leader, ego.speed_mps, model)
            if gap.leader is not None else math.nan)


def _option(gap: Gap, ego: EgoBody, model: FitModel, follower_need_m: float,
            leader_need_m: float, horizon_s: float) -> GapOption:
    """Stages 2-4 for one gap, its required distances given."""
    align = _alignment_s(gap, ego, follower_need_m, leader_need_m, horizon_s)
    matched = (gap.leader.speed_mps if gap.leader is not None
               else gap.follower.speed_mps if gap.follower is not None else ego.speed_mps)
    speed_change = matched - ego.speed_mps
    if not math.isfinite(align):
        return GapOption(gap, align, math.nan, speed_change, math.inf, Rejection.NEVER_FITS,
                         follower_need_m, leader_need_m)
    imposed = 0.0
    if gap.follower is not None:
        f = gap.follower
        gap_then = ego.rear_x_m - f.front_x_m + (ego.speed_mps - f.speed_mps) * align
        imposed = imposed_decel_mps2(f.speed_mps, ego.speed_mps, gap_then,
                                     model.entry_accel_mps2)
    if imposed > COMFORT_DECEL_MPS2 + 1e-9:
        return GapOption(gap, align, imposed, speed_change, math.inf,
                         Rejection.FOLLOWER_BRAKING, follower_need_m, leader_need_m)
    cost = align + BRAKING_WEIGHT_S * imposed + SPEED_WEIGHT_S * abs(speed_change)
    return GapOption(gap, align, imposed, speed_change, cost, None, follower_need_m,
                     leader_need_m)


def option_for(gap: Gap, ego: EgoBody, model: FitModel,
               horizon_s: float = HORIZON_S) -> GapOption:
    """A gap predicted, filtered and costed (stages 2-4 for one gap)."""
    return _option(gap, ego, model, *_needs(gap, ego, model), horizon_s)


@dataclasses.dataclass(frozen=True)
class _FitSamples:
    """What :func:`follower_distances_m` computes over the change's sample times that depends
    on the fit model alone (:func:`_fit_times`), each with the same operations as
    :func:`follower_distance_m`."""

    first_entered: int
    """Index of the first sample from the entry on (the entered samples are a suffix)."""
    accel_after_mps: np.ndarray
    """a t: the ego's speed gain."""
    response_drop_mps: np.ndarray
    """The follower's braking once it responds (:func:`responding_speed_mps`)."""
    step_s: np.ndarray
    """The trapezoids' widths (:func:`travelled_m`)."""
    entered_after_s: np.ndarray
    """The entered samples' times."""
    entered_accel_travel_m: np.ndarray
    """a t^2 / 2 at the entered samples: the ego's distance gain."""


@functools.lru_cache(maxsize=8)
def _fit_samples(model: FitModel) -> _FitSamples:
    a = model.entry_accel_mps2
    after, entry_s = _fit_times(model.change_s)
    respond_after = entry_s + model.monitor.response_time
    first = int(np.argmax(after >= entry_s - 1e-9))
    arrays = (a * after,
              FOLLOWER_RESPONSE_DECEL_MPS2 * np.maximum(after - respond_after, 0.0),
              np.diff(after), after[first:], (0.5 * a * after ** 2)[first:])
    for array in arrays:
        array.setflags(write=False)  # cached: shared by every call
    return _FitSamples(first, *arrays)


def follower_distances_m(followers: list[Neighbour], ego_speed_mps: float,
                         model: FitModel) -> np.ndarray:
    """:func:`follower_distance_m` of every vehicle of ``followers`` at once [m]: followers
    along axis 0, the change's sample times along axis 1 (the model's samples computed once,
    :func:`_fit_samples`)."""
    if not followers:
        return np.zeros(0)
    samples = _fit_samples(model)
    v_e = ego_speed_mps
    v_f, b_min = np.array([[f.speed_mps for f in followers],
                           [follower_min_brake_mps2(f, model.monitor) for f in followers]])
    ego_speed = v_e + samples.accel_after_mps
    free = v_f[:, np.newaxis]
    # responding_speed_mps, broadcast over the followers
    follower_speed = np.maximum(free - samples.response_drop_mps, np.minimum(free, ego_speed))
    # travelled_m from the first sample, at the entered ones
    first = samples.first_entered
    travel = np.cumsum(0.5 * (follower_speed[:, 1:] + follower_speed[:, :-1]) * samples.step_s,
                       axis=1)
    travel = (travel[:, first - 1:] if first > 0
              else np.concatenate([np.zeros((len(followers), 1)), travel], axis=1))
    closing_travel = travel - (v_e * samples.entered_after_s + samples.entered_accel_travel_m)
    rss = rss_safe_distance_m(follower_speed[:, first:], ego_speed[first:], model.monitor,
                              b_min[:, np.newaxis])
    need = np.maximum(rss, STANDSTILL_GAP_M) + closing_travel
    a = model.entry_accel_mps2
    closing = np.maximum(v_f - v_e, 0.0)
    comfortable = (STANDSTILL_GAP_M + v_f * RESPONSE_S
                   + closing * closing / (2.0 * (COMFORT_DECEL_MPS2 + a)))
    return np.maximum(need.max(axis=1), comfortable)


def leader_distances_m(leaders: list[Neighbour], ego_speed_mps: float,
                       model: FitModel) -> np.ndarray:
    """:func:`leader_distance_m` of every vehicle of ``leaders`` at once [m]."""
    v_l = np.array([n.speed_mps for n in leaders], dtype=float)
    rss = np.asarray(rss_safe_distance_m(ego_speed_mps, v_l, model.monitor), dtype=float)
    closing = np.maximum(ego_speed_mps - v_l, 0.0)
    return np.maximum.reduce([rss, LEAD_TIME_GAP_S * closing,
                              np.full_like(v_l, model.lead_time_gap_s * ego_speed_mps),
                              np.full_like(v_l, STANDSTILL_GAP_M)])


def options_for(candidates: list[Gap], ego: EgoBody, model: FitModel,
                horizon_s: float = HORIZON_S) -> list[GapOption]:
    """:func:`option_for` of every gap: the followers' required distances at once (numpy over
    the followers and the change's sample times), then each gap's few scalar stages."""
    followers = [g.follower for g in candidates if g.follower is not None]
    leaders = [g.leader for g in candidates if g.leader is not None]
    f_needs = iter(follower_distances_m(followers, ego.speed_mps, model).tolist()
                   if followers else ())
    l_needs = (leader_distance_m(n, ego.speed_mps, model) for n in leaders)
    return [_option(g, ego, model, next(f_needs) if g.follower is not None else math.nan,
                    next(l_needs) if g.leader is not None else math.nan, horizon_s)
            for g in candidates]


def choose(surroundings: Surroundings, ego: EgoBody, lane_width_m: float,
           previous: str | None, model: FitModel | None = None) -> GapChoice:
    """The whole pipeline for one period; ``previous`` is the name of the last choice (None:
    none), kept unless rejected or dearer than the best by :data:`SWITCH_MARGIN_S`."""
    model = model or FitModel()
    options = options_for(enumerate_gaps(surroundings, lane_width_m), ego, model)
    names = tuple(o.gap.name for o in options)
    valid = [o for o in options if o.rejection is None]
    if not valid:
        reasons = "; ".join(o.describe() for o in options[:3])
        return GapChoice(None, names, f"no gap fits: {reasons}", previous is not None)
    best = min(valid, key=lambda o: o.cost)
    kept = next((o for o in valid if o.gap.name == previous), None)
    if kept is not None and kept.cost <= best.cost + SWITCH_MARGIN_S:
        return GapChoice(kept, names, f"chose {kept.describe()}", False)
    if previous is None:
        why = "first choice"
    elif kept is None:
        gone = next((o for o in options if o.gap.name == previous), None)
        why = (f"{previous} {gone.rejection.value}" if gone is not None and gone.rejection
               else f"{previous} no longer in range")
    else:
        why = f"{previous} cost {kept.cost:.1f}, more than {SWITCH_MARGIN_S:g} above"
    return GapChoice(best, names, f"chose {best.describe()} ({why})", True)


def alignment_accel_mps2(option: GapOption, ego: EgoBody, model: FitModel) -> float:
    """The acceleration [m/s^2] that lines the ego up with the chosen gap in its own lane: a
    spring towards the middle of the gap's fitting span and a damper towards its speed,
    within :data:`ALIGN_ACCEL_MPS2`. The caller caps it by the IDM behind the ego's leader."""
    gap = option.gap
    f_need = (option.follower_need_m if math.isfinite(option.follower_need_m)
              else follower_distance_m(gap.follower, ego.speed_mps, model)
              if gap.follower is not None else math.nan)
    l_need = (option.leader_need_m if math.isfinite(option.leader_need_m)
              else leader_distance_m(gap.leader, ego.speed_mps, model)
              if gap.leader is not None else math.nan)
    rear_bound = gap.follower.front_x_m + f_need if gap.follower is not None else None
    front_bound = (gap.leader.front_x_m - gap.leader.length_m - l_need
                   if gap.leader is not None else None)
    if rear_bound is not None and front_bound is not None:
        target_x = 0.5 * (rear_bound + ego.length_m + front_bound)
    elif rear_bound is not None:
        target_x = max(rear_bound + ego.length_m, ego.front_x_m)
    elif front_bound is not None:
        target_x = min(front_bound, ego.front_x_m)
    else:
        return 0.0
    accel = (ALIGN_GAIN_POSITION_1PS2 * (target_x - ego.front_x_m)
             + ALIGN_GAIN_SPEED_1PS * option.speed_change_mps)
    return min(max(accel, ALIGN_ACCEL_MPS2[0]), ALIGN_ACCEL_MPS2[1])
