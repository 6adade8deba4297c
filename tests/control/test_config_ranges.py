"""The MPC's horizons are bounded to what the controller works with and builds in seconds
(issue 13: Np = 1 or 2 lost the ego; Np 200 x Nc 50 built for minutes at 11 GB)."""

from __future__ import annotations

import resource
import time

import pytest

from sumo_lc.config.scenario import load_scenario
from sumo_lc.control.config import (
    MAX_CONTROL_HORIZON,
    MAX_PREDICTION_HORIZON,
    MIN_PREDICTION_HORIZON,
    MpcConfig,
)
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.plan_tracking import track_plan
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.vehicle.params import VehicleParams


def test_the_bounds() -> None:
    assert (MIN_PREDICTION_HORIZON, MAX_PREDICTION_HORIZON, MAX_CONTROL_HORIZON) == (4, 50, 10)
    MpcConfig(prediction_horizon=MIN_PREDICTION_HORIZON, control_horizon=1)
    MpcConfig(prediction_horizon=MAX_PREDICTION_HORIZON, control_horizon=MAX_CONTROL_HORIZON)


@pytest.mark.parametrize(("np_", "nc", "key"), [
    (1, 1, "prediction_horizon"), (2, 1, "prediction_horizon"), (3, 1, "prediction_horizon"),
    (51, 5, "prediction_horizon"), (200, 50, "prediction_horizon"),
    (20, 11, "control_horizon"), (20, 0, "control_horizon"), (4, 5, "control_horizon"),
])
def test_horizons_outside_the_range_are_refused(np_: int, nc: int, key: str) -> None:
    with pytest.raises(ParameterError) as caught:
        MpcConfig(prediction_horizon=np_, control_horizon=nc)
    assert caught.value.key == key


def test_the_cli_refusal_names_the_range() -> None:
    with pytest.raises(ScenarioError, match=r"controller\.prediction_horizon = 2: expected an "
                                            r"integer in \[4, 50\]"):
        load_scenario("case1_72kmh", ["controller.prediction_horizon=2",
                                      "controller.control_horizon=1"])


@pytest.mark.parametrize("name", ["case1_72kmh", "case2_36kmh", "case3_gap25"])
def test_the_shortest_horizon_still_tracks_the_lane_change(name: str) -> None:
    """Np = 4 (the minimum) tracks each case within 0.3 m on the plant (Np = 3 oscillated:
    1.1 m in SUMO)."""
    scenario = load_scenario(name, [f"controller.prediction_horizon={MIN_PREDICTION_HORIZON}",
                                    "controller.control_horizon=1"])
    mpc = MpcController(scenario.controller, scenario.vehicle, cache=False)
    kpis = track_plan(scenario, "variable", mpc).result.kpis
    assert kpis.max_lateral_error_m < 0.3


@pytest.mark.slow
def test_the_largest_horizons_build_in_seconds() -> None:
    """Np 50 x Nc 10 (the maximum), cold (no solver cache): well under a minute and 2 GB."""
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    MpcController(MpcConfig(prediction_horizon=MAX_PREDICTION_HORIZON,
                            control_horizon=MAX_CONTROL_HORIZON), VehicleParams(), cache=False)
    assert time.perf_counter() - start < 60.0
    assert (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024 < 2048
