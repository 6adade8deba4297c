"""LaneFrame: the road frame's conversions along a lane; RoadFrame's bits on a straight one."""

from __future__ import annotations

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
