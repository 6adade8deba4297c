"""Limit violations (sumo_lc.kpi.limits): the excess of one series against closed forms and
its properties, the KPI names of the co-simulation and of ``sumo-lc track``, the tracking
KPIs with and without limits. Pure: no MPC, no SUMO (tests/kpi/test_track_limits.py runs
the MPC)."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.control.config import MpcConfig
from sumo_lc.kpi.limits import (
    LimitExcess,
    MotionLimits,
    limit_excess,
    motion_excess,
    step_durations_s,
)
from sumo_lc.kpi.run import RunKpis, kinematics_from_positions
from sumo_lc.kpi.tracking import TrackingKpis, compute_kpis
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.units import GRAVITY_MPS2

DT = 0.02
TRACKING_COLUMNS = [  # the columns compute_kpis reads (control.tracking.TIMESERIES_COLUMNS)
    "time", "ego_x", "ego_y", "ego_speed", "ego_ax", "ego_ay", "ego_steering", "ego_accel",
    "ref_speed", "ref_ax", "ref_ay", "lateral_error", "speed_error", "steering", "accel_cmd",
    "solve_time_s", "fallback"]
steps = st.lists(st.floats(1e-3, 1.0), min_size=1, max_size=60)
samples = st.floats(-50.0, 50.0, allow_nan=False)
limits = st.floats(0.0, 30.0)


def _series(dts: list[float], draw_values: list[float]) -> tuple[np.ndarray, np.ndarray]:
    t = np.concatenate([[0.0], np.cumsum(dts)])
    values = np.resize(np.asarray(draw_values, float), t.size)
    return t, values


@given(steps, st.lists(samples, min_size=1), limits)
def test_time_is_bounded_by_the_record_and_the_excess_is_nonnegative(dts, values, limit):
    t, v = _series(dts, values)
    e = limit_excess(t, v, limit)
    assert 0.0 <= e.time_s <= step_durations_s(t).sum() + 1e-12
    assert step_durations_s(t).sum() == pytest.approx(t[-1] - t[0] + (t[-1] - t[-2]))
    assert e.max == pytest.approx(max(float(np.abs(v).max()) - limit, 0.0))
    assert (e.time_s > 0.0) == (e.max > 0.0)


@given(steps, st.lists(samples, min_size=1), limits)
def test_zero_excess_when_every_sample_is_within_the_limit(dts, values, limit):
    t, v = _series(dts, values)
    v = np.clip(v, -limit, limit)
    assert limit_excess(t, v, limit) == limit_excess(t, v, limit + 1.0)
    assert limit_excess(t, v, limit).time_s == 0.0 and limit_excess(t, v, limit).max == 0.0


@given(steps, st.lists(samples, min_size=1), limits)
def test_the_sign_does_not_matter(dts, values, limit):
    t, v = _series(dts, values)
    assert limit_excess(t, -v, limit) == limit_excess(t, v, limit)


@given(st.lists(samples, min_size=2, max_size=60), limits, st.integers(0, 20),
       st.integers(0, 20), st.floats(0.0, 1.0))
def test_samples_below_the_limit_on_either_side_change_nothing(values, limit, before, after,
                                                              level):
    v = np.asarray(values)
    t = DT * np.arange(v.size)
    quiet = level * limit
    padded_t = DT * np.arange(-before, v.size + after)
    padded = np.concatenate([np.full(before, quiet), v, np.full(after, -quiet)])
    e, p = limit_excess(t, v, limit), limit_excess(padded_t, padded, limit)
    assert p.max == e.max
    assert p.time_s == pytest.approx(e.time_s, abs=1e-9)


@given(steps, st.lists(samples, min_size=2), limits, st.integers(0, 100), st.floats(0.01, 0.99))
def test_a_sample_below_the_limit_between_two_never_lengthens_the_excess(dts, values, limit,
                                                                        where, fraction):
    t, v = _series(dts, values)
    k = where % (t.size - 1)
    t_in = np.insert(t, k + 1, t[k] + fraction * (t[k + 1] - t[k]))
    v_in = np.insert(v, k + 1, 0.5 * limit)
    e, inserted = limit_excess(t, v, limit), limit_excess(t_in, v_in, limit)
    assert inserted.max == e.max
    assert inserted.time_s <= e.time_s + 1e-12


def test_a_small_series_by_hand():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    e = limit_excess(t, np.array([0.0, 3.0, 1.0, -4.5, 2.5]), 2.0)
    assert e.time_s == pytest.approx(0.3)  # three samples above, each held 0.1 s
    assert e.max == pytest.approx(2.5)


@pytest.mark.parametrize("ratio", [0.2, 0.5, 0.9])
def test_a_sine_exceeds_its_limit_for_the_arcsine_fraction_of_the_time(ratio):
    """A sin(2 pi t / T) over whole periods is above L = ratio A for
    1 - (2 / pi) asin(L / A) of the time, by A - L at most."""
    amplitude, period, dt = 3.0, 2.0, 1e-3
    t = dt * np.arange(round(3 * period / dt))
    e = limit_excess(t, amplitude * np.sin(2 * math.pi * t / period), ratio * amplitude)
    duration = t.size * dt
    assert e.time_s == pytest.approx(duration * (1 - 2 / math.pi * math.asin(ratio)),
                                     abs=12 * dt)
    assert e.max == pytest.approx((1 - ratio) * amplitude, abs=1e-4)


def test_nan_samples_are_within_the_limit_and_all_nan_is_nan():
    t = DT * np.arange(4)
    e = limit_excess(t, np.array([np.nan, 5.0, np.nan, np.nan]), 2.0)
    assert e.time_s == pytest.approx(DT) and e.max == 3.0
    none = limit_excess(t, np.full(4, np.nan), 2.0)
    assert math.isnan(none.time_s) and math.isnan(none.max)
    assert math.isnan(limit_excess(np.array([]), np.array([]), 2.0).max)


def test_the_limits_are_the_planners():
    low = MotionLimits.of_planner(PlannerConfig(friction=0.3, ay_max=4.0, ax_max=1.5, v_max=30.0))
    assert low == MotionLimits(1.5, 0.3 * GRAVITY_MPS2, 30.0)  # mu g below ay_max
    assert MotionLimits.of_planner(PlannerConfig()).ay_mps2 == PlannerConfig().ay_max


def test_the_kpi_names_are_those_of_both_kpi_tables_and_read_back():
    excess = LimitExcess(0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    for table in (RunKpis, TrackingKpis):
        names = {f.name for f in dataclasses.fields(table)}
        assert set(excess.kpi_fields()) | set(excess.kpi_fields("plan_")) <= names
    holder = type("Holder", (), excess.kpi_fields("plan_"))
    assert LimitExcess.of_kpis(holder, "plan_") == excess


def test_violations_name_the_limit_and_say_how_long_and_how_much():
    limits = MotionLimits(2.0, 4.0, 25.0)
    e = motion_excess(DT * np.arange(3), np.array([0.0, 2.5, 2.2]), np.zeros(3),
                      np.full(3, 20.0), limits)
    assert e.violations(limits) == [
        "|a_x| above planner.ax_max = 2 m/s^2 for 0.04 s, by up to 0.5 m/s^2"]
    assert LimitExcess(*(math.nan,) * 6).violations(limits) == []


def _tracking_frame(ego_ax: np.ndarray, ref_ax: np.ndarray) -> pd.DataFrame:
    """A closed loop's table driving straight at 20 m/s, the accelerations as given."""
    n = ego_ax.size
    frame = pd.DataFrame(0.0, index=range(n), columns=TRACKING_COLUMNS)
    frame["time"] = DT * np.arange(n)
    frame["ego_x"] = 20.0 * frame["time"]
    frame["ego_speed"] = frame["ref_speed"] = 20.0
    frame["ego_ax"], frame["ref_ax"] = ego_ax, ref_ax
    frame["fallback"] = False
    return frame


def test_tracking_kpis_measure_the_driven_motion_from_positions_and_the_reference():
    ego_ax = np.array([0.0, 2.4, 2.1, 0.0])
    frame = _tracking_frame(ego_ax, np.array([0.0, 1.0, 3.0, 0.0]))
    t = frame["time"].to_numpy()
    frame["ego_x"] = 20.0 * t + 1.5 * t**2  # a_x = 3 m/s^2 from the positions
    without = compute_kpis(frame, MpcConfig())
    assert math.isnan(without.ax_excess_time_s) and math.isnan(without.plan_ax_excess_max_mps2)
    k = compute_kpis(frame, MpcConfig(), MotionLimits(2.0, 4.0, 25.0))
    # the same definition as a co-simulation run's: accelerations from positions
    motion = kinematics_from_positions(t, frame["ego_x"].to_numpy(), frame["ego_y"].to_numpy())
    expected = limit_excess(t, motion.ax_mps2, 2.0)
    assert k.ax_excess_time_s == pytest.approx(expected.time_s)
    assert k.ax_excess_max_mps2 == pytest.approx(expected.max)
    assert k.plan_ax_excess_time_s == pytest.approx(DT) and k.plan_ax_excess_max_mps2 == 1.0
    assert k.ay_excess_time_s == 0.0
