"""Changes to the right on the shipped curve, in real SUMO: the paper's cases 1 and 2 with the
ego in lane 1 changing into lane 0 (``road.ego_lane = 1``, ``road.target_lane = 0``), in the
left bend (to the outer lane) and in the right bend (to the inner lane), run in the mirrored
lane frame (y to the lane's right): they complete, the MPC tracks within 5 cm, the footprint
stays on the road, the planned and driven a_y are in the road frame (positive towards the
target lane) with the manoeuvre's own part the straight road's, and the lane-choice rule's
keep-right change runs there too."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _curve import assert_footprint_on_the_road, assert_manoeuvre_a_y_is_the_straight_roads

import sumo_lc
from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.kpi.run import change_side, path_kinematics, road_lateral_accel

pytestmark = pytest.mark.slow  # whole runs in SUMO

RIGHT = ("road.ego_lane=1", "road.target_lane=0")
CURVE_CASES = ("curve_left_case1", "curve_right_case1", "curve_left_case2",
               "curve_right_case2")
STRAIGHT = {"case1": "case1_72kmh", "case2": "case2_36kmh"}
CACHE = ControllerCache()


@pytest.fixture(scope="module")
def runs():
    return {name: run_scenario(sumo_lc.load_scenario(name, list(RIGHT)), cache=CACHE)
            for name in (*CURVE_CASES, *STRAIGHT.values())}


@pytest.mark.parametrize("name", CURVE_CASES)
def test_right_changes_on_the_curve_complete_tracked_and_on_the_road(runs, name):
    scenario = sumo_lc.load_scenario(name, list(RIGHT))
    result = runs[name]
    k = result.kpis
    assert (k.origin_lane, k.target_lane) == (1, 0)
    assert k.outcome == "completed"
    assert k.max_lateral_error_m <= 0.05
    ts = result.timeseries
    # the change ends on lane 0's centre line, as SUMO has it
    assert np.abs(ts["road_y"].to_numpy()[-20:] - scenario.road.lane_width).max() < 0.05
    assert (ts["lane_index"].iloc[0], ts["lane_index"].iloc[-1]) == (1, 0)
    assert_footprint_on_the_road(ts, scenario)
    for value in (k.max_abs_ay_r79_mps2, k.max_abs_manoeuvre_ay_r79_mps2,
                  k.max_abs_plan_ay_mps2, k.max_abs_plan_manoeuvre_ay_mps2):
        assert math.isfinite(value)


@pytest.mark.parametrize("name", CURVE_CASES)
def test_the_manoeuvres_own_a_y_of_a_right_change_on_the_curve_is_the_straight_roads(runs,
                                                                                   name):
    """The plan is made in the mirrored (s, d) frame as on the straight road's mirrored
    frame: its own lateral acceleration is the straight right change's within 6 %."""
    assert_manoeuvre_a_y_is_the_straight_roads(runs[name].kpis,
                                               runs[STRAIGHT[name.rpartition("_")[2]]].kpis)


@pytest.mark.parametrize("name", CURVE_CASES)
def test_lane_keeping_after_a_right_change_reads_the_roads_v_squared_kappa_mirrored(runs,
                                                                                   name):
    """After the change, in lane 0: the vehicle's a_y in the road frame (its network path
    mirrored, as the KPIs take it) is v^2 kappa_r / (1 - kappa_r d) of the recorded
    curvature, speed and offset within 0.05 m/s^2, and the recorded curvature is the
    network's mirrored: the parallel at d = W is lane 0's centre line, of radius
    400 + 5.25 m in the left bend (turning away from the target side: negative) and
    600 - 5.25 m in the right bend (turning towards it: positive), within 3 %. The planned
    a_y during lane keeping has the same sign."""
    result = runs[name]
    ts = result.timeseries
    t = ts["time"].to_numpy()
    side = change_side(result.kpis.origin_lane, result.kpis.target_lane)
    assert side == -1
    kin = path_kinematics(t, ts, side)
    end = result.kpis.lane_change_end_s
    window = (t > end + 1.0) & (t < end + 4.0)
    road = road_lateral_accel(kin.speed_mps, ts["lane_curvature"].to_numpy(),
                              ts["road_y"].to_numpy())
    assert window.sum() > 50
    np.testing.assert_allclose(kin.ay_mps2[window], road[window], atol=0.05)
    np.testing.assert_allclose(ts["ref_ay"].to_numpy()[window], road[window], atol=0.1)
    kappa = ts["lane_curvature"].to_numpy()[window]
    centre = ts["road_y"].to_numpy()[window]
    radius_lane0 = (1.0 / kappa - centre).mean()
    expected = -(400.0 + 5.25) if "left" in name else 600.0 - 5.25
    assert radius_lane0 == pytest.approx(expected, rel=0.03)


def test_keep_right_by_the_lane_choice_rule_on_the_curve(runs):
    """Without a fixed target the rule sends the ego held up in lane 1 (the leader at
    30 km/h) into the free right lane (``keep_right``), and that change runs on the bend: the
    same run as the fixed change to lane 0."""
    chosen = run_scenario(sumo_lc.load_scenario("curve_right_case1", ["road.ego_lane=1"]),
                          cache=CACHE)
    k = chosen.kpis
    assert (k.origin_lane, k.target_lane, k.lane_choice) == (1, 0, "keep_right")
    assert k.outcome == "completed"
    fixed = runs["curve_right_case1"]
    np.testing.assert_array_equal(chosen.timeseries["road_y"], fixed.timeseries["road_y"])
