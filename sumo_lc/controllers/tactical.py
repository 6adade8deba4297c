"""The speeds of a lane change in traffic: at which speed to enter the target lane, and which
speed to keep after the change.

Pure functions of the step's :class:`~sumo_lc.controllers.interface.Surroundings` (every
vehicle in range, sorted by lane) and the scenario's settings.

* **The lane's flow** (:func:`lane_flow_speed_mps`): the mean speed of the vehicles in a lane
  within sensor range (None with nobody there).
* **The desired speed after the change** (:func:`desired_speed_mps`): ``ego.desired_speed``
  when given, else the target lane's flow, at most the road's speed limit, the limit itself
  with nobody in the lane. The ego drives on with the IDM at that speed, not at the plan's
  final speed: a change into a lane flowing at 28 m/s that ended at 9.5 m/s would otherwise
  stay slow and make every follower brake.
* **Urgency** (:func:`has_time_to_spare`, :func:`comfort_config`): a change whose TTC to
  the leader leaves :data:`TIME_TO_SPARE_FACTOR` times :data:`COMFORT_CHANGE_S` is planned
  with the lateral acceleration limited to :data:`COMFORT_AY_MPS2` (and ``planner.ax_max``
  kept), the evasive ``planner.ay_max`` only when no comfortable plan exists, the TTC is
  short, or the target lane's nearest follower closes on the ego by at least
  :data:`FAST_FOLLOWER_CLOSING_MPS` (:func:`follower_closing_fast`): SUMO's followers respond
  to a vehicle driven by position once its centre is in their lane, so every second spent
  moving across costs the gap the closing speed times a second. The paper's cases (TTC
  2.6 s at 72 km/h behind 30 km/h from 30 m) stay evasive.
* **The entry speed** (:func:`entry_speed_mps`): during the change the ego accelerates (at most
  at ``planner.ax_max``) towards the speed of the gap it enters: the target-lane leader's
  speed if there is one, else the desired speed; never above the plan's ``v_max``. It
  accelerates from the end of the plan's collision avoidance when it is closing on its
  leader (:func:`closing_on`), else from the change's start: behind a leader at its own
  speed there is nothing to evade by waiting, and a slow ego entering a fast lane needs
  every m/s before the follower sees it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.controllers.interface import Neighbour, Surroundings
from sumo_lc.controllers.references import towards_speed
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.trajectory import Trajectory

TARGET_LANE = 1
"""The target lane's index (lane 0 is the ego's; lane k spans ((k - 1/2) W, (k + 1/2) W))."""
COMFORT_AY_MPS2 = 1.5
"""The comfortable lateral acceleration limit of a change with time to spare [m/s^2]: a plan
whose peak is 1.5 m/s^2 lasts several seconds, and UN R79's 0.5 Hz filter then reads about
1 m/s^2 or less (the highway scenarios: docs/closed-loop.md)."""
COMFORT_CHANGE_S = 5.0
"""About how long a comfortable change takes [s]."""
TIME_TO_SPARE_FACTOR = 1.5
"""A change has time to spare when the TTC to the leader exceeds this times
:data:`COMFORT_CHANGE_S`."""


def lane_flow_speed_mps(surroundings: Surroundings, lane: int,
                        lane_width_m: float) -> float | None:
    """Mean speed of the vehicles occupying ``lane`` within sensor range [m/s] (None: none)."""
    speeds = [n.speed_mps for n in surroundings.in_lane(lane, lane_width_m)]
    return sum(speeds) / len(speeds) if speeds else None


def desired_speed_mps(setting_mps: float, surroundings: Surroundings, lane_width_m: float,
                      speed_limit_mps: float) -> float:
    """The ego's desired speed in the target lane [m/s]: ``setting_mps`` (``ego.desired_speed``)
    when positive, else the target lane's flow capped at ``speed_limit_mps`` (the limit with
    nobody in the lane)."""
    if setting_mps > 0.0:
        return setting_mps
    flow = lane_flow_speed_mps(surroundings, TARGET_LANE, lane_width_m)
    return speed_limit_mps if flow is None else min(flow, speed_limit_mps)


def entry_speed_mps(surroundings: Surroundings, lane_width_m: float, desired_mps: float,
                    v_max_mps: float) -> float:
    """The speed to enter the target lane at [m/s]: its leader's (the gap's front) if there is
    one, else ``desired_mps``; at most ``v_max_mps``."""
    leader = surroundings.leader_in(TARGET_LANE, lane_width_m) or surroundings.target_leader
    speed = leader.speed_mps if leader is not None and leader.gap_m > 0 else desired_mps
    return max(0.0, min(speed, desired_mps, v_max_mps))


def lateral_speed_cap_mps(reference: Trajectory, from_time_s: float,
                          lateral_accel_limit_mps2: float) -> float:
    """The highest constant speed at which the rest of ``reference``'s path (from
    ``from_time_s``) keeps |kappa| v^2 within ``lateral_accel_limit_mps2`` [m/s] (inf on a
    straight path)."""
    rest = reference.time_s >= from_time_s - 1e-9
    kappa = float(np.abs(reference.curvature_1pm[rest]).max()) if rest.any() else 0.0
    return math.sqrt(lateral_accel_limit_mps2 / kappa) if kappa > 1e-9 else math.inf


def entering(reference: Trajectory, joint_time_s: float, entry_speed: float, ax_max_mps2: float,
             ay_max_mps2: float) -> Trajectory:
    """``reference`` accelerating from ``joint_time_s`` (the end of its collision avoidance:
    before it the ego is still evading its leader) towards ``entry_speed`` [m/s] at
    ``ax_max_mps2``, on the same path, no faster than keeps |kappa| v^2 within
    ``ay_max_mps2``; unchanged when the entry speed is not faster than the reference there."""
    start = max(joint_time_s, float(reference.time_s[0]))
    speed_there = float(reference.columns_at(start, ("speed_mps",))[0, 0])
    target = min(entry_speed, lateral_speed_cap_mps(reference, start, ay_max_mps2))
    if target <= speed_there + 0.1:
        return reference
    return towards_speed(reference, start, target, ax_max_mps2)


def has_time_to_spare(ego_speed_mps: float, leader: Neighbour) -> bool:
    """Whether the TTC to ``leader`` (inf when not closing) leaves time for a comfortable
    change: TTC > :data:`TIME_TO_SPARE_FACTOR` x :data:`COMFORT_CHANGE_S`."""
    closing = ego_speed_mps - leader.speed_mps
    ttc = leader.gap_m / closing if closing > 0.0 else math.inf
    return ttc > TIME_TO_SPARE_FACTOR * COMFORT_CHANGE_S


def comfort_config(config: PlannerConfig) -> PlannerConfig:
    """``config`` with ``ay_max`` at most :data:`COMFORT_AY_MPS2`."""
    return dataclasses.replace(config, ay_max=min(config.ay_max, COMFORT_AY_MPS2))


FAST_FOLLOWER_CLOSING_MPS = 8.0
"""A change into a lane whose follower closes on the ego by at least this [m/s] is planned
with the evasive limits: every second the ego spends moving across before the follower sees
it in its lane costs that many metres of the gap."""
LEADER_CLOSING_MPS = 0.5
"""The ego closes on its leader when faster than it by more than this [m/s]."""


def follower_closing_fast(surroundings: Surroundings, ego_speed_mps: float,
                          lane_width_m: float) -> bool:
    """Whether the nearest vehicle behind the ego in the target lane closes on it by at least
    :data:`FAST_FOLLOWER_CLOSING_MPS`."""
    behind = [n for n in surroundings.in_lane(TARGET_LANE, lane_width_m) if not n.ahead]
    if surroundings.target_follower is not None:
        behind.append(surroundings.target_follower)
    if not behind:
        return False
    nearest = max(behind, key=lambda n: n.front_x_m)
    return nearest.speed_mps - ego_speed_mps >= FAST_FOLLOWER_CLOSING_MPS


def closing_on(ego_speed_mps: float, leader: Neighbour) -> bool:
    """Whether the ego is faster than its leader by more than :data:`LEADER_CLOSING_MPS`:
    then it accelerates into the target lane only from the end of its collision avoidance."""
    return ego_speed_mps > leader.speed_mps + LEADER_CLOSING_MPS
