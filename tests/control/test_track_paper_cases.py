"""Closed-loop tracking of the REAL plans of the paper's Case 1 (72 km/h) and Case 2 (36 km/h),
both speed modes, and ``sumo-lc track`` through the real entry point."""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import sumo_lc
from sumo_lc.cli.main import main
from sumo_lc.cli.track import default_folder
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.plan_tracking import (
    TAIL_S,
    VELOCITY_MODES,
    PlanTracking,
    build_controller,
    kpi_table,
    timeseries_table,
    track_plan,
)
from sumo_lc.control.tracking import TIMESERIES_COLUMNS

CASES = ("case1_72kmh", "case2_36kmh")
RUNS = [(case, mode) for case in CASES for mode in VELOCITY_MODES]
IDS = [f"{case}-{mode}" for case, mode in RUNS]


@pytest.fixture(scope="module")
def mpc() -> MpcController:
    """One controller for every run: both cases share [controller] and [vehicle]."""
    scenarios = [sumo_lc.load_scenario(name) for name in CASES]
    assert all(s.controller == scenarios[0].controller for s in scenarios)
    assert all(s.vehicle == scenarios[0].vehicle for s in scenarios)
    return build_controller(scenarios[0])


@pytest.fixture(scope="module")
def runs(mpc: MpcController) -> dict[tuple[str, str], PlanTracking]:
    return {(case, mode): track_plan(sumo_lc.load_scenario(case), mode, mpc)
            for case, mode in RUNS}


@pytest.mark.parametrize(("case", "mode"), RUNS, ids=IDS)
def test_the_real_plan_is_what_is_tracked(
    runs: dict[tuple[str, str], PlanTracking], case: str, mode: str
) -> None:
    run = runs[(case, mode)]
    assert run.plan.velocity_mode == mode
    dt_s = run.scenario.controller.sample_time
    expected = run.plan.sample(dt_s, tail_s=TAIL_S)
    np.testing.assert_array_equal(run.reference.y_m, expected.y_m)
    ts = run.result.timeseries
    assert np.allclose(np.diff(ts["time"]), dt_s)
    assert ts["time"].iloc[-1] >= run.plan.manoeuvre_time_s + TAIL_S - 2 * dt_s
    if mode == "constant":
        assert np.allclose(run.reference.speed_mps, run.scenario.ego.speed)
    else:
        assert np.ptp(run.reference.speed_mps) > 0.5  # the SQP moved the speed


@pytest.mark.parametrize(("case", "mode"), RUNS, ids=IDS)
def test_lateral_and_speed_errors_are_small(
    runs: dict[tuple[str, str], PlanTracking], case: str, mode: str
) -> None:
    k = runs[(case, mode)].result.kpis
    assert k.rms_lateral_error_m < 0.05
    assert k.max_lateral_error_m < 0.15
    assert k.rms_speed_error_mps < 0.2
    assert k.mpc_fallbacks == 0


@pytest.mark.parametrize(("case", "mode"), RUNS, ids=IDS)
def test_inputs_and_increments_stay_within_bounds_every_step(
    runs: dict[tuple[str, str], PlanTracking], case: str, mode: str
) -> None:
    run = runs[(case, mode)]
    cfg, ts = run.scenario.controller, run.result.timeseries
    steer, acc = ts["steering"].to_numpy(), ts["accel_cmd"].to_numpy()
    tol = 1e-9
    assert np.all(np.abs(steer) <= cfg.max_steering_angle + tol)
    assert np.all((acc >= cfg.min_accel - tol) & (acc <= cfg.max_accel + tol))
    d_steer = np.diff(steer, prepend=ts["ego_steering"].iloc[0])
    d_acc = np.diff(acc, prepend=ts["ego_accel"].iloc[0])
    assert np.all(np.abs(d_steer) <= cfg.max_steering_increment_rad + tol)
    assert np.all(np.abs(d_acc) <= cfg.max_accel_increment_mps2 + tol)
    assert run.result.kpis.bound_violations == 0


@pytest.mark.parametrize(("case", "mode"), RUNS, ids=IDS)
def test_manoeuvre_ends_in_the_target_lane_heading_straight(
    runs: dict[tuple[str, str], PlanTracking], case: str, mode: str
) -> None:
    run = runs[(case, mode)]
    end = run.result.timeseries.iloc[-1]
    assert end["ego_y"] == pytest.approx(3.5, abs=0.05)
    assert abs(end["ego_heading"]) < math.radians(0.5)
    assert abs(run.final_lateral_offset_m) < 0.05
    assert end["ego_speed"] == pytest.approx(end["ref_speed"], abs=0.1)


def test_speed_modes_compare_as_in_the_paper(runs: dict[tuple[str, str], PlanTracking]) -> None:
    """Case 1: variable speed slows and lowers the a_y peak; case 2: it speeds up, shortens
    the lane change and raises the a_y peak (Section 4.2), on the tracked plant as well."""
    c1v, c1c = runs[("case1_72kmh", "variable")], runs[("case1_72kmh", "constant")]
    c2v, c2c = runs[("case2_36kmh", "variable")], runs[("case2_36kmh", "constant")]
    assert c1v.result.timeseries["ego_speed"].iloc[-1] < 20.0 - 0.5
    assert c1v.result.kpis.max_abs_ay_mps2 < c1c.result.kpis.max_abs_ay_mps2
    assert c2v.result.timeseries["ego_speed"].iloc[-1] > 10.0 + 0.5
    assert c2v.plan.lane_change_time_s < c2c.plan.lane_change_time_s
    assert c2v.result.kpis.max_abs_ay_mps2 > c2c.result.kpis.max_abs_ay_mps2


def test_tables_stack_both_modes(runs: dict[tuple[str, str], PlanTracking]) -> None:
    case2 = {mode: runs[("case2_36kmh", mode)] for mode in VELOCITY_MODES}
    ts = timeseries_table(case2)
    assert list(ts.columns) == ["velocity_mode", *TIMESERIES_COLUMNS]
    assert list(ts["velocity_mode"].unique()) == list(VELOCITY_MODES)
    kpis = kpi_table(case2)
    assert list(kpis["velocity_mode"]) == list(VELOCITY_MODES)
    assert set(kpis["scenario"]) == {"case2_36kmh"}


# ---------------------------------------------------------------------- the CLI

REQUIRED_COLUMNS = {
    "time", "ego_x", "ego_y", "ego_heading", "ego_speed", "ego_ax", "ego_ay", "ref_x", "ref_y",
    "ref_heading", "ref_speed", "lateral_error", "steering", "accel_cmd", "solve_time_s",
    "velocity_mode",
}
KPI_COLUMNS = {
    "scenario", "velocity_mode", "rms_lateral_error_m", "max_lateral_error_m",
    "rms_speed_error_mps", "max_abs_ay_mps2", "max_abs_ax_mps2", "bound_violations",
    "mpc_solve_time_median_s", "mpc_solve_time_p99_s", "planned_lane_change_time_s",
    "final_lateral_offset_m", "final_heading_rad",
}


@pytest.mark.slow
def test_track_command_writes_the_run_folder_deterministically(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folders = [tmp_path / "a", tmp_path / "b"]
    for folder in folders:
        assert main(["track", "--scenario", "case2_36kmh", "--out", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "variable" in out and "constant" in out and "lat RMS" in out
    for folder in folders:
        for name in ("timeseries.csv", "kpis.csv", "scenario.toml", "tracking.png"):
            assert (folder / name).is_file(), name
        assert (folder / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ts = [pd.read_csv(folder / "timeseries.csv") for folder in folders]
    assert set(ts[0].columns) >= REQUIRED_COLUMNS
    assert set(ts[0]["velocity_mode"]) == set(VELOCITY_MODES)
    pd.testing.assert_frame_equal(ts[0].drop(columns="solve_time_s"),
                                  ts[1].drop(columns="solve_time_s"))
    kpis = pd.read_csv(folders[0] / "kpis.csv")
    assert set(kpis.columns) >= KPI_COLUMNS
    assert list(kpis["velocity_mode"]) == list(VELOCITY_MODES)
    again = sumo_lc.load_scenario(folders[0] / "scenario.toml")
    assert again.to_toml().splitlines()[1:] == sumo_lc.load_scenario(
        "case2_36kmh").to_toml().splitlines()[1:]


def test_track_command_infeasible_plan_is_one_line_and_non_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["track", "--scenario", "case1_72kmh", "--set", "leader.gap=12",
                 "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code != 0
    assert err.count("\n") == 1 and "infeasible plan" in err
    assert not (tmp_path / "x").exists()


def test_default_folder_is_timestamped_and_never_reused(results_dir: Path) -> None:
    now = dt.datetime(2024, 5, 6, 7, 8, 9, tzinfo=dt.UTC)
    first = default_folder("case1_72kmh", now)
    assert first == Path("results/case1_72kmh/track-20240506-070809")
    first.mkdir(parents=True)
    assert (results_dir / "case1_72kmh" / "track-20240506-070809").is_dir()  # in tmp_path
    assert default_folder("case1_72kmh", now) == first.with_name("track-20240506-070809-2")
