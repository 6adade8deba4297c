"""KPI maths against closed forms: kinematics from positions, the R79 filters and jerk, the
moving average, the lane-change phases."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.signal import butter, sosfreqz  # the oracle of |H|

from sumo_lc.kpi.phases import lane_change_phases
from sumo_lc.kpi.run import (
    change_side,
    kinematics_from_positions,
    moving_average,
    path_kinematics,
    r79_lateral_acceleration,
    r79_lateral_jerk,
    road_lateral_accel,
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


@settings(max_examples=20)
@given(st.floats(5.0, 35.0), st.floats(200.0, 800.0), st.sampled_from([1.0, -1.0]),
       st.sampled_from([1, -1]))
def test_on_a_bend_a_y_is_in_the_road_frames_handedness(speed, radius, turn, side):
    """Lane keeping on a circle (network coordinates, turning left for ``turn`` 1), recorded
    as a run on a bent road in the road frame of ``side`` (-1: a change to the right, the
    lane's curvature mirrored): a_y from the positions is side turn v^2 / R, positive towards
    the target lane, and all of it is the road's part (v^2 kappa_r, kappa_r recorded in the
    same frame): no manoeuvre of its own."""
    t = np.arange(0.0, 4.0, DT)
    phi = speed / radius * t
    kappa_frame = side * turn / radius
    ts = pd.DataFrame({"time": t, "sumo_ego_x": radius * np.sin(phi),
                       "sumo_ego_y": turn * radius * (1 - np.cos(phi)),
                       "road_x": speed * t, "road_y": np.zeros_like(t),
                       "lane_curvature": np.full_like(t, kappa_frame)})
    kin = path_kinematics(t, ts, side)
    np.testing.assert_allclose(kin.ay_mps2, side * turn * speed**2 / radius, rtol=2e-3)
    own = kin.ay_mps2 - road_lateral_accel(kin.speed_mps, ts["lane_curvature"].to_numpy(),
                                           ts["road_y"].to_numpy())
    np.testing.assert_allclose(own, 0.0, atol=2e-3 * speed**2 / radius)
    assert change_side(1, 0) == -1 and change_side(0, 1) == 1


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


def test_r79_jerk_filters_then_differentiates_then_averages_a_sinusoid():
    """a_y = A sin(w t): in steady state the filter scales it by |H(w)|, the derivative by w
    and the 500 ms moving average by sin(w T / 2) / (w T / 2): the closed form of R79's jerk."""
    t = np.arange(0.0, 60.0, DT)
    amp, freq = 1.5, 0.8  # above the 0.5 Hz cut-off, where the order of the steps matters
    w = 2 * math.pi * freq
    jerk = r79_lateral_jerk(t, amp * np.sin(w * t))
    _, h = sosfreqz(butter(4, 0.5, fs=1 / DT, output="sos"), worN=[freq], fs=1 / DT)
    half = w * 0.5 / 2
    expected = amp * w * abs(h[0]) * math.sin(half) / half
    steady = jerk[t > 20.0]
    assert np.abs(steady).max() == pytest.approx(expected, rel=2e-3)
    # not the old order (average the raw derivative, no filter): that gives amp w sinc
    assert np.abs(steady).max() < 0.2 * amp * w * abs(math.sin(half) / half)


def _phases(y, yaw=None, width=3.5, dt=0.5, hold_s=1.0):
    t = np.arange(len(y)) * dt
    return lane_change_phases(t, np.asarray(y, float),
                              np.zeros(len(y)) if yaw is None else np.asarray(yaw), width,
                              hold_s)


def test_phases_start_cross_and_end_from_the_motion():
    # 3.45 is in the band but the overshoot to 3.7 leaves it before 1 s has passed
    p = _phases([0, 0, 0.05, 0.3, 1.0, 2.0, 3.0, 3.45, 3.7, 3.5, 3.5, 3.5])
    # it moves across from sample 1 on (0.1 m/s to sample 2, above 0.05 m/s)
    assert (p.start_index, p.crossing_index, p.end_index) == (1, 5, 9)
    assert (p.start_s, p.crossing_s, p.end_s, p.duration_s) == (0.5, 2.5, 4.5, 4.0)
    assert p.made
    assert _phases([0, 0, 0.05, 0.3, 1.0, 2.0, 3.0, 3.45, 3.7, 3.5], hold_s=1.0).end_index is None


def test_a_drift_that_settles_before_the_change_is_not_part_of_it():
    # SL2015: 0.95 m off the centre from 10 s to 19 s, then across in about 3.5 s
    t = np.arange(0.0, 30.0, 0.02)
    drift = np.clip((t - 9.0) / 1.0, 0.0, 1.0) * 0.95
    change = np.clip((t - 19.0) / 3.5, 0.0, 1.0) * (3.5 - 0.95)
    y = drift + change
    p = lane_change_phases(t, y, np.zeros_like(t), 3.5, 1.0)
    assert p.start_s == pytest.approx(19.0, abs=0.021)
    assert p.crossing_s == pytest.approx(19.0 + 3.5 * (1.75 - 0.95) / 2.55, abs=0.021)
    # a change begun from anywhere in the lane starts where it began, not at the band's edge
    assert lane_change_phases(t, 0.5 * drift / 0.95 + change, np.zeros_like(t), 3.5).start_s \
        == pytest.approx(19.0, abs=0.021)


def test_a_pause_on_the_way_across_restarts_the_change():
    p = _phases([0, 0, 0.5, 1.0, 1.0, 1.0, 1.5, 2.0, 3.0, 3.5, 3.5, 3.5])
    assert (p.start_index, p.crossing_index) == (5, 7)


def test_a_drift_inside_the_lane_is_no_lane_change():
    p = _phases([0, 0.3, 0.6, 0.9, 0.6, 0.3, 0.0])  # SL2015-style drift: never crosses
    assert not p.made and math.isnan(p.start_s) and math.isnan(p.duration_s)


def test_a_crossing_without_settling_has_no_end():
    p = _phases([0, 1, 2, 3, 3.3, 3.3], yaw=[0, 0.1, 0.1, 0.1, 0.05, 0.05])
    assert p.made and p.end_index is None and math.isnan(p.end_s)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.5, 4.0), min_size=3, max_size=40))
def test_phases_are_ordered_and_consistent(y):
    p = _phases(y)
    if p.made:
        assert p.start_index <= p.crossing_index
        # from the start to the crossing the ego moved across at more than 0.05 m/s each step
        assert all(b - a > 0.05 * 0.5 for a, b in zip(y[p.start_index:p.crossing_index],
                                                       y[p.start_index + 1:p.crossing_index + 1],
                                                       strict=True))
        if p.start_index > 0:
            assert not y[p.start_index] - y[p.start_index - 1] > 0.05 * 0.5
        assert y[p.crossing_index] > 1.75 and all(v <= 1.75 for v in y[:p.crossing_index])
        if p.end_index is not None:  # held in the band for 1 s (two samples at 0.5 s)
            assert p.crossing_index <= p.end_index
            assert all(abs(v - 3.5) <= 0.1 for v in y[p.end_index:p.end_index + 3])
            assert p.end_index + 2 < len(y)
    else:
        assert all(v <= 1.75 for v in y)


def test_the_r79_filter_is_causal():
    """Each filtered sample depends only on the samples up to it (an on-board filter): a
    change of the future leaves the past as it was."""
    t = np.arange(0.0, 20.0, DT)
    ay = np.sin(0.7 * t)
    later = ay.copy()
    later[t > 10.0] += 5.0
    a, b = r79_lateral_acceleration(t, ay), r79_lateral_acceleration(t, later)
    np.testing.assert_array_equal(a[t <= 10.0], b[t <= 10.0])
    assert np.abs(a[t > 11.0] - b[t > 11.0]).max() > 1.0
