"""Changes left and right from any lane on the straight three-lane motorway, in real SUMO,
and the straight two-lane runs unchanged by it."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow

NO_TRAFFIC = ("traffic.flow_lane0_vph=0", "traffic.flow_lane1_vph=0", "traffic.flow_lane2_vph=0",
              "simulation.fcd=false")


@pytest.mark.parametrize("name", ["case1_72kmh", "traffic_dense", "cut_in"])
def test_straight_two_lane_runs_keep_lane_0_to_1(run_case, name: str) -> None:
    """The default scenario keys (ego lane 0, the target chosen) change from lane 0 to lane 1
    on two lanes; that their numbers are those of the code before the lane choice, to the bit,
    is tests/cosim/test_straight_road_unchanged.py's."""
    result = run_case(name)
    assert result.kpis.outcome == "completed"
    assert (result.kpis.origin_lane, result.kpis.target_lane) == (0, 1)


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
