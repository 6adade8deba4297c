"""The paper's controllers: the cubic 3-D Bezier plan (Eq. 9-41) tracked by the MPC.

``bezier-variable`` plans the speed on the Z axis by SQP (Eq. 26-41); ``bezier-constant`` keeps
every z = v0 (the paper's comparison). Both keep the lane until the trigger gap, accept the
target lane, then plan from the ego's state (the paper's start state: on the lane centre,
heading straight) and track the plan (:class:`~sumo_lc.controllers.lane_change.
TriggeredLaneChange`). With ``planner.replan_period`` = 0 that plan is followed to its end
(the paper); with a positive period a :class:`~sumo_lc.controllers.closed_loop.
ChangeSupervisor` re-plans, monitors, cancels, aborts or brakes until the lateral move is over.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

from sumo_lc.controllers import monitor
from sumo_lc.controllers.closed_loop import ChangeSupervisor, ClosedLoopStats, Manoeuvre, Mode
from sumo_lc.controllers.interface import (
    Action,
    ControllerSummary,
    Neighbour,
    Observation,
    Phase,
    RunSetup,
)
from sumo_lc.controllers.lane_change import (
    LANE_END_ID,
    TriggeredLaneChange,
    lateral_move_end_s,
)
from sumo_lc.controllers.monitor import AccelerationEstimator
from sumo_lc.controllers.references import placed_at
from sumo_lc.controllers.tactical import (
    closing_on,
    comfort_config,
    desired_speed_mps,
    entering,
    entry_speed_mps,
    follower_closing_fast,
    has_time_to_spare,
)
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning.lateral_return import lateral_return
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import Plan, plan_manoeuvre
from sumo_lc.planning.replan import Replan, StartState, replan
from sumo_lc.planning.trajectory import Trajectory

RETRY_AFTER_CANCEL_S = 2.0
"""After a cancelled change the ego keeps its lane this long before it tries again [s]."""
VETO = "veto"
"""The ``monitor_decisions`` key counting changes planned but not started (:meth:`~
BezierController.vet`; the monitor's own decisions are :class:`~sumo_lc.controllers.monitor.
Decision` values)."""
START_MARGIN_M = 5.0
"""A change starts only with this much to spare over the RSS distance of the vehicles behind
(:attr:`~sumo_lc.controllers.monitor.MonitorVerdict.behind_margin_m`) [m]; it is cancelled
once that margin is negative. The band between the two keeps the tracked follower's
acceleration estimate (a few tenths of m/s^2 either way, which over a 2 s prediction moves
its RSS distance by several metres) from cancelling a change the period after it started."""
LANE_END_GAP_SHARES = (1.0, 0.8, 0.6, 0.45, 0.3)
"""The shares of the distance to the end of the ego's lane at which a mandatory change plans
around that end as a stopped obstacle, tried in turn (:meth:`BezierController.
_plan_before_lane_end`)."""
MIN_CLOSING_SPEED_MPS = 0.5
"""A change behind a leader the ego already matches in speed is planned as if closing this fast:
the method needs v0 > vf, and the path depends on vf only through kd."""


class BezierController(TriggeredLaneChange):
    """The paper's planner with the speed mode :attr:`velocity_mode` (overriding the
    scenario's ``planner.velocity_mode``)."""

    velocity_mode: ClassVar[str]

    def reset(self, setup: RunSetup) -> None:
        super().reset(setup)
        scenario = setup.scenario
        self.config = dataclasses.replace(
            scenario.planner, velocity_mode=self.velocity_mode).resolved(setup.speed_limit_mps)
        self.plan: Plan | None = None
        self._candidate: Plan | None = None
        self._accelerate_from_s: float | None = None
        """When the candidate change accelerates towards the entry speed (None: the joint)."""
        self._vetoes = 0
        self.replan_period_s = scenario.planner.replan_period
        # the closed loop plans within comfort limits when there is time to spare
        self.comfort_config = (comfort_config(self.config) if self.replan_period_s > 0
                               else None)
        self.active_config = self._candidate_config = self.config
        # the closed loop drives on without a plan (keeps its lane, tries again)
        self.gives_up_without_plan = self.replan_period_s <= 0
        self.gap_selection = self.replan_period_s > 0  # choose a gap, line up with it
        self.supervisor: ChangeSupervisor | None = None
        self.estimator = AccelerationEstimator()
        self._stats: list[ClosedLoopStats] = []

    def _situation(self, speed_mps: float, leader: Neighbour, lane_width_m: float) -> Situation:
        scenario = self.setup.scenario
        return Situation(
            ego_speed_mps=speed_mps,
            leader_speed_mps=min(leader.speed_mps, speed_mps - MIN_CLOSING_SPEED_MPS),
            gap_m=leader.gap_m, cg_to_front_m=scenario.ego.cg_to_front,
            vehicle_width_m=max(scenario.ego.width, scenario.leader.width),
            lane_width_m=lane_width_m)

    def plan_change(self, observation: Observation, leader: Neighbour) -> Trajectory:
        if leader.veh_id != LANE_END_ID:
            return self._plan_around(observation, leader)
        return self._plan_before_lane_end(observation, leader)

    def _plan_before_lane_end(self, observation: Observation, end: Neighbour) -> Trajectory:
        """A mandatory change that has left the ending lane by its stop point
        (:meth:`~sumo_lc.controllers.mandatory.LaneEnd.refusal`): planned around the lane's
        end as a stopped obstacle (Eq. 14-15), brought nearer (:data:`LANE_END_GAP_SHARES`
        of its gap) until the plan's footprint is out of the lane there. The paper's plan
        clears an obstacle by its safety circle at the obstacle and finishes its lateral move
        beyond it (P2), so a plan around the end itself would still be in the lane at the
        end. The last plan tried when none is out in time (its refusal then keeps the lane);
        :class:`~sumo_lc.errors.InfeasiblePlanError` when none exists."""
        ego, failure, reference = observation.ego, None, None
        for share in LANE_END_GAP_SHARES:
            try:
                reference = self._plan_around(
                    observation, dataclasses.replace(end, gap_m=end.gap_m * share))
            except InfeasiblePlanError as err:
                failure = err
                continue
            if not self.lane_end.refusal(reference.x_m, reference.y_m, self.setup.lane_width_m,
                                         ego.width_m, ego.cg_to_front_m):
                return reference
        if reference is None:
            assert failure is not None  # every share was tried
            raise failure
        return reference

    def _plan_around(self, observation: Observation, leader: Neighbour) -> Trajectory:
        ego = observation.ego
        situation = self._situation(ego.speed_mps, leader, self.setup.lane_width_m)
        config = self.config
        comfortable = self.comfort_config
        if (comfortable is not None and has_time_to_spare(ego.speed_mps, leader)
                and not follower_closing_fast(observation.surroundings, ego.speed_mps,
                                              self.setup.lane_width_m)):
            try:  # time to spare: a comfortable change, the evasive limits only if none
                plan = plan_manoeuvre(situation, comfortable)
                config = comfortable
            except InfeasiblePlanError:
                plan = plan_manoeuvre(situation, config)
        else:
            plan = plan_manoeuvre(situation, config)
        self._candidate = plan
        self._candidate_config = config
        tail_s = max(self.setup.end_time_s - observation.time_s, 0.0) + 1.0
        reference = placed_at(plan.sample(self.setup.step_s, tail_s=tail_s),
                              observation.time_s, ego.x_m)
        if self.replan_period_s <= 0:
            return reference  # the paper's plan, as planned
        # the closed loop enters at the lane's speed: what the monitor vets is what it drives
        # towards the entry speed from the end of the collision avoidance, or at once when
        # the ego is not closing on its leader (then it has nothing to evade by braking)
        self._accelerate_from_s = (
            observation.time_s if not closing_on(ego.speed_mps, leader)
            else observation.time_s + plan.collision_avoidance_time_s)
        return entering(reference, self._accelerate_from_s,
                        self._entry_speed(observation), self.config.ax_max,
                        self.config.lateral_accel_limit_mps2)

    def vet(self, observation: Observation, reference: Trajectory) -> str:
        """In the closed loop, the safety monitor's refusal of a change it would cancel at
        once (a target-lane vehicle too close for RSS before the crossing), or whose margin
        over the RSS distance of the vehicles behind is under :data:`START_MARGIN_M`: the ego
        keeps its lane and plans again, instead of starting and turning back."""
        if self.replan_period_s <= 0:
            return ""
        verdict = monitor.check(reference, observation.time_s, observation.ego,
                                observation.surroundings, self.estimator.estimates(),
                                self.setup.lane_width_m, self.setup.scenario.monitor,
                                end_s=lateral_move_end_s(reference, self.setup.lane_width_m),
                                leader_margin_m=self.config.min_reserved_distance)
        if verdict.decision is monitor.Decision.CANCEL:
            self._vetoes += 1
            return f"not started, the monitor would cancel it: {verdict.reason}"
        if verdict.behind_margin_m < START_MARGIN_M:
            self._vetoes += 1
            return (f"not started, {verdict.behind_margin_m:.1f} m above the follower's RSS "
                    f"distance, less than the {START_MARGIN_M:g} m a start needs: "
                    f"{verdict.reason}")
        return ""

    def _lane_end_refusal(self, reference: Trajectory) -> str:
        """Why ``reference`` is still in the ending lane at its stop point (empty: it is
        not; :meth:`~sumo_lc.controllers.mandatory.LaneEnd.refusal`)."""
        ego = self.setup.scenario.ego
        return self.lane_end.refusal(reference.x_m, reference.y_m, self.setup.lane_width_m,
                                     ego.width, ego.cg_to_front)

    def _entry_speed(self, obs: Observation) -> float:
        """The speed to enter the target lane at (:func:`~sumo_lc.controllers.tactical.
        entry_speed_mps`, towards the ego's desired speed there)."""
        desired = desired_speed_mps(self.desired_speed_setting_mps, obs.surroundings,
                                    self.setup.lane_width_m, self.setup.speed_limit_mps)
        return entry_speed_mps(obs.surroundings, self.setup.lane_width_m, desired,
                               self.config.v_max)

    def accepted(self) -> None:
        self.plan = self._candidate
        self.active_config = self._candidate_config

    def _replan(self, start: StartState, target_y_m: float, leader: Neighbour | None,
                previous: Manoeuvre | None) -> Manoeuvre:
        """The change re-planned from ``start`` (a Bezier re-plan), or for a cancel (target
        the origin lane) the quintic return of :mod:`sumo_lc.planning.lateral_return`: no
        curvature-continuous Bezier return exists while the path still turns left."""
        if target_y_m != self.setup.lane_width_m:
            try:
                return lateral_return(start, target_y_m, self.active_config)
            except InfeasiblePlanError:
                if self.active_config is self.config:
                    raise
                # a return is evasive: the evasive limits when the comfortable ones cannot
                return lateral_return(start, target_y_m, self.config)
        situation = (None if leader is None or leader.gap_m <= 0
                     or start.speed_mps <= MIN_CLOSING_SPEED_MPS
                     else self._situation(start.speed_mps, leader, target_y_m))
        continued = previous if isinstance(previous, Plan | Replan) else None
        return replan(start, target_y_m, situation, self.active_config, continued)

    def step(self, observation: Observation) -> Action:
        if self.replan_period_s <= 0:
            return super().step(observation)
        self.estimator.update(observation.surroundings, observation.time_s)
        sup = self.supervisor
        if sup is None:
            action = super().step(observation)
            if self.reference is not None and action.phase is Phase.LANE_CHANGE:
                assert self.plan is not None  # a reference is always a plan's
                sup = self.supervisor = ChangeSupervisor(
                    self.reference, self.plan, observation, self._replan,
                    lane_width_m=self.setup.lane_width_m, step_s=self.setup.step_s,
                    replan_period_s=self.replan_period_s,
                    tail_s=max(self.setup.end_time_s - observation.time_s, 0.0) + 1.0,
                    config=self.setup.scenario.monitor,
                    max_brake_mps2=min(self.setup.scenario.monitor.max_brake,
                                       -self.setup.scenario.controller.min_accel),
                    collision_avoidance_end_s=observation.time_s
                    + self.plan.collision_avoidance_time_s,
                    leader_margin_m=self.config.min_reserved_distance,
                    estimator=self.estimator, entry_speed=self._entry_speed,
                    accelerate_from_s=self._accelerate_from_s,
                    ax_max_mps2=self.config.ax_max,
                    ay_max_mps2=self.config.lateral_accel_limit_mps2,
                    refuse=self._lane_end_refusal if self.lane_end.ends else None,
                    origin_lane_end=self.lane_end if self.lane_end.ends else None)
            return action
        if sup.finished:
            if sup.mode is Mode.CANCEL:  # back in the origin lane: keep it, try again later
                self._stats.append(sup.stats())
                self.supervisor, self.reference = None, None
                self._next_attempt_s = observation.time_s + RETRY_AFTER_CANCEL_S
                return super().step(observation)
            return self._follow_in_target_lane(observation)
        reference = sup.step(observation)
        self.reference = reference
        return Action.track(reference, sup.phase, sup.note)

    def summary(self) -> ControllerSummary:
        base = super().summary()
        stats = self._stats + ([self.supervisor.stats()] if self.supervisor else [])
        if not stats and not self._vetoes:
            return base
        total = ClosedLoopStats.merged(stats)
        decisions = total.decisions | ({VETO: self._vetoes} if self._vetoes else {})
        return dataclasses.replace(
            base, replans=total.replans, replan_time_median_s=total.replan_time_median_s,
            replan_time_p99_s=total.replan_time_p99_s,
            monitor_decisions=tuple(sorted(decisions.items())))

    def planned_duration_s(self) -> float:
        return self.plan.manoeuvre_time_s if self.plan is not None else math.nan

    def plan_object(self) -> Plan | None:
        return self.plan


class BezierVariable(BezierController):
    """``bezier-variable``: the paper's planner, speed planned by SQP (Eq. 26-41)."""

    velocity_mode = "variable"


class BezierConstant(BezierController):
    """``bezier-constant``: the paper's planner at constant speed (every z = v0)."""

    velocity_mode = "constant"
