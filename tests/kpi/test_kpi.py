"""KPI maths against closed forms: kinematics from positions, the R79 filters, the window."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sumo_lc.kpi.run import (
    kinematics_from_positions,
    lane_change_window,
    moving_average,
    r79_lateral_acceleration,
)

DT = 0.02


@settings(max_examples=40)
@given(st.floats(5.0, 35.0), st.floats(20.0, 500.0), st.sampled_from([1.0, -1.0]))
def test_circular_motion_gives_v_squared_over_r(speed, radius, turn):
    t = np.arange(0.0, 4.0, DT)
    phi = speed / radius * t
    x, y = radius * np.sin(phi), turn * radius * (1 - np.cos(phi))
    kin = kinematics_from_positions(t, x, y)
    inner = slice(2, -2)  # one-sided differences at the ends
    np.testing.assert_allclose(kin.speed_mps[inner], speed, rtol=1e-3)
    np.testing.assert_allclose(kin.ay_mps2[inner], turn * speed**2 / radius, rtol=2e-3)
    np.testing.assert_allclose(kin.ax_mps2[inner], 0.0, atol=1e-3 * speed**2 / radius)


@given(st.floats(1.0, 30.0), st.floats(-3.0, 3.0))
def test_straight_acceleration_is_tangential(v0, accel):
    assume(v0 + 2.0 * accel > 0.5)  # still driving forwards at the end
    t = np.arange(0.0, 2.0, DT)
    x = v0 * t + 0.5 * accel * t**2
    kin = kinematics_from_positions(t, x, np.zeros_like(t))
    np.testing.assert_allclose(kin.ax_mps2[2:-2], accel, atol=1e-6)
    np.testing.assert_allclose(kin.ay_mps2, 0.0, atol=1e-9)


def test_r79_filter_passes_steady_state_and_damps_fast_wiggles():
    t = np.arange(0.0, 30.0, DT)
    step = np.where(t > 1.0, 2.0, 0.0)
    assert r79_lateral_acceleration(t, step)[-1] == pytest.approx(2.0, abs=1e-3)
    fast = np.sin(2 * math.pi * 5.0 * t)  # 5 Hz: a decade above the 0.5 Hz cut-off
    assert np.abs(r79_lateral_acceleration(t, fast)[len(t) // 2:]).max() < 1e-3
    slow = np.sin(2 * math.pi * 0.05 * t)  # well inside the pass band
    assert np.abs(r79_lateral_acceleration(t, slow)[len(t) // 2:]).max() > 0.95


def test_moving_average_is_a_500_ms_window():
    t = np.arange(0.0, 2.0, DT)
    values = np.where(t >= 1.0, 1.0, 0.0)
    avg = moving_average(t, values, 0.5)
    assert avg[np.searchsorted(t, 1.0) + 24] == pytest.approx(1.0)  # 25 samples inside
    assert avg[np.searchsorted(t, 1.0) + 11] == pytest.approx(12 / 25)


def test_lane_change_window_starts_at_the_trigger_and_ends_when_it_stays_in():
    t = np.arange(0.0, 10.0, 0.5)
    offset = np.full_like(t, -3.5)
    offset[8:] = -0.05
    offset[10] = 0.3  # overshoot leaves the band once more
    assert lane_change_window(t, offset, 2) == (1.0, 5.5)
    assert math.isnan(lane_change_window(t, np.full_like(t, -3.5), 2)[1])
    assert all(math.isnan(v) for v in lane_change_window(t, offset, None))
