"""``off_road``: how far the ego's footprint reaches past the road's edges, against the corners'
closed form, and a run in real SUMO whose ego loses control ends with it, its record kept."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.geometry.frames import RoadEdges
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.kpi.phases import road_departure_m

W = 3.5
EDGES = RoadEdges(-0.5 * W, 1.5 * W)  # the two-lane road in the ego frame


@given(y=st.floats(-3.0, 7.0), yaw=st.floats(-1.5, 1.5), length=st.floats(2.0, 12.0),
       width=st.floats(1.0, 2.6), front=st.floats(0.1, 0.9))
def test_the_departure_is_the_farthest_corner_past_an_edge(y, yaw, length, width, front):
    a = front * length  # centre of mass to front bumper
    b = length - a
    s, c = math.sin(yaw), math.cos(yaw)
    corners = [y + a * s + 0.5 * width * c, y + a * s - 0.5 * width * c,
               y - b * s + 0.5 * width * c, y - b * s - 0.5 * width * c]
    expected = max(EDGES.right_y_m - min(corners), max(corners) - EDGES.left_y_m)
    assert road_departure_m(y, yaw, length, width, a, EDGES) == pytest.approx(expected,
                                                                             abs=1e-9)


def test_on_either_lane_centre_the_ego_keeps_its_clearance_to_the_edge():
    clearance = 0.5 * W - 0.9
    for y in (0.0, W):
        assert road_departure_m(y, 0.0, 4.6, 1.8, 2.1, EDGES) == pytest.approx(-clearance)


def test_an_ego_that_loses_control_ends_off_road_with_its_record(run_case):
    # 0.2 friction and 0.3 s of steering lag against the MPC's nominal model: the change
    # overshoots the target lane (before, SUMO dropped the ego and the run was an error)
    result = run_case("case1_72kmh", "plant.friction=0.2", "plant.steering_lag=0.3",
                      "simulation.fcd=false")
    assert result.kpis.outcome == Outcome.OFF_ROAD.value
    assert "left the road at t = " in result.kpis.outcome_detail
    last = result.timeseries.iloc[-1]
    assert road_departure_m(last["road_y"], last["road_yaw"], 4.6, 1.8, 2.1, EDGES) > 0.0
