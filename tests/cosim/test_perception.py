"""Perception's lanes: which vehicle is the target lane's, from its footprint."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.controllers.interface import EgoBody
from sumo_lc.cosim.perception import perceive
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.geometry.frames import RoadFrame

W = 3.5
ROAD = RoadFrame(0.0, 0.0, 0.0)  # network = road frame
EGO = EgoBody(100.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1)


def car(veh_id: str, front_x: float, y: float) -> SumoVehicle:
    return SumoVehicle(veh_id, front_x, y, 0.0, 12.0, 0.0, 4.6, 1.8, 0, front_x, 0.0)


@pytest.mark.parametrize("y, in_target", [(0.0, False), (0.84, False), (0.86, True),
                                          (1.75, True), (3.5, True), (6.1, True),
                                          (6.16, False)])
def test_a_car_is_in_the_target_lane_from_the_first_centimetre_of_its_footprint(y, in_target):
    # 1.8 m wide: its left edge passes the lane line y = W / 2 at y = 0.85
    sur = perceive(EGO, [car("c", 150.0, y)], ROAD, W, leader_id="leader", ego_id="ego")
    assert (sur.target_leader is not None) is in_target
    if in_target:
        assert sur.target_leader.gap_m == pytest.approx(150.0 - 4.6 - EGO.front_x_m)


def test_an_ego_at_an_angle_beside_the_leader_has_no_negative_gap_without_contact():
    """The ego turned 0.2 rad towards the target lane, its front-right corner 0.1 m beside the
    leader's left flank: the centres are 1.2 m apart across the road (less than the 1.8 m of
    an axis-aligned overlap), yet the rectangles do not touch. The gap is the footprints':
    positive, or no leader at all; never the negative bumper difference."""
    yaw = 0.2
    leader = car("leader", 114.6, 0.0)  # rear-left corner at (110, 0.9)
    c, s = math.cos(yaw), math.sin(yaw)
    # the ego's right flank passes 0.1 m left of that corner, 1 m ahead of its CoM
    flank_x, flank_y = 110.0 - 0.1 * s, 0.9 + 0.1 * c
    cx, cy = flank_x - 0.9 * s - 1.0 * c, flank_y + 0.9 * c - 1.0 * s
    ego = EgoBody(cx, cy, yaw, 0.0, 4.6, 1.8, 2.1)
    sur = perceive(ego, [leader], ROAD, W, leader_id="leader", ego_id="ego")
    assert sur.collision_partner is None  # the oriented rectangles do not touch
    assert abs(cy - 0.0) < 1.8  # the centre-distance rule called this an overlap
    assert ego.front_x_m > 110.0  # and its bumper difference negative
    assert sur.leader is None or sur.leader.gap_m > 0.0


@pytest.mark.parametrize("shift, touching", [(-0.05, False), (0.01, True), (0.3, True)])
def test_the_leader_gap_is_zero_exactly_when_the_footprints_touch(shift, touching):
    """An ego at an angle moved along the road onto the leader: gap <= 0 exactly when the
    collision check sees contact."""
    yaw = 0.15
    leader = car("leader", 114.6, 0.0)
    probe = EgoBody(105.0, 0.8, yaw, 0.0, 4.6, 1.8, 2.1)
    gap = perceive(probe, [leader], ROAD, W, leader_id="leader", ego_id="ego").leader.gap_m
    assert gap > 0
    ego = EgoBody(probe.x_m + gap + shift, 0.8, yaw, 0.0, 4.6, 1.8, 2.1)
    sur = perceive(ego, [leader], ROAD, W, leader_id="leader", ego_id="ego")
    assert (sur.collision_partner == "leader") is touching
    assert sur.leader.gap_m == pytest.approx(-shift, abs=1e-9)


def test_every_vehicle_in_range_is_seen_and_sorted_by_lane():
    cars = [car("ahead0", 150.0, 0.0), car("ahead1", 135.0, 3.5), car("behind1", 80.0, 3.5),
            car("far", 100.0 + 260.0, 3.5), car("beside1", 102.0, 3.5),
            car("behind0", 55.0, 0.0), car("lane2", 125.0, 7.0)]
    sur = perceive(EGO, cars, ROAD, W, leader_id="ahead0", ego_id="ego")
    assert [n.veh_id for n in sur.vehicles] == [
        "beside1", "behind1", "lane2", "ahead1", "behind0", "ahead0"]
    assert {n.veh_id for n in sur.in_lane(1, W)} == {"ahead1", "behind1", "beside1"}
    assert sur.leader_in(0, W).veh_id == "ahead0" and sur.follower_in(0, W).veh_id == "behind0"
    assert sur.leader_in(1, W).veh_id == "ahead1" and sur.follower_in(1, W).veh_id == "behind1"
    assert sur.leader_in(2, W).veh_id == "lane2" and sur.follower_in(2, W) is None
    assert [n.veh_id for n in sur.alongside_in(1, W)] == ["beside1"]
    # the slots derived: the car alongside blocks the change (gap -1), the follower is behind1
    assert sur.target_leader.veh_id == "beside1" and sur.target_leader.gap_m == -1.0
    assert sur.target_follower.veh_id == "behind1"
    behind = next(n for n in sur.vehicles if n.veh_id == "behind1")
    assert not behind.ahead and behind.gap_m == pytest.approx(EGO.rear_x_m - 80.0)
    assert sur.leader.veh_id == "ahead0"


@given(fronts=st.lists(st.floats(-150.0, 350.0), min_size=0, max_size=8),
       ys=st.lists(st.floats(-1.0, 8.0), min_size=8, max_size=8))
@settings(max_examples=80, deadline=None)
def test_the_target_lane_slots_are_the_nearest_cars_of_its_footprint_rule(fronts, ys):
    cars = [car(f"c{i}", f, ys[i]) for i, f in enumerate(fronts)]
    sur = perceive(EGO, cars, ROAD, W, leader_id="leader", ego_id="ego")
    inside = [c for c in cars if abs(c.front_x_m - EGO.x_m) < 250.0
              and abs(c.front_y_m - W) < 0.5 * W + 0.9]
    ahead = [c.front_x_m - 4.6 - EGO.front_x_m for c in inside
             if c.front_x_m - 4.6 > EGO.front_x_m]
    behind = [EGO.rear_x_m - c.front_x_m for c in inside if c.front_x_m < EGO.rear_x_m]
    beside = len(inside) - len(ahead) - len(behind)
    if beside:
        assert sur.target_leader.gap_m == -1.0
    elif ahead:
        assert sur.target_leader.gap_m == pytest.approx(min(ahead))
    else:
        assert sur.target_leader is None
    if behind:
        assert sur.target_follower.gap_m == pytest.approx(min(behind))
    else:
        assert sur.target_follower is None
    assert len(sur.vehicles) == sum(abs(c.front_x_m - EGO.x_m) < 250.0 for c in cars)
