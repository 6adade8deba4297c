"""On the shipped curve the lane rules of perception, the monitor and the phases (bands of
width W about lane k's centre at d = k W in the ego lane's (s, d) frame) say what
:func:`~sumo_lc.geometry.occupancy.lane_of` says from the route's own lanes: the curve's lanes
run parallel at one width, so the band about d = W is lane 1."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sumo_lc.config.resources import networks_dir
from sumo_lc.controllers.interface import Neighbour
from sumo_lc.cosim.sumo.network import load_road, route_lane_chains
from sumo_lc.geometry.boxes import OrientedBox
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.geometry.occupancy import lane_of
from sumo_lc.kpi.phases import crossed

W = 3.5
MARGIN_M = 0.02
"""Footprints whose band edge lies within this of a lane line are left out: the two rules
differ there by the footprint's sagitta on the bend (l^2 / 8R, 7 mm) and the smoothing."""


@pytest.fixture(scope="module")
def lanes():
    road = load_road(networks_dir() / "curve.net.xml")
    return tuple(c.lane for c in route_lane_chains(road.net_path, road.route_edges)
                 if c.first_edge == 0)


@pytest.mark.slow  # 40 projections onto the curve's 2.4 km lanes
@settings(max_examples=40, deadline=None)
@given(s=st.floats(820.0, 1560.0), d=st.floats(-2.5, 6.0), yaw=st.floats(-0.25, 0.25),
       length=st.floats(3.5, 12.0))
def test_band_rules_in_the_lane_frame_are_lane_of_on_the_curve(lanes, s, d, yaw, length):
    lane0 = lanes[0]
    centre = lane0.position(s, d)
    heading = float(lane0.heading_at(s)) + yaw
    box = OrientedBox(float(centre[0]), float(centre[1]), heading, length, 1.8)
    x, y, rel_yaw = LaneFrame(lane0).pose_to_road(float(centre[0]), float(centre[1]), heading)
    n = Neighbour("car", 0.0, 20.0, x, False, x, y, rel_yaw, length, 1.8)
    reach = 0.5 * (length * abs(math.sin(rel_yaw)) + 1.8 * abs(math.cos(rel_yaw)))
    assume(all(abs(y + side * reach - (k + 0.5) * W) > MARGIN_M
               for k in (-1, 0, 1) for side in (-1, 1)))
    assume(all(abs(y - (k + 0.5) * W) > MARGIN_M for k in (-1, 0, 1)))
    got = lane_of(box, lanes)
    assert tuple(k for k in n.lanes(W) if 0 <= k < len(lanes)) == got.lanes
    if -0.5 * W < y <= 1.5 * W:  # on the road: past the lane line is lane 1's centre
        assert crossed(y, W) == (got.centre_lane == 1)
