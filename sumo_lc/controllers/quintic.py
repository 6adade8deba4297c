"""``quintic``: the classic polynomial lane change (Werling et al. 2010; Nelson 1989).

The lateral offset is a quintic in time with zero lateral speed and acceleration at both ends,
y(t) = W (10 s^3 - 15 s^4 + 6 s^5), s = t / T, at the ego's speed when it starts; the duration
T is the shortest that keeps the peak lateral acceleration W 10 / (sqrt(3) T^2) within
``planner.ay_max`` (and at least ``planner.time_min``). Tracked by the same MPC as the Bezier
plans. Written only against the public interface: a baseline, and the example of a planner
that plugs into :class:`~sumo_lc.controllers.lane_change.TriggeredLaneChange`.
"""

from __future__ import annotations

import math

from sumo_lc.controllers.interface import Neighbour, Observation, RunSetup
from sumo_lc.controllers.lane_change import TriggeredLaneChange
from sumo_lc.controllers.references import placed_at
from sumo_lc.planning.quintic import quintic_lane_change
from sumo_lc.planning.trajectory import Trajectory

PEAK_LATERAL_ACCEL_FACTOR = 10.0 / math.sqrt(3.0)
"""max |y''| of the quintic move is this times W / T^2 (at s = 1/2 +- sqrt(3)/6)."""


def quintic_duration_s(lane_width_m: float, ay_max_mps2: float, time_min_s: float) -> float:
    """The shortest T [s] whose quintic peak lateral acceleration is ``ay_max_mps2``."""
    return max(math.sqrt(PEAK_LATERAL_ACCEL_FACTOR * lane_width_m / ay_max_mps2), time_min_s)


class QuinticLaneChange(TriggeredLaneChange):
    """Quintic-in-time lateral move at constant speed, duration from ``planner.ay_max``."""

    def reset(self, setup: RunSetup) -> None:
        super().reset(setup)
        planner = setup.scenario.planner
        self.duration_s = quintic_duration_s(setup.lane_width_m, planner.ay_max,
                                             planner.time_min)
        self.planned = False

    def plan_change(self, observation: Observation, leader: Neighbour) -> Trajectory:
        tail_s = max(self.setup.end_time_s - observation.time_s - self.duration_s, 0.0) + 1.0
        move = quintic_lane_change(observation.ego.speed_mps, self.duration_s,
                                   lateral_m=self.setup.lane_width_m, dt_s=self.setup.step_s,
                                   tail_s=tail_s)
        self.planned = True
        return placed_at(move, observation.time_s, observation.ego.x_m)

    def planned_duration_s(self) -> float:
        return self.duration_s if self.planned else math.nan
