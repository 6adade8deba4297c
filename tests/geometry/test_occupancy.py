"""lane_of: which lanes a footprint is in, on straight and curved lanes side by side."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.geometry.boxes import OrientedBox
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.lanes import CircularLane, StraightLane
from sumo_lc.geometry.occupancy import lane_of, lanes_of

W = 3.5
CAR_L, CAR_W = 4.8, 1.9
STRAIGHT = tuple(StraightLane(RoadFrame(0.0, -5.25 + k * W, 0.0), W, 0.0, 1000.0)
                 for k in range(3))
BEND = tuple(CircularLane(0.0, 0.0, 400.0 - k * W, -math.pi / 2, 500.0, W) for k in range(3))


def _car_at(x: float, y: float, yaw: float = 0.0) -> OrientedBox:
    return OrientedBox(x, y, yaw, CAR_L, CAR_W)


@given(y=st.floats(-6.9, 3.4), yaw=st.floats(-0.3, 0.3))
def test_straight_lanes_agree_with_the_lateral_extent_rule(y: float, yaw: float) -> None:
    """On a straight road: in lane k when the footprint's lateral extent overlaps
    ((k - 1/2) W, (k + 1/2) W) about lane 0's centre (the monitor's rule today); centre lane
    where the centre's y is."""
    car = _car_at(300.0, y, yaw)
    rel = y + 5.25
    reach = 0.5 * (CAR_L * abs(math.sin(yaw)) + CAR_W * abs(math.cos(yaw)))
    expect = tuple(k for k in range(3)
                   if rel - reach < (k + 0.5) * W and rel + reach > (k - 0.5) * W)
    centre = next((k for k in range(3) if (k - 0.5) * W < rel <= (k + 0.5) * W), -1)
    got = lane_of(car, STRAIGHT)
    if all(abs(rel + s * reach - (k + 0.5) * W) > 1e-9 for k in range(-1, 3) for s in (-1, 1)):
        assert got.lanes == expect
    assert got.centre_lane == centre


def test_a_car_on_a_bend_is_in_its_lane_and_then_straddles() -> None:
    s = 250.0
    lane1 = BEND[1]
    p = lane1.position(s, 0.0)
    heading = float(lane1.heading_at(s))
    centred = lane_of(_car_at(p[0], p[1], heading), BEND)
    assert centred.lanes == (1,) and centred.centre_lane == 1
    # moved left by 1.5 m: 1.5 + 0.95 > 1.75, its left corners are over the line into lane 2
    q = lane1.position(s, 1.5)
    over = lane_of(_car_at(q[0], q[1], heading), BEND)
    assert over.lanes == (1, 2) and over.centre_lane == 1 and over.occupies(2)
    r = lane1.position(s, 1.8)
    assert lane_of(_car_at(r[0], r[1], heading), BEND).centre_lane == 2


def test_off_the_road_and_past_the_end() -> None:
    assert lane_of(_car_at(300.0, -12.0), STRAIGHT).lanes == ()
    assert lane_of(_car_at(300.0, -12.0), STRAIGHT).centre_lane == -1
    past = lane_of(_car_at(1010.0, -5.25), STRAIGHT)
    assert past.lanes == () and past.centre_lane == -1
    # straddling the end: its rear corners are on lane 0, its centre is not
    end = lane_of(_car_at(1001.0, -5.25), STRAIGHT)
    assert end.lanes == (0,) and end.centre_lane == -1
    with pytest.raises(ValueError, match="one footprint"):
        lane_of(OrientedBox(np.zeros(2), np.zeros(2), 0.0, CAR_L, CAR_W), STRAIGHT)


def test_many_footprints_at_once_are_each_one_alone() -> None:
    """Cars scattered over the road, across its lines, off it and past its ends."""
    rng = np.random.default_rng(3)
    s, d, dyaw = (rng.uniform(-5.0, 505.0, 60), rng.uniform(-8.0, 8.0, 60),
                  rng.uniform(-0.3, 0.3, 60))
    for lanes in (STRAIGHT, BEND):
        on = np.clip(s, 0.0, 500.0)
        heading = lanes[1].heading_at(on)
        xy = lanes[1].position(on, d) + (s - on)[:, None] * np.stack(
            (np.cos(heading), np.sin(heading)), -1)
        yaw = heading + dyaw
        many = lanes_of(OrientedBox(xy[:, 0], xy[:, 1], yaw, CAR_L, CAR_W), lanes)
        one = tuple(lane_of(_car_at(x, y, w), lanes)
                    for (x, y), w in zip(xy, yaw, strict=True))
        assert many == one
        assert {o.lanes for o in many} > {(), (0,), (1,), (0, 1), (1, 2)}  # the draw's cases
