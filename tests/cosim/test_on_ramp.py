"""The on-ramp (``networks/on_ramp.net.xml``, scenario ``onramp``): the road frame along the
ego's route ramp - merge_lane - main_out, continued past the end of the acceleration lane
beside the lane it merges into, where that end lies in it; and in SUMO (slow), the closed loop
merging before the end, SUMO's own models on the same seed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sumolib
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.cosim.ego_road import ego_lane_of, road_along_route, within_lane
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.cosim.sumo.network import (
    NETWORKS_DIR,
    build_network,
    ego_lane_along_route,
    load_road,
    offset_polyline,
)
from sumo_lc.errors import SumoStartError
from sumo_lc.kpi.phases import lane_end_overrun_m
from sumo_lc.planning.trajectory import Trajectory

W = 3.5


def _net(name: str):
    return NETWORKS_DIR / f"{name}.net.xml"


def test_the_on_ramp_s_road_frame_follows_the_ego_s_route_past_the_lane_s_end() -> None:
    """Along the route ramp - merge_lane - main_out the road has merge_lane's three lanes; the
    ego's lane (the ramp and the acceleration lane) ends at the foot of its last shape point,
    and the frame runs on beside main_out_0, whose centre line is at d = W there."""
    net = _net("on_ramp")
    route = ("ramp", "merge_lane", "main_out")
    road = load_road(net, route=route)
    assert (road.edge_id, road.route, len(road.lanes)) == ("merge_lane", route, 3)
    assert road.edge_lengths_m == pytest.approx((509.09, 250.0, 1250.0))
    assert not road.straight and road.locate(600.0) == (1, pytest.approx(90.91))
    along = ego_lane_along_route(net, route, "merge_lane_0")
    assert along.chain.lane_ids == ("ramp_0", "merge_lane_0") and along.chain.ends
    sumo = sumolib.net.readNet(str(net))
    end = np.array(sumo.getLane("merge_lane_0").getShape()[-1])
    assert along.end_s_m == pytest.approx(float(along.lane.local_coordinates(end)[0]))
    # before the end the frame is the chain's own lane, to the smoothing's millimetres
    s_ramp = np.linspace(20.0, along.chain.lane.length_m - 20.0, 40)
    pts = along.chain.lane.position(s_ramp, np.zeros_like(s_ramp))
    s, d = along.lane.local_coordinates(pts).T
    assert np.abs(d).max() < 2e-3 and np.abs(s - s_ramp).max() < 2e-3
    # past it, main_out_0's centre line at d = W, and s runs on along it
    main_out = np.array(sumo.getLane("main_out_0").getShape())
    xs = np.linspace(main_out[0, 0] + 20.0, main_out[-1, 0] - 20.0, 30)
    s, d = along.lane.local_coordinates(np.column_stack((xs, np.full_like(xs, -5.25)))).T
    assert d == pytest.approx(np.full_like(d, W), abs=1e-6)
    assert np.diff(s) == pytest.approx(np.diff(xs), abs=1e-6)
    lanes = along.beside("merge_lane")
    assert len(lanes) == 3 and lanes[0] is along.lane
    # a main-road lane goes on: no end, the chain's own lane
    main = ego_lane_along_route(net, route, "merge_lane_1")
    assert main.end_s_m == math.inf and main.lane is main.chain.lane
    with pytest.raises(SumoStartError, match="'main_in' does not lead to edge 'main_out'"):
        load_road(net, route=("main_in", "main_out"))


@given(st.floats(-3.0, 3.0), st.floats(-5.0, 5.0), st.floats(0.5, 50.0))
def test_an_offset_polyline_keeps_its_distance_on_straight_stretches(heading, offset,
                                                                     step) -> None:
    """Points along a straight line (uneven spacing) moved sideways: every one at exactly the
    offset from the line, along its normal; and moved back, the line again."""
    direction = np.array([math.cos(heading), math.sin(heading)])
    along = np.cumsum(np.r_[0.0, step, 2.5 * step, 0.3 * step])
    line = np.array([10.0, -4.0]) + along[:, None] * direction
    moved = offset_polyline(line, offset)
    normal = np.array([-direction[1], direction[0]])
    assert (moved - line) @ normal == pytest.approx(np.full(4, offset), abs=1e-9)
    assert offset_polyline(moved, -offset) == pytest.approx(line, abs=1e-9)


def _overruns(ts, lane_end_x_m: float) -> np.ndarray:
    """:func:`~sumo_lc.kpi.phases.lane_end_overrun_m` of every recorded step's footprint."""
    la, length, width = 2.1, 4.6, 1.8
    return np.array([lane_end_overrun_m(x, y, yaw, length, width, la, lane_end_x_m, W)
                     for x, y, yaw in ts[["road_x", "road_y", "road_yaw"]].to_numpy()])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_the_closed_loop_merges_from_the_acceleration_lane_before_its_end(run_case,
                                                                          seed: int) -> None:
    """The shipped scenario in SUMO: the ego comes up the ramp, waits for the acceleration
    lane, chooses a gap in the main road's right lane and completes the mandatory change
    with its footprint out of the ending lane before the end; no collision, never past the
    end, no change started on the ramp."""
    result = run_case("onramp", f"simulation.seed={seed}")
    k, ts = result.kpis, result.timeseries
    assert k.outcome == "completed", k.outcome_detail
    assert (k.origin_lane, k.target_lane, k.lane_choice) == (0, 1, "mandatory")
    along = ego_lane_along_route(_net("on_ramp"), ("ramp", "merge_lane", "main_out"),
                                 "merge_lane_0")
    assert _overruns(ts, along.end_s_m).max() < 0.0
    assert k.lane_end_clearance_m == pytest.approx(-_overruns(ts, along.end_s_m).max())
    on_ramp = ts["road_x"].to_numpy() < along.start_s_m
    assert np.abs(ts["road_y"].to_numpy()[on_ramp]).max() < 0.05
    assert (ts["phase"].to_numpy()[on_ramp] == "keep_lane").all()
    assert k.max_lateral_error_m < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["sumo-lc2013", "sumo-sl2015"])
def test_sumo_s_own_models_merge_in_the_same_scenario(run_case, controller: str) -> None:
    """LC2013 and SL2015 drive the same ego route in the same traffic (seed 0): the same
    outcome definitions apply, and SUMO never lets them drive past the lane's end."""
    result = run_case("onramp", controller=controller)
    along = ego_lane_along_route(_net("on_ramp"), ("ramp", "merge_lane", "main_out"),
                                 "merge_lane_0")
    assert result.kpis.outcome != "off_lane_end"
    assert _overruns(result.timeseries, along.end_s_m).max() < 0.1
    assert result.kpis.lane_choice == "mandatory"


def test_the_ego_s_road_on_the_ramp_carries_the_lane_s_start_and_end() -> None:
    """The ego on the ramp at the takeover: its road frame starts at the ramp's start, the
    acceleration lane begins where the chain reaches merge_lane_0 and ends at the chain's
    end; a reference running past the road's end is cut there before it is laid along it."""
    road = load_road(_net("on_ramp"), route=("ramp", "merge_lane", "main_out"))
    along = ego_lane_of(road, 0)
    s = 420.0
    p = along.lane.position(s, 0.0)
    heading = float(along.lane.heading_at(s))
    front = p + 2.1 * np.array([math.cos(heading), math.sin(heading)])
    ego = SumoVehicle("ego", float(front[0]), float(front[1]), heading, 22.0, 0.0, 4.6, 1.8,
                      0, 400.0, 0.0)
    ego_road = road_along_route(road, ego, 2.1, 1.0, along)
    assert ego_road.lane_end_x_m == along.end_s_m
    assert ego_road.change_from_x_m == pytest.approx(
        along.lane.local_coordinates(np.array(sumolib.net.readNet(str(_net("on_ramp")))
                                              .getLane("merge_lane_0").getShape()[0]))[0],
        abs=1e-6)
    assert 500.0 < ego_road.change_from_x_m < ego_road.lane_end_x_m < 760.0
    t = np.linspace(0.0, 80.0, 801)
    x = s + 30.0 * t  # past the frame's lane end (2003 m) after 53 s
    zero = np.zeros_like(t)
    reference = Trajectory(time_s=t, x_m=x, y_m=zero, heading_rad=zero, curvature_1pm=zero,
                           speed_mps=np.full_like(t, 30.0), ax_mps2=zero, ay_mps2=zero)
    cut = within_lane(reference, ego_road.frame)
    assert cut.x_m[-1] <= along.lane.end_s_m < x[cut.x_m.size]
    assert ego_road.plant_reference(reference).time_s.size == cut.time_s.size


LANE_DROP_NODES = """<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="drop" x="400.0" y="0.0" type="priority"/>
    <node id="end" x="1000.0" y="0.0" type="priority"/>
</nodes>"""
LANE_DROP_EDGES = """<edges>
    <edge id="wide" from="start" to="drop" priority="2" numLanes="3" speed="36.11" width="3.5"/>
    <edge id="narrow" from="drop" to="end" priority="2" numLanes="2" speed="36.11" width="3.5"
          shape="400.0,-3.5 1000.0,-3.5"/>
</edges>"""
LANE_DROP_CONNECTIONS = """<connections>
    <connection from="wide" to="narrow" fromLane="0" toLane="0"/>
    <connection from="wide" to="narrow" fromLane="1" toLane="1"/>
</connections>"""
"""A road whose left lane (wide_2) ends: it merges into its right-hand neighbour (the two
lanes that go on keep their lines: the narrow edge's shape is moved right by a lane)."""


def _lane_drop(folder) -> Path:
    """The lane-drop network built with netconvert into ``folder``."""
    for kind, text in (("nod", LANE_DROP_NODES), ("edg", LANE_DROP_EDGES),
                       ("con", LANE_DROP_CONNECTIONS)):
        (folder / f"lane_drop.{kind}.xml").write_text(text)
    return build_network(folder, folder, "lane_drop")


def test_a_left_lane_that_ends_is_continued_beside_its_right_hand_neighbour(tmp_path) -> None:
    """For a change to the right from a lane that ends (``side`` -1), the ego's lane runs on
    past its end beside the right-hand neighbour it merges into, shifted to its left: that
    neighbour's continuation (narrow_1) is at d = -W; asked for the left-hand neighbour
    (there is none) the frame ends with the lane."""
    net = _lane_drop(tmp_path)
    route = ("wide", "narrow")
    left_only = ego_lane_along_route(net, route, "wide_2")
    assert left_only.chain.ends and left_only.lane is left_only.chain.lane
    assert left_only.end_s_m == pytest.approx(left_only.lane.end_s_m, abs=1e-6)
    along = ego_lane_along_route(net, route, "wide_2", side=-1)
    assert along.end_s_m == pytest.approx(left_only.end_s_m, abs=0.2)  # smoothed join
    assert along.lane.end_s_m > along.end_s_m + 500.0
    narrow_1 = np.array(sumolib.net.readNet(str(net)).getLane("narrow_1").getShape())
    xs = np.linspace(narrow_1[0, 0] + 20.0, narrow_1[-1, 0] - 20.0, 20)
    s, d = along.lane.local_coordinates(
        np.column_stack((xs, np.full_like(xs, narrow_1[0, 1])))).T
    assert d == pytest.approx(np.full_like(d, -W), abs=1e-6)
    assert np.diff(s) == pytest.approx(np.diff(xs), abs=1e-6)


@pytest.mark.slow
def test_the_closed_loop_merges_right_out_of_a_left_lane_that_ends(run_case, tmp_path) -> None:
    """In SUMO: the ego in the left lane that ends (trigger ``lane_end``) makes the mandatory
    change to the right, in the mirrored lane frame along the route, before the lane's end;
    it completes on narrow_1's line, tracked within 5 cm."""
    net = _lane_drop(tmp_path)
    scenario = tmp_path / "lane_drop.toml"
    scenario.write_text(f'''description = "A left lane that ends: a mandatory change to the right"
[road]
network = "{net}"
ego_route = "wide narrow"
ego_lane = 2
trigger = "lane_end"
[ego]
speed = 22.0
[planner]
replan_period = 0.2
[simulation]
ego_start = 100.0
duration = 30.0
fcd = false
''')
    result = run_case(scenario)
    k, ts = result.kpis, result.timeseries
    assert k.outcome == "completed", k.outcome_detail
    assert (k.origin_lane, k.target_lane, k.lane_choice) == (2, 1, "mandatory")
    assert k.lane_end_clearance_m > 0.0
    assert k.max_lateral_error_m < 0.05
    assert ts["lane_index"].iloc[-1] == 1
    assert abs(ts["road_y"].iloc[-1] - W) < 0.05
