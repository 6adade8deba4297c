"""What the ego sees each step, from SUMO's vehicle states, in the road frame.

The road frame is the ego lane's: x along the lane from its start, y from its centre line
towards the target lane (to its left, or to its right in the mirrored frame of a change to
the right), so the target lane's centre is at y = W. Pure functions over the facade's
:class:`~sumo_lc.cosim.sumo.facade.SumoVehicle` records: no SUMO calls here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.cosim.sumo.facade import BrakingLimits, SumoVehicle
from sumo_lc.geometry import boxes as geometry
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.kpi import safety


@dataclasses.dataclass(frozen=True)
class _Other:
    """Another vehicle in the road frame (front/rear bumper x, centre y [m], speed [m/s])."""

    veh_id: str
    front_x: float
    rear_x: float
    centre_x: float
    y: float
    yaw: float
    speed: float
    length: float
    width: float


def _in_road_frame(state: SumoVehicle, road: RoadFrame | LaneFrame,
                   front: tuple[float, float, float] | None = None) -> _Other:
    """``state`` in the road frame; ``front``: its front bumper's road pose, if known."""
    fx, fy, yaw = (road.pose_to_road(state.front_x_m, state.front_y_m, state.yaw_rad)
                   if front is None else front)
    half = 0.5 * state.length_m
    cx, cy = fx - half * math.cos(yaw), fy - half * math.sin(yaw)
    return _Other(state.veh_id, fx, fx - state.length_m * math.cos(yaw), cx, cy, yaw,
                  state.speed_mps, state.length_m, state.width_m)


_UNKNOWN_BRAKING = BrakingLimits(math.nan, math.nan)


def _neighbour(o: _Other, gap_m: float, overlap: bool, ahead: bool = True,
               braking: BrakingLimits = _UNKNOWN_BRAKING) -> Neighbour:
    return Neighbour(o.veh_id, gap_m, o.speed, o.front_x, overlap, o.centre_x, o.y, o.yaw,
                     o.length, o.width, ahead, decel_mps2=braking.decel_mps2,
                     emergency_decel_mps2=braking.emergency_decel_mps2)


def perceive(
    ego: EgoBody,
    states: Sequence[SumoVehicle],
    road: RoadFrame | LaneFrame,
    lane_width_m: float,
    leader_id: str | None,
    ego_id: str,
    sensor_range_m: float = 250.0,
    braking_of: Callable[[str], BrakingLimits] | None = None,
) -> Surroundings:
    """Every vehicle in range; from them the leader, the target-lane leader and follower;
    and any overlap with the ego. ``braking_of(veh_id)`` gives a vehicle's vType braking
    (``decel_mps2``, ``emergency_decel_mps2`` of its :class:`Neighbour`; unknown without it).

    Every vehicle whose front bumper is within ``sensor_range_m`` of the ego's CoM along the
    road is in :attr:`~sumo_lc.controllers.interface.Surroundings.vehicles` (nearest first),
    its gap measured ahead when its centre is ahead of the ego's CoM, behind otherwise
    (:attr:`~sumo_lc.controllers.interface.Neighbour.ahead`; non-positive alongside).
    ``leader_id`` None (``road.trigger = 'slower_vehicle'``): the leader is whichever vehicle
    ahead overlaps the ego's footprint across the road with the smallest gap.
    The scenario leader counts (as ``leader``) only while its footprint overlaps the ego's
    across the road: once the ego has moved beside it there is no rear-end conflict left.
    Overlap across the road and the gap of a vehicle so overlapping come from the oriented
    footprints (:func:`sumo_lc.kpi.safety.footprint_shifts_m`: how far the ego's footprint
    must move along the road to touch the other's), so a gap <= 0 is exactly the collision
    check's overlap; other vehicles' gaps are bumper to bumper along the road.
    A vehicle is in the target lane when any of its footprint is (its centre within half a
    lane plus its lateral reach of y = W: a car moving in from the ego's lane counts from its
    first centimetre over the lane line); it leads
    when its rear is ahead of the ego's front, follows when its front is behind the ego's rear
    (a vehicle alongside is neither, and makes the target lane unavailable through a negative
    gap: see :func:`sumo_lc.controllers.decision.accept_gap`). Plain Python: a sensor sees a handful
    of vehicles, for which numpy's per-call overhead would dominate.
    """
    ego_front, ego_rear = ego.front_x_m, ego.rear_x_m
    to_centre = ego.cg_to_front_m - 0.5 * ego.length_m  # CoM to the footprint's centre
    ego_cx = ego.x_m + to_centre * math.cos(ego.yaw_rad)
    ego_cy = ego.y_m + to_centre * math.sin(ego.yaw_rad)
    ego_reach = 0.5 * math.hypot(ego.length_m, ego.width_m) + ego.length_m
    leader = None
    touching: list[_Other] = []
    seen: list[tuple[float, Neighbour]] = []
    fronts = _fronts_along(states, road)
    for state in states:
        if state.veh_id == ego_id or (fronts is not None and state.veh_id not in fronts):
            continue  # the ego, or a vehicle off the ego lane's frame (not on its road)
        o = _in_road_frame(state, road, None if fronts is None else fronts[state.veh_id])
        if abs(o.front_x - ego.x_m) >= sensor_range_m:
            continue
        lo, hi = safety.footprint_shifts_m(ego_cx, ego_cy, ego.yaw_rad, ego.length_m,
                                           ego.width_m, o.centre_x, o.y, o.yaw, o.length,
                                           o.width)
        overlap = lo <= hi  # the footprints overlap across the road
        ahead_gap, behind_gap = ((lo, -hi) if overlap
                                 else (o.rear_x - ego_front, ego_rear - o.front_x))
        is_ahead = o.centre_x >= ego.x_m
        braking = _UNKNOWN_BRAKING if braking_of is None else braking_of(o.veh_id)
        seen.append((abs(o.front_x - ego.x_m),
                     _neighbour(o, ahead_gap if is_ahead else behind_gap, overlap, is_ahead,
                                braking)))
        leads = (o.veh_id == leader_id if leader_id is not None  # the scripted leader, or
                 else is_ahead and (leader is None or ahead_gap < leader.gap_m))  # the nearest
        if leads and overlap and hi > 0:  # not wholly behind the ego
            leader = _neighbour(o, ahead_gap, True, True, braking)
        if math.hypot(o.centre_x - ego.x_m, o.y - ego.y_m) < ego_reach + o.length:
            touching.append(o)
    partner = None
    if touching:
        box = geometry.OrientedBox.from_reference(
            ego.x_m, ego.y_m, ego.yaw_rad, ego.length_m, ego.width_m, ego.cg_to_front_m)
        others = geometry.OrientedBox(
            np.array([o.centre_x for o in touching]), np.array([o.y for o in touching]),
            np.array([o.yaw for o in touching]), np.array([o.length for o in touching]),
            np.array([o.width for o in touching]))
        hits = np.flatnonzero(geometry.boxes_overlap(box, others))
        partner = touching[int(hits[0])].veh_id if hits.size else None
    seen.sort(key=lambda pair: pair[0])
    vehicles = tuple(n for _, n in seen)
    return Surroundings(leader, *target_lane_slots(vehicles, lane_width_m), partner, vehicles)


def _fronts_along(states: Sequence[SumoVehicle], road: RoadFrame | LaneFrame
                  ) -> dict[str, tuple[float, float, float]] | None:
    """Every vehicle's front-bumper pose in a lane's frame, with one projection for all,
    for those inside the lane's projection domain (None on a rigid frame, where each pose
    is a few float operations)."""
    if not isinstance(road, LaneFrame):
        return None
    if not states:
        return {}
    inside, x, y, yaw = road.poses_in_domain(np.array([v.front_x_m for v in states]),
                                             np.array([v.front_y_m for v in states]),
                                             np.array([v.yaw_rad for v in states]))
    return {states[int(k)].veh_id: (float(a), float(b), float(c))
            for k, a, b, c in zip(inside, x, y, yaw, strict=True)}


def target_lane_slots(vehicles: tuple[Neighbour, ...],
                      lane_width_m: float) -> tuple[Neighbour | None, Neighbour | None]:
    """The target lane's (lane 1's) leader and follower slots derived from every vehicle in
    range: a vehicle alongside is the leader with gap -1 (it blocks the change), else the
    nearest wholly ahead; the follower is the nearest wholly behind."""
    lanes = Surroundings(None, None, None, None, vehicles)
    alongside = lanes.alongside_in(1, lane_width_m)
    leader = (dataclasses.replace(alongside[0], gap_m=-1.0, ahead=True) if alongside
              else lanes.leader_in(1, lane_width_m))
    return leader, lanes.follower_in(1, lane_width_m)
