"""The ego's driver when sumo_lc drives it: trigger, gap acceptance, planning, references.

Before the manoeuvre the ego keeps its lane (at its speed, or behind the leader with the IDM
when the target lane is not free); once triggered and accepted it tracks the Bezier plan,
placed in the road frame. The MPC tracks whatever reference this driver hands it.
No SUMO calls here: the driver sees :class:`~sumo_lc.cosim.perception.Surroundings`.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from sumo_lc.controllers.decision import FollowingModel, GapThresholds, GapVerdict, accept_gap
from sumo_lc.cosim.perception import Surroundings
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import Plan, plan_manoeuvre
from sumo_lc.planning.trajectory import COLUMNS, Trajectory

MIN_CLOSING_SPEED_MPS = 0.5
"""A change behind a leader the ego already matches in speed is planned as if closing this fast:
the method needs v0 > vf, and the path depends on vf only through kd."""
RETRY_PERIOD_S = 0.5
"""How often a change that could not be planned is tried again while waiting [s]."""
_KEEP_LANE_TAU = np.linspace(0.0, 1.0, 11)  # [s] covers the MPC's 0.4 s horizon
EXPECTED_LANE_CHANGE_S = 4.0
"""Duration over which gap acceptance predicts the target-lane gaps [s] (the paper's cases
plan 3.3 s at 72 km/h and 6.6 s at 36 km/h, of which the ego is beside the target lane for
the second half)."""


@dataclasses.dataclass(frozen=True)
class DriverSettings:
    """The decision settings of a run (SI units)."""

    trigger_gap_m: float
    gap_acceptance: bool
    thresholds: GapThresholds
    following: FollowingModel
    cg_to_front_m: float
    vehicle_width_m: float
    lane_width_m: float
    speed_limit_mps: float


@dataclasses.dataclass(frozen=True)
class Decision:
    """What the driver decided this step: the reference to track and why."""

    phase: str  # "keep_lane" | "lane_change"
    reference: Trajectory
    note: str


def keep_lane_reference(time_s: float, x_m: float, speed_mps: float, accel_mps2: float,
                        speed_limit_mps: float) -> Trajectory:
    """Straight along the ego lane's centre (road frame y = 0), speed changing at ``accel``.

    Built every step while the ego keeps its lane, so straight into a row array: speed is
    linear in time (until clipped), which the MPC's linear interpolation follows exactly.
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


def plan_in_road_frame(plan: Plan, trigger_time_s: float, origin_x_m: float,
                       dt_s: float, tail_s: float) -> Trajectory:
    """The plan sampled every ``dt_s``, shifted to the road frame and the simulation clock.

    The plan's origin is put on the ego lane's centre line at the ego's x at the trigger, so
    that the plan ends on the target lane's centre whatever small offset the ego had.
    """
    t = plan.sample(dt_s, tail_s=tail_s)
    return dataclasses.replace(t, time_s=t.time_s + trigger_time_s, x_m=t.x_m + origin_x_m)


class BezierDriver:
    """Decides, step by step, between keeping the lane and following the Bezier plan."""

    def __init__(self, settings: DriverSettings, planner: PlannerConfig, dt_s: float,
                 duration_s: float) -> None:
        self.settings = settings
        self.planner = planner
        self.dt_s = dt_s
        self.duration_s = duration_s
        self.plan: Plan | None = None
        self.trigger_time_s: float | None = None
        self.trigger_index: int | None = None
        self.plan_time_s = math.nan
        self.reference: Trajectory | None = None
        self.last_refusal: str = ""
        self.first_failure: InfeasiblePlanError | None = None
        self._attempts = 0
        self._next_attempt_s = -math.inf
        self._triggered = False

    @property
    def changing_lane(self) -> bool:
        return self.reference is not None

    def decide(self, step: int, time_s: float, x_m: float, speed_mps: float,
               surroundings: Surroundings) -> Decision:
        """The reference for this step (``x_m``, ``speed_mps``: the ego's CoM x and speed)."""
        if self.reference is not None:
            return Decision("lane_change", self.reference, "tracking the plan")
        leader = surroundings.leader
        s = self.settings
        if leader is not None and leader.gap_m <= s.trigger_gap_m + 1e-9:
            self._triggered = True
        if self._triggered and time_s >= self._next_attempt_s:
            verdict = (accept_gap(surroundings, speed_mps, s.thresholds,
                                  EXPECTED_LANE_CHANGE_S)
                       if s.gap_acceptance else GapVerdict(True, "gap acceptance off"))
            if verdict.accepted and leader is not None:
                if self._try_plan(step, time_s, x_m, speed_mps, leader.speed_mps,
                                  leader.gap_m):
                    return Decision("lane_change", self.reference, "plan accepted")
            else:
                self.last_refusal = verdict.reason
        accel = s.following.acceleration(speed_mps, leader)
        note = self.last_refusal or "cruising"
        return Decision("keep_lane", keep_lane_reference(time_s, x_m, speed_mps, accel,
                                                         s.speed_limit_mps), note)

    def _try_plan(self, step: int, time_s: float, x_m: float, speed_mps: float,
                  leader_speed_mps: float, gap_m: float) -> bool:
        s = self.settings
        self._attempts += 1
        situation_speed = min(leader_speed_mps, speed_mps - MIN_CLOSING_SPEED_MPS)
        start = time.perf_counter()
        try:
            situation = Situation(
                ego_speed_mps=speed_mps, leader_speed_mps=situation_speed, gap_m=gap_m,
                cg_to_front_m=s.cg_to_front_m, vehicle_width_m=s.vehicle_width_m,
                lane_width_m=s.lane_width_m)
            plan = plan_manoeuvre(situation, self.planner)
        except InfeasiblePlanError as err:
            if self.first_failure is None:
                self.first_failure = err
            self.last_refusal = str(err)
            self._next_attempt_s = time_s + RETRY_PERIOD_S
            return False
        finally:
            self.plan_time_s = time.perf_counter() - start
        self.plan = plan
        self.trigger_time_s = time_s
        self.trigger_index = step
        tail = max(self.duration_s - time_s, 0.0) + 1.0
        self.reference = plan_in_road_frame(plan, time_s, x_m, self.dt_s, tail)
        return True

    @property
    def failed_at_trigger(self) -> bool:
        """True when the first planning attempt, at the trigger, found no feasible plan."""
        return self._attempts == 1 and self.first_failure is not None and self.plan is None
