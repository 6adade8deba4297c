"""The paper's controllers: the cubic 3-D Bezier plan (Eq. 9-41) tracked by the MPC.

``bezier-variable`` plans the speed on the Z axis by SQP (Eq. 26-41); ``bezier-constant`` keeps
every z = v0 (the paper's comparison). Both keep the lane until the trigger gap, accept the
target lane, then plan once from the ego's state (the paper's start state: on the lane centre,
heading straight) and track the plan (:class:`~sumo_lc.controllers.lane_change.
TriggeredLaneChange`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

from sumo_lc.controllers.interface import Neighbour, Observation, RunSetup
from sumo_lc.controllers.lane_change import TriggeredLaneChange
from sumo_lc.controllers.references import placed_at
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import Plan, plan_manoeuvre
from sumo_lc.planning.trajectory import Trajectory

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
        self.config = dataclasses.replace(scenario.planner, velocity_mode=self.velocity_mode)
        self.plan: Plan | None = None

    def plan_change(self, observation: Observation, leader: Neighbour) -> Trajectory:
        scenario, ego = self.setup.scenario, observation.ego
        situation = Situation(
            ego_speed_mps=ego.speed_mps,
            leader_speed_mps=min(leader.speed_mps, ego.speed_mps - MIN_CLOSING_SPEED_MPS),
            gap_m=leader.gap_m, cg_to_front_m=scenario.ego.cg_to_front,
            vehicle_width_m=max(scenario.ego.width, scenario.leader.width),
            lane_width_m=self.setup.lane_width_m)
        plan = plan_manoeuvre(situation, self.config)
        self.plan = plan
        tail_s = max(self.setup.end_time_s - observation.time_s, 0.0) + 1.0
        return placed_at(plan.sample(self.setup.step_s, tail_s=tail_s), observation.time_s,
                         ego.x_m)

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
