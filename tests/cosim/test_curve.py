"""The paper's cases 1 and 2 on the shipped curve, in its left bend (a change to the inner
lane) and its right bend (to the outer lane), in real SUMO: they complete, the MPC tracks the
path laid along the bend within 5 cm, the footprint stays on the road (its corners projected
on the lanes' smoothed centre lines), a_y is the vehicle's (the bend's v^2 kappa included)
with the manoeuvre's own part beside it, and replay works."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _curve import assert_footprint_on_the_road, assert_manoeuvre_a_y_is_the_straight_roads

import sumo_lc
from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.kpi.run import kinematics_from_positions, road_lateral_accel

pytestmark = pytest.mark.slow  # whole runs in SUMO

CURVE_CASES = ("curve_left_case1", "curve_right_case1", "curve_left_case2",
               "curve_right_case2")
STRAIGHT = {"case1": "case1_72kmh", "case2": "case2_36kmh"}
CACHE = ControllerCache()


@pytest.fixture(scope="module")
def runs():
    return {name: run_scenario(sumo_lc.load_scenario(name), cache=CACHE)
            for name in (*CURVE_CASES, *STRAIGHT.values())}


@pytest.mark.parametrize("name", CURVE_CASES)
def test_paper_cases_on_the_curve_complete_tracked_and_on_the_road(runs, name):
    scenario = sumo_lc.load_scenario(name)
    result = runs[name]
    k = result.kpis
    assert k.outcome == "completed"
    assert k.max_lateral_error_m <= 0.05
    ts = result.timeseries
    # SUMO's chord polyline lies up to 2 cm inside the smoothed centre line: gone in a second
    assert ts["lateral_error"].abs()[ts["time"] > ts["time"].iloc[0] + 1.0].max() < 0.01
    assert_footprint_on_the_road(ts, scenario)
    for value in (k.max_abs_ay_r79_mps2, k.max_abs_manoeuvre_ay_r79_mps2,
                  k.max_abs_plan_ay_mps2, k.max_abs_plan_manoeuvre_ay_mps2):
        assert math.isfinite(value)


@pytest.mark.parametrize("name", CURVE_CASES)
def test_the_manoeuvres_own_a_y_on_the_curve_is_the_straight_roads(runs, name):
    """The plan is made in (s, d) as on the straight road: its own lateral acceleration
    (the road's part taken off) is the straight run's within 6 %; the vehicle's is not."""
    assert_manoeuvre_a_y_is_the_straight_roads(runs[name].kpis,
                                               runs[STRAIGHT[name.rpartition("_")[2]]].kpis)


@pytest.mark.parametrize("name", CURVE_CASES)
def test_lane_keeping_in_the_bend_reads_the_roads_v_squared_kappa(runs, name):
    """After the change, keeping the target lane in the bend, the vehicle's a_y (from SUMO's
    positions) is v^2 kappa_r / (1 - kappa_r d) of the recorded lane curvature, speed and
    offset, within 0.05 m/s^2, and the bend's curvature is the network's (1/R of lane 1's
    centre line: the bends' reference line, the road's left edge, has radius 400 m and
    600 m, so 400 + 1.75 m in the left bend and 600 - 1.75 m in the right, within 3 %)."""
    ts = runs[name].timeseries
    t = ts["time"].to_numpy()
    kin = kinematics_from_positions(t, ts["sumo_ego_x"].to_numpy(), ts["sumo_ego_y"].to_numpy())
    end = runs[name].kpis.lane_change_end_s
    window = (t > end + 1.0) & (t < end + 4.0)
    road = road_lateral_accel(kin.speed_mps, ts["lane_curvature"].to_numpy(),
                              ts["road_y"].to_numpy())
    assert window.sum() > 50
    np.testing.assert_allclose(kin.ay_mps2[window], road[window], atol=0.05)
    kappa = ts["lane_curvature"].to_numpy()[window]
    centre = ts["road_y"].to_numpy()[window]
    radius_lane1 = (1.0 / kappa - centre).mean()  # the parallel's radius at d
    expected = 400.0 + 1.75 if "left" in name else -(600.0 - 1.75)
    assert radius_lane1 == pytest.approx(expected, rel=0.03)


def test_the_ego_drives_on_across_the_bends_junction_tracked(runs):
    """Recording on after the change, the ego drives out of the left bend into the right one
    (across a junction without internal lanes, where SUMO has it on no lane for a step): the
    lane's curvature changes sign under it, the run stays completed and tracked within 5 cm."""
    result = run_scenario(sumo_lc.load_scenario("curve_left_case1",
                                                ["simulation.record_after=20"]), cache=CACHE)
    ts = result.timeseries
    kappa = ts["lane_curvature"].to_numpy()
    assert kappa.max() > 1.0 / 450.0 and kappa.min() < -1.0 / 650.0
    assert result.kpis.outcome == "completed"
    assert result.kpis.max_lateral_error_m <= 0.05
    assert np.abs(ts["road_y"].to_numpy()[ts["time"].to_numpy() > 5.0] - 3.5).max() < 0.05
