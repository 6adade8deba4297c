"""A lane change triggered behind a slower leader: the skeleton of the built-in planners.

:class:`TriggeredLaneChange` keeps the lane (at its speed, or behind the leader with the IDM
while the target lane is not free) until the gap to the leader falls to the trigger gap, then
asks :meth:`~TriggeredLaneChange.plan_change` for a manoeuvre once the target lane is
accepted, tracks it to the end of its lateral move, and then drives on along the target
lane's centre behind its new leader (the IDM, its desired speed ``ego.desired_speed`` or the
lane's flow: :func:`~sumo_lc.controllers.tactical.desired_speed_mps`) until the run ends.
A subclass only plans: the Bezier controllers (the paper's method) and the quintic baseline
are both this class with another planner.
Written against the public controller interface alone (:mod:`sumo_lc.controllers.interface`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import ClassVar

import numpy as np

from sumo_lc.controllers.decision import FollowingModel, GapThresholds, GapVerdict, accept_gap
from sumo_lc.controllers.gaps import FitModel, alignment_accel_mps2, choose
from sumo_lc.controllers.interface import (
    Action,
    ControllerSummary,
    EgoBody,
    EgoModel,
    Neighbour,
    Observation,
    Phase,
    RunSetup,
)
from sumo_lc.controllers.mandatory import LaneEnd
from sumo_lc.controllers.references import keep_lane_reference
from sumo_lc.controllers.tactical import desired_speed_mps
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.planning.trajectory import Trajectory

RETRY_PERIOD_S = 0.5
"""How often a change that could not be planned, or whose plan was refused
(:meth:`TriggeredLaneChange.vet`), is tried again while waiting [s]."""
EARLY_DECISION_DECEL_MPS2 = 2.0
"""Evaluated every period: once the fallback, following the leader, brakes this hard (the
IDM's demand, or the constant braking of :func:`following_decel_mps2` if larger), the choice
between changing lane and following is made now, even before the trigger gap, so that
following stays comfortable when the change is refused (the IDM's comfortable deceleration
is 3 m/s^2; its braking rises smoothly as the gap closes, so the choice comes before it
exceeds that)."""
EXPECTED_LANE_CHANGE_S = 4.0
"""Duration over which gap acceptance predicts the target-lane gaps [s] (the paper's cases
plan 3.3 s at 72 km/h and 6.6 s at 36 km/h, of which the ego is beside the target lane for
the second half)."""


def lateral_move_end_s(reference: Trajectory, target_y_m: float,
                       tolerance_m: float = 0.01) -> float:
    """When ``reference`` has ended its lateral move: the first time from which it stays
    within ``tolerance_m`` of ``target_y_m`` with zero curvature [s] (its last sample if it
    never does)."""
    moving = (np.abs(reference.y_m - target_y_m) > tolerance_m) | (
        np.abs(reference.curvature_1pm) > 1e-9)
    index = np.flatnonzero(moving)
    if index.size == 0:
        return float(reference.time_s[0])
    return float(reference.time_s[min(int(index[-1]) + 1, reference.time_s.size - 1)])


LANE_END_ID = "lane_end"
"""The :attr:`~sumo_lc.controllers.interface.Neighbour.veh_id` of the end of the ego's lane
as an obstacle (:func:`lane_end_obstacle`)."""


def lane_end_obstacle(lane_end: LaneEnd, ego: EgoBody) -> Neighbour:
    """The end of the ego's lane as a stopped obstacle ahead (what a planner plans a change
    past when no vehicle leads, or the vehicle ahead is beyond the end): zero speed, its rear
    at the lane's end."""
    gap = lane_end.remaining_m(ego.front_x_m)
    return Neighbour(LANE_END_ID, gap, 0.0, lane_end.end_x_m + 1.0, True,
                     lane_end.end_x_m + 0.5, 0.0, 0.0, 1.0, ego.width_m)


def nearer_obstacle(leader: Neighbour | None, lane_end: LaneEnd, ego: EgoBody) -> Neighbour:
    """The leader, or the end of the ego's lane (:func:`lane_end_obstacle`) where it is
    nearer or nobody leads."""
    end = lane_end_obstacle(lane_end, ego)
    return end if leader is None or leader.gap_m > end.gap_m else leader


def following_decel_mps2(speed_mps: float, leader: Neighbour,
                         standstill_gap_m: float = 2.0) -> float:
    """The constant deceleration [m/s^2] that brings the ego down to the leader's speed at
    ``standstill_gap_m`` behind it: closing^2 / (2 (gap - s0)) (0 when not closing; inf when
    already inside s0)."""
    closing = speed_mps - leader.speed_mps
    if closing <= 0.0:
        return 0.0
    room = leader.gap_m - standstill_gap_m
    return math.inf if room <= 0.0 else closing * closing / (2.0 * room)


class TriggeredLaneChange:
    """Keep the lane, trigger at ``simulation.trigger_gap`` (or earlier, once following would
    need :data:`EARLY_DECISION_DECEL_MPS2`), accept a gap, plan, track.

    The settings come from the scenario at :meth:`reset`: ``[simulation]`` trigger gap, gap
    acceptance and its thresholds; the IDM's desired speed is the ego's start speed, and where
    the ego's lane ends (an acceleration lane) the speed it will want in the target lane
    (:func:`~sumo_lc.controllers.tactical.desired_speed_mps`), so that a merge is driven at the
    main road's speed and slows only for the lane's end (:mod:`~sumo_lc.controllers.mandatory`).
    With
    :attr:`gives_up_without_plan` (the paper's one-shot method) the first planning attempt
    that fails ends the run as ``infeasible_plan`` (the situation at the trigger admits no
    plan). Without it (the closed loop) a vehicle whose planner finds no plan is still
    driven: it keeps its lane behind its leader (the IDM, braking up to the MPC's
    ``controller.min_accel``), the run goes on and its outcome comes from the motion; every
    failure is counted (:attr:`planning_failures`, the ``planning_failures`` column). Later
    failures are retried every :data:`RETRY_PERIOD_S` either way.
    """

    gives_up_without_plan: bool = True
    """Whether the first failed planning attempt ends the run (``infeasible_plan``)."""
    gap_selection: bool = False
    """Whether the change waits for a gap chosen by :func:`~sumo_lc.controllers.gaps.choose`
    and lines up with it (the closed loop), or tries whenever gap acceptance allows."""

    ego_model: ClassVar[EgoModel] = EgoModel.PLANT

    def reset(self, setup: RunSetup) -> None:
        scenario, sim = setup.scenario, setup.scenario.simulation
        self.setup = setup
        self.trigger_gap_m = sim.trigger_gap if sim.trigger_gap >= 0 else scenario.leader.gap
        self.gap_acceptance = sim.gap_acceptance
        self.thresholds = GapThresholds(sim.min_time_gap_lead, sim.min_time_gap_follow,
                                        sim.min_ttc)
        self.following = FollowingModel(desired_speed_mps=scenario.ego.speed)
        self.desired_speed_setting_mps = scenario.ego.desired_speed
        self._change_end_s = math.inf
        # the IDM may ask for more than the MPC can brake; asking more only trades the
        # lateral error for the longitudinal one
        self.min_accel_mps2 = scenario.controller.min_accel
        self.reference: Trajectory | None = None
        self.trigger_time_s = math.nan
        self.plan_time_s = math.nan
        self.last_refusal = ""
        self._attempts = 0
        self.planning_failures = 0
        self.first_wish_s = math.nan
        self._gap: str | None = None
        self._gaps_seen: set[str] = set()
        self.gap_rechoices = 0
        self.fit_model = FitModel(scenario.monitor, EXPECTED_LANE_CHANGE_S,
                                  scenario.planner.ax_max,
                                  sim.min_time_gap_lead if sim.gap_acceptance else 0.0)
        self._failure: InfeasiblePlanError | None = None
        self._next_attempt_s = -math.inf
        self.lane_end = LaneEnd(setup.lane_end_x_m, change_s=EXPECTED_LANE_CHANGE_S,
                                max_decel_mps2=-scenario.controller.min_accel)
        self._triggered = self.lane_end.ends  # a mandatory change is wished from the start

    def plan_change(self, observation: Observation, leader: Neighbour) -> Trajectory:
        """The manoeuvre from now, in the road frame on the simulation clock.

        Raise :class:`~sumo_lc.errors.InfeasiblePlanError` when there is none.
        """
        raise NotImplementedError

    def vet(self, observation: Observation, reference: Trajectory) -> str:
        """Why the change planned as ``reference`` should not start now (empty: start it);
        a refused change is planned again after :data:`RETRY_PERIOD_S`. Accepts every plan;
        a closed-loop controller asks its safety monitor."""
        return ""

    def accepted(self) -> None:
        """The change just planned by :meth:`plan_change` starts (it passed :meth:`vet`): a
        planner that keeps its plan object commits it here, so that a refused plan never
        becomes the run's plan."""

    def planned_duration_s(self) -> float:
        """Duration of the manoeuvre planned (NaN before there is one)."""
        return math.nan

    def plan_object(self) -> object | None:
        """The planner's own plan, for the run folder's ``plan.png`` (None: no figure)."""
        return None

    def step(self, observation: Observation) -> Action:
        if self.reference is not None:
            if observation.time_s < self._change_end_s:
                return Action.track(self.reference, Phase.LANE_CHANGE, "tracking the plan")
            return self._follow_in_target_lane(observation)
        obs, ego = observation, observation.ego
        leader = obs.surroundings.leader
        following = self.following
        if self.lane_end.ends:  # an acceleration lane is for reaching the target lane's speed
            following = dataclasses.replace(following, desired_speed_mps=desired_speed_mps(
                self.desired_speed_setting_mps, obs.surroundings, self.setup.lane_width_m,
                self.setup.speed_limit_mps))
        accel = max(following.acceleration(ego.speed_mps, leader), self.min_accel_mps2)
        if self.lane_end.ends:  # stop before the lane's end rather than drive off it
            accel = self.lane_end.keep_lane_accel_mps2(ego.front_x_m, ego.speed_mps, accel)
            leader = nearer_obstacle(leader, self.lane_end, ego)
        if leader is not None and (
                leader.gap_m <= self.trigger_gap_m + 1e-9
                or max(-accel, following_decel_mps2(ego.speed_mps, leader))
                >= EARLY_DECISION_DECEL_MPS2):
            self._triggered = True
        ready = True
        if self._triggered:
            if math.isnan(self.first_wish_s):
                self.first_wish_s = obs.time_s
            if self.gap_selection:
                accel, ready = self._line_up(obs, accel)
        keep_lane = keep_lane_reference(obs.time_s, ego.x_m, ego.speed_mps, accel,
                                        self.setup.speed_limit_mps)
        late = self.lane_end.too_late(ego.front_x_m, ego.speed_mps)
        if late:
            self.last_refusal = "too late to change before the lane's end: stopping"
        if ego.x_m < self.setup.change_from_x_m:
            ready = False
            self.last_refusal = (f"the target lane begins at x = "
                                 f"{self.setup.change_from_x_m:.1f} m")
        if self._triggered and ready and obs.time_s >= self._next_attempt_s and not late:
            thresholds = self.lane_end.thresholds(
                self.thresholds, self.lane_end.urgency(ego.front_x_m, ego.speed_mps))
            verdict = (accept_gap(obs.surroundings, ego.speed_mps, thresholds,
                                  EXPECTED_LANE_CHANGE_S)
                       if self.gap_acceptance else GapVerdict(True, "gap acceptance off"))
            if verdict.accepted and leader is not None:
                planned = self._try_plan(obs, leader, keep_lane)
                if planned is not None:
                    return planned
            else:
                self.last_refusal = verdict.reason
        return Action.track(keep_lane, Phase.KEEP_LANE, self.last_refusal or "cruising")

    def _line_up(self, obs: Observation, accel_mps2: float) -> tuple[float, bool]:
        """Choose a gap (:func:`~sumo_lc.controllers.gaps.choose`) and line up with it: the
        keep-lane acceleration (never above the IDM's ``accel_mps2`` behind the leader) and
        whether the gap fits now (then the change may start)."""
        choice = choose(obs.surroundings, obs.ego, self.setup.lane_width_m, self._gap,
                        self.fit_model)
        self._gaps_seen.update(choice.considered)
        if choice.changed and self._gap is not None:
            self.gap_rechoices += 1
        self._gap = choice.chosen.gap.name if choice.chosen is not None else None
        self.last_refusal = choice.note
        if choice.chosen is None:
            return accel_mps2, False
        align = alignment_accel_mps2(choice.chosen, obs.ego, self.fit_model)
        accel = max(min(accel_mps2, align), self.min_accel_mps2)
        return accel, choice.chosen.align_s <= 0.0

    def _follow_in_target_lane(self, obs: Observation) -> Action:
        """After the manoeuvre: drive on along the target lane's centre behind its leader
        (the IDM at the ego's own desired speed, :func:`~sumo_lc.controllers.tactical.
        desired_speed_mps`), until the run ends."""
        ego, leader = obs.ego, obs.surroundings.target_leader
        desired = desired_speed_mps(self.desired_speed_setting_mps, obs.surroundings,
                                    self.setup.lane_width_m, self.setup.speed_limit_mps)
        following = dataclasses.replace(self.following, desired_speed_mps=desired)
        accel = max(following.acceleration(ego.speed_mps, leader), self.min_accel_mps2)
        reference = keep_lane_reference(obs.time_s, ego.x_m, ego.speed_mps, accel,
                                        self.setup.speed_limit_mps, self.setup.lane_width_m)
        return Action.track(reference, Phase.FOLLOW,
                            f"following {leader.veh_id}" if leader else "cruising")

    def _try_plan(self, obs: Observation, leader: Neighbour,
                  keep_lane: Trajectory) -> Action | None:
        self._attempts += 1
        start = time.perf_counter()
        try:
            reference = self.plan_change(obs, leader)
        except InfeasiblePlanError as err:
            self.planning_failures += 1
            if self._attempts == 1 and self.gives_up_without_plan:
                # the run ends here: its planning time is this call's
                self.plan_time_s = time.perf_counter() - start
                self._failure = err
                return Action.give_up(Outcome.INFEASIBLE_PLAN, str(err), keep_lane)
            self.last_refusal = f"no plan, keeping the lane: {err}"
            self._next_attempt_s = obs.time_s + RETRY_PERIOD_S
            return None
        elapsed_s = time.perf_counter() - start
        refusal = (self.lane_end.refusal(reference.x_m, reference.y_m, self.setup.lane_width_m,
                                         obs.ego.width_m, obs.ego.cg_to_front_m)
                   or self.vet(obs, reference))
        if refusal:
            self.last_refusal = refusal
            self._next_attempt_s = obs.time_s + RETRY_PERIOD_S
            return None
        self.accepted()
        self.plan_time_s = elapsed_s  # the plan that started, not a refused attempt
        self.reference = reference
        self.trigger_time_s = obs.time_s
        self._change_end_s = lateral_move_end_s(reference, self.setup.lane_width_m)
        return Action.track(reference, Phase.LANE_CHANGE, "plan accepted")

    def summary(self) -> ControllerSummary:
        return ControllerSummary(trigger_time_s=self.trigger_time_s,
                                 planned_duration_s=self.planned_duration_s(),
                                 plan_time_s=self.plan_time_s, plan=self.plan_object(),
                                 planning_failures=self.planning_failures,
                                 first_wish_time_s=self.first_wish_s,
                                 gaps_considered=len(self._gaps_seen),
                                 gap_rechoices=self.gap_rechoices)
