"""LaneFrame: the road frame's conversions along a lane; RoadFrame's bits on a straight one."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.cosim.sumo.network import ego_frame_at, load_road
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.geometry.lanes import CircularLane, LaneDomainError, StraightLane

ROAD = load_road()
EGO_FRAME = ego_frame_at(ROAD, 400.0)
STRAIGHT = LaneFrame(StraightLane(EGO_FRAME, 3.5, -400.0, ROAD.ego_lane.length_m - 400.0))
BEND = LaneFrame(CircularLane(0.0, 0.0, 400.0, -math.pi / 2, 900.0, 3.5), 100.0, 0.0)


@given(x=st.floats(-390.0, 1590.0), y=st.floats(-6.0, 6.0), yaw=st.floats(-3.0, 3.0))
def test_on_the_straight_road_it_is_the_ego_frame_bit_for_bit(x: float, y: float,
                                                             yaw: float) -> None:
    frame: RoadFrame = EGO_FRAME
    net = frame.pose_to_network(x, y, yaw)
    assert STRAIGHT.pose_to_network(x, y, yaw) == net
    assert STRAIGHT.pose_to_road(*net) == frame.pose_to_road(*net)
    np.testing.assert_array_equal(STRAIGHT.to_network(x, y), frame.to_network(x, y))
    np.testing.assert_array_equal(STRAIGHT.to_road(net[0], net[1]),
                                  frame.to_road(net[0], net[1]))
    xs = np.array([x, 0.5 * x, 0.0])
    np.testing.assert_array_equal(STRAIGHT.to_network(xs, y), frame.to_network(xs, y))


@given(x=st.floats(-90.0, 790.0), y=st.floats(-6.0, 6.0), yaw=st.floats(-1.5, 1.5))
def test_on_a_bend_poses_go_there_and_back(x: float, y: float, yaw: float) -> None:
    back = BEND.pose_to_road(*BEND.pose_to_network(x, y, yaw))
    assert back == pytest.approx((x, y, yaw), abs=1e-9)


def test_on_a_bend_lane_keeping_reads_straight_and_arc_length_is_x() -> None:
    lane = BEND.lane
    for s in (100.0, 350.0, 700.0):
        p = lane.position(s, 3.5)
        x, y, yaw = BEND.pose_to_road(p[0], p[1], float(lane.heading_at(s)))
        assert (x, y, yaw) == pytest.approx((s - 100.0, 3.5, 0.0), abs=1e-9)
    pts = BEND.to_network(np.array([0.0, 100.0]), np.array([0.0, 0.0]))
    chord = float(np.hypot(*(pts[1] - pts[0])))
    assert chord == pytest.approx(2 * 400.0 * math.sin(100.0 / 800.0), rel=1e-12)
    np.testing.assert_allclose(BEND.to_road(pts[:, 0], pts[:, 1]), [[0, 0], [100, 0]],
                               atol=1e-9)
    with pytest.raises(LaneDomainError):
        BEND.pose_to_road(0.0, 0.0, 0.0)  # the bend's centre


# --------------------------------------------------------------- the mirrored lane frame
# a change to the right: y (and d of the road frame) to the lane's right, yaw clockwise

MIRRORED = {name: LaneFrame(CircularLane(0.0, 0.0, radius, start, 900.0, 3.5), 100.0, 0.0,
                            side=-1)
            for name, radius, start in (("left bend", 400.0, -math.pi / 2),
                                        ("right bend", -400.0, math.pi / 2))}


@given(x=st.floats(-90.0, 790.0), y=st.floats(-6.0, 6.0),
       name=st.sampled_from(sorted(MIRRORED)))
def test_mirrored_a_point_lies_y_to_the_right_of_the_centre_line_and_back(
        x: float, y: float, name: str) -> None:
    """Closed form on an arc: the point at (x, y) of the mirrored frame is at arc length
    100 + x, y to the RIGHT of the centre line: at radius R + y from the centre of a left
    bend (its right is the outside), R - y of a right bend; and it maps back to (x, y)."""
    frame = MIRRORED[name]
    lane = frame.lane
    assert isinstance(lane, CircularLane)
    r = abs(lane.radius_m)
    net = frame.to_network(x, y)
    outward = 1.0 if lane.radius_m > 0 else -1.0  # the right of a left bend is outside
    assert float(np.hypot(net[0], net[1])) == pytest.approx(r + outward * y, abs=1e-6)
    turn = (100.0 + x) / lane.radius_m
    angle = lane.start_angle_rad + turn
    assert math.remainder(math.atan2(net[1], net[0]) - angle, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-6 / r)
    # the unmirrored frame has the same point at -y
    unmirrored = dataclasses.replace(frame, side=1)
    np.testing.assert_allclose(unmirrored.to_network(x, -y), net, atol=1e-9)
    np.testing.assert_allclose(frame.to_road(net[0], net[1]), (x, y), atol=1e-6)
    np.testing.assert_allclose(frame.to_road(np.array([net[0]]), np.array([net[1]])),
                               [(x, y)], atol=1e-6)


@given(x=st.floats(-90.0, 790.0), y=st.floats(-6.0, 6.0), yaw=st.floats(-1.5, 1.5),
       name=st.sampled_from(sorted(MIRRORED)))
def test_mirrored_poses_go_there_and_back_with_yaw_clockwise(x: float, y: float, yaw: float,
                                                             name: str) -> None:
    frame = MIRRORED[name]
    net = frame.pose_to_network(x, y, yaw)
    assert frame.pose_to_road(*net) == pytest.approx((x, y, yaw), abs=1e-9)
    heading = float(frame.lane.heading_at(100.0 + x))
    assert math.remainder(net[2] - (heading - yaw), 2 * math.pi) == pytest.approx(0.0,
                                                                                  abs=1e-12)
    many = frame.poses_to_road(np.array([net[0]]), np.array([net[1]]), np.array([net[2]]))
    np.testing.assert_allclose(np.ravel(many), (x, y, yaw), atol=1e-9)
    inside, *road = frame.poses_in_domain(np.array([net[0], 0.0]), np.array([net[1], 0.0]),
                                          np.array([net[2], 0.0]))
    assert list(inside) == [0]  # the centre of the circle is outside the domain
    np.testing.assert_allclose(np.ravel(road), (x, y, yaw), atol=1e-9)


@pytest.mark.parametrize("name", sorted(MIRRORED))
def test_mirrored_curvature_is_the_negative_of_the_unmirrored(name: str) -> None:
    frame = MIRRORED[name]
    x = np.linspace(-90.0, 790.0, 12)
    plain = dataclasses.replace(frame, side=1).curvature_at(x)
    np.testing.assert_array_equal(frame.curvature_at(x), -plain)
    lane = frame.lane
    assert isinstance(lane, CircularLane)
    np.testing.assert_allclose(plain, 1.0 / lane.radius_m, rtol=1e-12)
    # a left bend turns away from the right-hand side: negative in the mirrored frame
    assert np.all(np.sign(frame.curvature_at(x)) == -np.sign(lane.radius_m))


def test_mirrored_on_the_straight_road_it_is_the_mirrored_ego_frame() -> None:
    mirrored_frame = ego_frame_at(ROAD, 400.0, side=-1)
    lane = LaneFrame(STRAIGHT.lane, side=-1)
    for x, y, yaw in ((0.0, 0.0, 0.0), (37.5, 3.5, 0.04), (612.0, -1.2, -0.3)):
        net = mirrored_frame.pose_to_network(x, y, yaw)
        assert lane.pose_to_network(x, y, yaw) == pytest.approx(net, abs=1e-9)
        assert lane.pose_to_road(*net) == pytest.approx(mirrored_frame.pose_to_road(*net),
                                                        abs=1e-9)
    np.testing.assert_array_equal(lane.curvature_at(np.array([0.0, 100.0])), 0.0)
    with pytest.raises(ValueError, match="side"):
        LaneFrame(STRAIGHT.lane, side=0)
