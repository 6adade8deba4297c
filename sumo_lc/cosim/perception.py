"""What the ego sees each step, from SUMO's vehicle states, in the road frame.

The road frame is the ego lane's: x along the lane from its start, y to the left of its
centre line, so the target lane's centre is at y = W. Pure functions over the facade's
:class:`~sumo_lc.cosim.sumo.facade.SumoVehicle` records: no SUMO calls here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.geometry import boxes as geometry
from sumo_lc.geometry.frames import RoadFrame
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


def _in_road_frame(state: SumoVehicle, road: RoadFrame) -> _Other:
    fx, fy, yaw = road.pose_to_road(state.front_x_m, state.front_y_m, state.yaw_rad)
    half = 0.5 * state.length_m
    cx, cy = fx - half * math.cos(yaw), fy - half * math.sin(yaw)
    return _Other(state.veh_id, fx, fx - state.length_m * math.cos(yaw), cx, cy, yaw,
                  state.speed_mps, state.length_m, state.width_m)


def _neighbour(o: _Other, gap_m: float, overlap: bool) -> Neighbour:
    return Neighbour(o.veh_id, gap_m, o.speed, o.front_x, overlap, o.centre_x, o.y, o.yaw,
                     o.length, o.width)


def perceive(
    ego: EgoBody,
    states: Sequence[SumoVehicle],
    road: RoadFrame,
    lane_width_m: float,
    leader_id: str,
    ego_id: str,
    sensor_range_m: float = 250.0,
) -> Surroundings:
    """The leader, the target-lane leader and follower, and any overlap with the ego.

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
    leader = target_leader = target_follower = None
    touching: list[_Other] = []
    for state in states:
        if state.veh_id == ego_id:
            continue
        o = _in_road_frame(state, road)
        if abs(o.front_x - ego.x_m) >= sensor_range_m:
            continue
        lo, hi = safety.footprint_shifts_m(ego_cx, ego_cy, ego.yaw_rad, ego.length_m,
                                           ego.width_m, o.centre_x, o.y, o.yaw, o.length,
                                           o.width)
        overlap = lo <= hi  # the footprints overlap across the road
        ahead_gap, behind_gap = ((lo, -hi) if overlap
                                 else (o.rear_x - ego_front, ego_rear - o.front_x))
        if o.veh_id == leader_id and overlap and hi > 0:  # not wholly behind the ego
            leader = _neighbour(o, ahead_gap, True)
        reach = 0.5 * (o.length * abs(math.sin(o.yaw)) + o.width * abs(math.cos(o.yaw)))
        if abs(o.y - lane_width_m) < 0.5 * lane_width_m + reach:  # any of it in the lane
            if ahead_gap <= 0 and behind_gap <= 0:  # alongside: blocks the change
                ahead_gap = -1.0
            if ahead_gap <= 0 < behind_gap:
                if target_follower is None or behind_gap < target_follower.gap_m:
                    target_follower = _neighbour(o, behind_gap, overlap)
            elif target_leader is None or ahead_gap < target_leader.gap_m:
                target_leader = _neighbour(o, ahead_gap, overlap)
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
    return Surroundings(leader, target_leader, target_follower, partner)
