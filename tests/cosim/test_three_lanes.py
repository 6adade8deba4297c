"""Changes left and right from any lane on the straight three-lane motorway, in real SUMO,
and the straight two-lane runs unchanged by it."""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd
import pytest

pytestmark = pytest.mark.slow

NO_TRAFFIC = ("traffic.flow_lane0_vph=0", "traffic.flow_lane1_vph=0", "traffic.flow_lane2_vph=0",
              "simulation.fcd=false")


def _fingerprint(ts: pd.DataFrame) -> str:
    """The per-step table's hash without the columns that measure the machine."""
    kept = ts.drop(columns=[c for c in ts.columns if "solve_time" in c or c.endswith("_time_s")])
    return hashlib.sha256(kept.to_csv().encode()).hexdigest()[:16]


@pytest.mark.parametrize(("name", "fingerprint"), [
    ("case1_72kmh", "65d0d11fb45afc12"), ("traffic_dense", "8fa83f631947c75a"),
    ("cut_in", "e5e8971cf157b746")])
def test_straight_two_lane_runs_are_bit_identical_to_before_lane_choice(run_case, name: str,
                                                                         fingerprint: str) -> None:
    """The fingerprints were taken on main before origin and target lanes became choices
    (commit 6719390, SUMO 1.28.0): the default scenario keys (ego lane 0, the target chosen:
    lane 1) drive the same numbers to the bit."""
    result = run_case(name)
    assert result.kpis.outcome == "completed"
    assert (result.kpis.origin_lane, result.kpis.target_lane) == (0, 1)
    assert _fingerprint(result.timeseries) == fingerprint


def test_a_change_to_the_right_is_the_mirror_image_of_one_to_the_left(run_case) -> None:
    """Without traffic, lane 2 -> 1 and lane 1 -> 2 are the same manoeuvre in their road
    frames (to rounding), mirrored in the network about the lane line between them."""
    right = run_case("motorway3_right", *NO_TRAFFIC)
    left = run_case("motorway3_left", *NO_TRAFFIC)
    assert (right.kpis.origin_lane, right.kpis.target_lane) == (2, 1)
    assert (left.kpis.origin_lane, left.kpis.target_lane) == (1, 2)
    for run in (left, right):
        assert run.kpis.outcome == "completed"
        assert run.kpis.max_lateral_error_m <= 0.05
    a, b = left.timeseries, right.timeseries
    assert len(a) == len(b)
    for column in ("road_x", "road_y", "road_yaw", "ego_speed", "steering"):
        np.testing.assert_allclose(a[column], b[column], atol=1e-6, err_msg=column)
    line = 0.5 * (float(a["ego_y"].iloc[0]) + float(b["ego_y"].iloc[0]))  # the lane line y
    np.testing.assert_allclose(a["ego_y"] - line, line - b["ego_y"], atol=1e-6)
    np.testing.assert_allclose(a["lane_index"].iloc[-1], 2)
    np.testing.assert_allclose(b["lane_index"].iloc[-1], 1)
    assert left.kpis.max_abs_ay_mps2 == pytest.approx(right.kpis.max_abs_ay_mps2, abs=1e-6)


@pytest.mark.parametrize(("name", "origin", "target", "reason"), [
    ("motorway3_left", 1, 2, "overtake_left"), ("motorway3_right", 2, 1, "keep_right")])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_shipped_three_lane_changes_complete_in_traffic(run_case, name: str, origin: int,
                                                            target: int, reason: str,
                                                            seed: int) -> None:
    result = run_case(name, f"simulation.seed={seed}", "simulation.fcd=false")
    k = result.kpis
    assert (k.origin_lane, k.target_lane, k.lane_choice) == (origin, target, reason)
    assert k.outcome == "completed", k.outcome_detail
    assert k.max_lateral_error_m <= 0.05
    assert int(result.timeseries["lane_index"].iloc[-1]) == target
    assert int(result.timeseries["lane_index"].iloc[0]) == origin
