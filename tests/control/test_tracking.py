"""Closed-loop tracking of the paper's lane changes (Case 1 at 72 km/h, Case 2 at 36 km/h),
constant and variable speed, plus convergence from perturbed starts (hypothesis)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _references import CASES, LANE_WIDTH_M, case
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import (
    TIMESERIES_COLUMNS,
    TrackingResult,
    advance,
    initial_state_on,
    track,
)
from sumo_lc.kpi.tracking import compute_kpis
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.plots.tracking import plot_tracking
from sumo_lc.vehicle.params import VehicleParams
from sumo_lc.vehicle.plant import VehiclePlant

VEHICLE = VehicleParams()
CONFIG = MpcConfig()
SETTLE_S = 1.5


@pytest.fixture(scope="module")
def mpc() -> MpcController:
    return MpcController(CONFIG, VEHICLE)


@pytest.fixture(scope="module")
def results(mpc: MpcController) -> dict[str, TrackingResult]:
    out = {}
    for name in CASES:
        ref = case(name)
        out[name] = track(ref, VEHICLE, CONFIG, duration_s=ref.duration_s + SETTLE_S, mpc=mpc)
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_lane_change_is_tracked_accurately(results: dict[str, TrackingResult], name: str) -> None:
    k = results[name].kpis
    assert k.rms_lateral_error_m < 0.05
    assert k.max_lateral_error_m < 0.15
    assert k.rms_speed_error_mps < 0.2
    assert k.bound_violations == 0
    assert k.mpc_fallbacks == 0


@pytest.mark.parametrize("name", list(CASES))
def test_lane_change_ends_in_the_target_lane_heading_straight(
    results: dict[str, TrackingResult], name: str
) -> None:
    end = results[name].timeseries.iloc[-1]
    assert end["ego_y"] == pytest.approx(LANE_WIDTH_M, abs=0.05)
    assert abs(end["ego_heading"]) < math.radians(0.5)
    assert abs(end["ego_yaw_rate"]) < 0.01
    assert abs(end["ego_vy"]) < 0.01
    assert end["ego_speed"] == pytest.approx(end["ref_speed"], abs=0.1)


@pytest.mark.parametrize("name", list(CASES))
def test_inputs_and_increments_stay_within_bounds(
    results: dict[str, TrackingResult], name: str
) -> None:
    ts = results[name].timeseries
    steer, acc = ts["steering"].to_numpy(), ts["accel_cmd"].to_numpy()
    tol = 1e-9
    assert np.all(np.abs(steer) <= CONFIG.max_steering_angle + tol)
    assert np.all((acc >= CONFIG.min_accel - tol) & (acc <= CONFIG.max_accel + tol))
    assert np.all(np.abs(np.diff(steer, prepend=0.0)) <= CONFIG.max_steering_increment_rad + tol)
    assert np.all(np.abs(np.diff(acc, prepend=0.0)) <= CONFIG.max_accel_increment_mps2 + tol)


def test_variable_speed_plan_is_followed(results: dict[str, TrackingResult]) -> None:
    ts = results["20mps_variable"].timeseries
    assert ts["ego_speed"].min() == pytest.approx(18.0, abs=0.1)  # the 2 m/s dip
    assert ts["ego_ax"].min() < -1.0 and ts["ego_ax"].max() > 1.0
    peak_const = results["20mps_constant"].kpis.max_abs_ay_mps2
    assert results["20mps_variable"].kpis.max_abs_ay_mps2 < peak_const * 1.2


def test_timeseries_has_the_shared_columns_in_si(results: dict[str, TrackingResult]) -> None:
    ts = results["10mps_constant"].timeseries
    required = {
        "time",
        "ego_x",
        "ego_y",
        "ego_heading",
        "ego_speed",
        "ego_ax",
        "ego_ay",
        "ref_x",
        "ref_y",
        "ref_heading",
        "ref_speed",
        "lateral_error",
        "steering",
        "accel_cmd",
        "solve_time_s",
    }
    assert required <= set(ts.columns)
    assert list(ts.columns) == list(TIMESERIES_COLUMNS)
    dt = np.diff(ts["time"].to_numpy())
    assert np.allclose(dt, CONFIG.sample_time)
    assert ts["ego_speed"].between(9.0, 11.0).all()  # m/s, not km/h
    assert ts["ego_heading"].abs().max() < 0.5  # rad
    assert ts["ego_ay"].abs().max() == pytest.approx(ts["ref_ay"].abs().max(), rel=0.1)


def test_closed_loop_is_deterministic(mpc: MpcController) -> None:
    ref = case("10mps_variable")
    runs = [track(ref, VEHICLE, CONFIG, duration_s=1.0, mpc=mpc).timeseries for _ in range(2)]
    pd.testing.assert_frame_equal(
        runs[0].drop(columns="solve_time_s"), runs[1].drop(columns="solve_time_s")
    )


def test_advance_is_one_control_period(mpc: MpcController) -> None:
    ref = case("20mps_constant")
    plant = VehiclePlant(VEHICLE, initial_state_on(ref), dt_s=CONFIG.sample_time)
    mpc.reset()
    sample = advance(plant, mpc, ref, 0.0)
    assert sample.next_state == plant.state
    assert sample.next_state.x_m == pytest.approx(20.0 * CONFIG.sample_time, rel=1e-3)
    row = sample.to_row()
    assert set(row) == set(TIMESERIES_COLUMNS)
    assert row["lateral_error"] == pytest.approx(0.0, abs=1e-12)


def test_track_accepts_any_trajectory_and_settings_mismatch_is_refused(
    mpc: MpcController,
) -> None:
    t = np.array([0.0, 1.0])
    z = np.zeros(2)
    straight = Trajectory(t, 12.0 * t, z, z, z, np.full(2, 12.0), z, z)
    result = track(straight, VEHICLE, CONFIG, duration_s=3.0, mpc=mpc)  # 2 s past its end
    assert result.kpis.max_lateral_error_m < 1e-6
    assert result.timeseries["ego_x"].iloc[-1] == pytest.approx(12.0 * (3.0 - 0.02), rel=1e-3)
    with pytest.raises(ValueError, match="other settings"):
        track(straight, VEHICLE, dataclasses.replace(CONFIG, weight_lateral=1.0), mpc=mpc)


def test_kpis_count_bound_violations(results: dict[str, TrackingResult]) -> None:
    ts = results["20mps_constant"].timeseries.copy()
    ts.loc[10, "steering"] = CONFIG.max_steering_angle + 0.1  # out of bounds, two jumps
    ts.loc[20, "accel_cmd"] += 1.0  # one jump up, one down
    kpis = compute_kpis(ts, CONFIG)
    assert kpis.bound_violations == 4
    assert kpis.to_frame().shape == (1, len(dataclasses.fields(kpis)))


def test_plot_writes_a_png(results: dict[str, TrackingResult], tmp_path: Path) -> None:
    path = plot_tracking(
        {"constant speed": results["20mps_constant"], "variable speed": results["20mps_variable"]},
        tmp_path / "fig10.png",
        title="Case 1, 72 km/h",
    )
    assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    name=st.sampled_from(["20mps_variable", "10mps_variable", "20mps_constant"]),
    lateral_m=st.floats(-0.5, 0.5),
    heading_deg=st.floats(-5.0, 5.0),
    speed_mps=st.floats(-2.0, 2.0),
)
def test_converges_from_perturbed_starts(
    mpc: MpcController, name: str, lateral_m: float, heading_deg: float, speed_mps: float
) -> None:
    ref = case(name)
    start = initial_state_on(ref)
    start = dataclasses.replace(
        start,
        y_m=start.y_m + lateral_m,
        yaw_rad=start.yaw_rad + math.radians(heading_deg),
        vx_mps=start.vx_mps + speed_mps,
    )
    result = track(
        ref, VEHICLE, CONFIG, initial_state=start, duration_s=ref.duration_s + 2.5, mpc=mpc
    )
    ts = result.timeseries
    assert result.kpis.bound_violations == 0
    assert result.kpis.mpc_fallbacks == 0
    assert result.kpis.max_lateral_error_m < 0.5 + 1.0  # bounded transient
    tail = ts[ts["time"] >= ts["time"].iloc[-1] - 0.5]
    assert tail["lateral_error"].abs().max() < 0.05
    assert tail["heading_error"].abs().max() < math.radians(1.0)
    assert tail["speed_error"].abs().max() < 0.1
    assert tail["ego_y"].iloc[-1] == pytest.approx(LANE_WIDTH_M, abs=0.05)
