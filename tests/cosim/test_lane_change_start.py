"""The lane-change start of a SUMO-driven ego: SL2015 drifts 0.95 m off its lane's centre, sits
there for seconds, then changes; the change starts when it moves across again, not at the
drift (real SUMO, ``traffic_dense`` seed 3). And the headline comfort figure of a SUMO-driven
ego is a physical one."""

from __future__ import annotations

import numpy as np

from sumo_lc.report.frames import MAIN_KPIS


def test_an_sl2015_change_after_a_drift_starts_when_the_ego_moves_across(run_case):
    result = run_case("traffic_dense", "simulation.seed=3", "simulation.fcd=false",
                      controller="sumo-sl2015")
    k, ts = result.kpis, result.timeseries
    t, y = ts["time"].to_numpy(float), ts["road_y"].to_numpy(float)
    assert k.outcome == "completed"
    # the drift: more than 3 s within 0.9-1.0 m before the change starts
    parked = (t < k.lane_change_start_s) & (y > 0.9) & (y < 1.0)
    assert parked.sum() * 0.02 > 3.0
    assert np.abs(y[t < 8.0]).max() < 0.1  # and it began from the centre long before
    # from the start to the crossing it moves across at more than 0.05 m/s every step
    across = (t >= k.lane_change_start_s) & (t <= k.lane_change_crossing_s)
    assert np.all(np.diff(y[across]) / 0.02 > 0.05)
    assert k.lane_change_duration_s < 5.0


def test_headline_comfort_of_a_sumo_driven_ego_is_physical(run_case):
    """LC2013 moves the ego's position in jumps: the raw second difference of positions reads
    them as > 8 m/s^2, the R79 figure (the report's headline) stays below what speed times
    yaw rate (a physical bound from the heading) gives."""
    result = run_case("traffic_dense", "simulation.seed=3", "simulation.fcd=false",
                      controller="sumo-lc2013")
    k, ts = result.kpis, result.timeseries
    t = ts["time"].to_numpy(float)
    yaw_rate = np.gradient(np.unwrap(ts["road_yaw"].to_numpy(float)), t)
    kinematic = float(np.abs(ts["ego_speed"].to_numpy(float) * yaw_rate).max())
    assert k.max_abs_ay_mps2 > 8.0  # the artefact
    assert k.max_abs_ay_r79_mps2 < kinematic < 4.0
    assert "max_abs_ay_r79_mps2" in MAIN_KPIS and "max_abs_ay_mps2" not in MAIN_KPIS
    assert "max_abs_lateral_jerk_r79_mps3" in MAIN_KPIS
    assert "max_abs_lateral_jerk_mps3" not in MAIN_KPIS
