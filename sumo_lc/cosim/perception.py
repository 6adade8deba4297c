"""What the ego sees each step, from SUMO's vehicle states, in the road frame.

The road frame is the ego lane's: x along the lane from its start, y to the left of its
centre line, so the target lane's centre is at y = W. Pure functions over the facade's
:class:`~sumo_lc.cosim.sumo_facade.VehicleState` records: no SUMO calls here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from sumo_lc import geometry
from sumo_lc.cosim.sumo_facade import VehicleState
from sumo_lc.network import EgoFrame


@dataclasses.dataclass(frozen=True)
class EgoBody:
    """The ego in the road frame: CoM position [m], yaw [rad], speed [m/s], dimensions [m]."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    length_m: float
    width_m: float
    cg_to_front_m: float

    @property
    def front_x_m(self) -> float:
        return self.x_m + self.cg_to_front_m * math.cos(self.yaw_rad)

    @property
    def rear_x_m(self) -> float:
        return self.x_m - (self.length_m - self.cg_to_front_m) * math.cos(self.yaw_rad)


@dataclasses.dataclass(frozen=True)
class Neighbour:
    """Another vehicle relative to the ego: bumper-to-bumper gap [m] (along the road) and
    its speed [m/s]; its front bumper's road x [m]."""

    veh_id: str
    gap_m: float
    speed_mps: float
    front_x_m: float
    overlaps_laterally: bool = True
    """Whether its footprint overlaps the ego's across the road: only then is the gap a
    longitudinal conflict (TTC, headway and DRAC are measured only then)."""


@dataclasses.dataclass(frozen=True)
class Surroundings:
    """The scenario leader and the target-lane neighbours at one step (``None``: none)."""

    leader: Neighbour | None
    """The scenario's leader while it overlaps the ego laterally (a longitudinal conflict)."""
    target_leader: Neighbour | None
    target_follower: Neighbour | None
    collision_partner: str | None
    """Id of a vehicle whose footprint overlaps the ego's (oriented rectangles), if any."""


@dataclasses.dataclass(frozen=True)
class _Others:
    ids: list[str]
    front_x: np.ndarray
    rear_x: np.ndarray
    y: np.ndarray
    speed: np.ndarray
    boxes: geometry.OrientedBox


def _in_road_frame(states: Sequence[VehicleState], road: EgoFrame) -> _Others:
    front = road.to_ego(np.array([s.front_x_m for s in states]),
                        np.array([s.front_y_m for s in states]))
    yaw = road.yaw_to_ego(np.array([s.yaw_rad for s in states]))
    length = np.array([s.length_m for s in states])
    centre = front - 0.5 * length[:, None] * np.stack([np.cos(yaw), np.sin(yaw)], -1)
    return _Others(
        ids=[s.veh_id for s in states],
        front_x=front[:, 0],
        rear_x=front[:, 0] - length * np.cos(yaw),
        y=centre[:, 1],
        speed=np.array([s.speed_mps for s in states]),
        boxes=geometry.OrientedBox(centre[:, 0], centre[:, 1], yaw, length,
                                   np.array([s.width_m for s in states])),
    )


def _nearest(others: _Others, mask: np.ndarray, gaps: np.ndarray,
             overlap: np.ndarray) -> Neighbour | None:
    candidates = np.flatnonzero(mask)
    if candidates.size == 0:
        return None
    i = candidates[np.argmin(gaps[candidates])]
    return Neighbour(others.ids[i], float(gaps[i]), float(others.speed[i]),
                     float(others.front_x[i]), bool(overlap[i]))


def perceive(
    ego: EgoBody,
    states: Sequence[VehicleState],
    road: EgoFrame,
    lane_width_m: float,
    leader_id: str,
    ego_id: str,
    sensor_range_m: float = 250.0,
) -> Surroundings:
    """The leader, the target-lane leader and follower, and any overlap with the ego.

    The scenario leader counts (as ``leader``) only while its footprint overlaps the ego's
    laterally: once the ego has moved beside it there is no rear-end conflict left.

    A vehicle is in the target lane when its centre is within half a lane of y = W; it leads
    when its rear is ahead of the ego's front, follows when its front is behind the ego's rear
    (a vehicle alongside is neither, and makes the target lane unavailable through a negative
    gap: see :func:`sumo_lc.cosim.decision.accept_gap`).
    """
    states = [s for s in states if s.veh_id != ego_id]
    if not states:
        return Surroundings(None, None, None, None)
    o = _in_road_frame(states, road)
    ego_front, ego_rear = ego.front_x_m, ego.rear_x_m
    near = np.abs(o.front_x - ego.x_m) < sensor_range_m
    ahead_gap = o.rear_x - ego_front
    behind_gap = ego_rear - o.front_x
    in_target = near & (np.abs(o.y - lane_width_m) < 0.5 * lane_width_m)
    overlap = np.abs(o.y - ego.y_m) < 0.5 * (o.boxes.width_m + ego.width_m)
    leader = None
    if leader_id in o.ids:
        i = o.ids.index(leader_id)
        if overlap[i] and ahead_gap[i] > -ego.length_m - o.boxes.length_m[i]:
            leader = Neighbour(leader_id, float(ahead_gap[i]), float(o.speed[i]),
                               float(o.front_x[i]))
    # alongside counts as a leader at a negative gap: it blocks the change
    alongside = in_target & (ahead_gap <= 0) & (behind_gap <= 0)
    target_leader = _nearest(o, in_target & ((ahead_gap > 0) | alongside),
                             np.where(alongside, -1.0, ahead_gap), overlap)
    target_follower = _nearest(o, in_target & (behind_gap > 0), behind_gap, overlap)
    box = geometry.OrientedBox.from_reference(
        ego.x_m, ego.y_m, ego.yaw_rad, ego.length_m, ego.width_m, ego.cg_to_front_m)
    touching = near & geometry.boxes_overlap(box, o.boxes)
    partner = o.ids[int(np.flatnonzero(touching)[0])] if touching.any() else None
    return Surroundings(leader, target_leader, target_follower, partner)
