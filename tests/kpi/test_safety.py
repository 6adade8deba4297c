"""Surrogate safety measures: closed forms, edge cases, vectorisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sumo_lc.geometry.boxes import OrientedBox, boxes_overlap
from sumo_lc.kpi.safety import (
    bumper_gap_m,
    drac_mps2,
    footprint_shifts_m,
    lane_change_pet_s,
    pet_from_occupancy_s,
    time_headway_s,
    time_to_collision_s,
    ttc_2d_s,
)


def test_paper_case_1_numbers() -> None:
    # ego 20 m/s, leader 8.33 m/s, 30 m gap
    assert float(time_to_collision_s(30.0, 20.0, 8.33)) == pytest.approx(30.0 / 11.67)
    assert float(time_headway_s(30.0, 20.0)) == pytest.approx(1.5)
    assert float(drac_mps2(30.0, 20.0, 8.33)) == pytest.approx(11.67**2 / 60.0)
    assert float(bumper_gap_m(134.5, 4.5, 100.0)) == pytest.approx(30.0)


def test_not_closing_and_contact() -> None:
    assert math.isinf(time_to_collision_s(10.0, 8.0, 8.0))
    assert math.isinf(time_to_collision_s(10.0, 5.0, 8.0))
    assert float(drac_mps2(10.0, 5.0, 8.0)) == 0.0
    assert float(time_to_collision_s(0.0, 10.0, 5.0)) == 0.0
    assert float(time_to_collision_s(-1.0, 10.0, 5.0)) == 0.0
    assert math.isinf(drac_mps2(-0.5, 10.0, 5.0))
    assert math.isinf(time_headway_s(10.0, 0.0))
    assert float(time_headway_s(-1.0, 10.0)) == 0.0


def test_vectorised() -> None:
    gaps = np.array([30.0, 10.0, 0.0, 5.0])
    follower = np.array([20.0, 10.0, 12.0, 8.0])
    leader = 10.0
    ttc = time_to_collision_s(gaps, follower, leader)
    np.testing.assert_allclose(ttc, [3.0, np.inf, 0.0, np.inf])
    np.testing.assert_allclose(drac_mps2(gaps, follower, leader), [100 / 60, 0.0, np.inf, 0.0])
    np.testing.assert_allclose(time_headway_s(gaps, follower), [1.5, 1.0, 0.0, 0.625])


@given(st.floats(0.1, 200.0), st.floats(0.0, 60.0), st.floats(0.0, 60.0))
def test_ttc_and_drac_consistent_with_kinematics(gap: float, vf: float, vl: float) -> None:
    ttc = float(time_to_collision_s(gap, vf, vl))
    drac = float(drac_mps2(gap, vf, vl))
    closing = vf - vl
    assume(closing <= 0 or closing > 1e-6)  # closing**2 underflows for denormal speeds
    if closing <= 0:
        assert math.isinf(ttc) and drac == 0.0
        return
    # constant speeds close the gap in exactly TTC
    assert gap - closing * ttc == pytest.approx(0.0, abs=1e-9 * max(1.0, gap))
    # braking at DRAC matches the leader's speed exactly when the gap reaches 0
    t_match = closing / drac
    assert closing * t_match - 0.5 * drac * t_match**2 == pytest.approx(gap, rel=1e-9)
    assert drac == pytest.approx(closing / (2 * ttc), rel=1e-9)


def test_pet_from_occupancy() -> None:
    t = np.arange(10) * 0.5
    a = np.array([0, 1, 1, 0, 0, 0, 0, 0, 0, 0], dtype=bool)  # leaves: free from t = 1.5
    b = np.array([0, 0, 0, 0, 0, 1, 1, 0, 0, 0], dtype=bool)  # enters at t = 2.5
    assert pet_from_occupancy_s(t, a, b) == pytest.approx(1.0)
    assert pet_from_occupancy_s(t, b, a) == pytest.approx(1.0)  # order-free
    assert pet_from_occupancy_s(t, a, a) == 0.0  # simultaneous occupancy
    assert math.isinf(pet_from_occupancy_s(t, a, np.zeros(10, dtype=bool)))
    with pytest.raises(ValueError, match="one length"):
        pet_from_occupancy_s(t, a[:5], b)


def test_lane_change_pet() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    ego_rear = 50.0 + 20.0 * t
    follower_front = 10.0 + 25.0 * t  # faster follower in the target lane
    entry = 20  # ego enters the target lane at t = 2 s, rear at 90 m
    # follower's front reaches 90 m at t = 3.2 s
    assert lane_change_pet_s(t, ego_rear, follower_front, entry) == pytest.approx(1.2)
    assert math.isinf(lane_change_pet_s(t, ego_rear, 10.0 + 5.0 * t, entry))
    assert lane_change_pet_s(t, ego_rear, ego_rear + 1.0, entry) == 0.0  # side by side
    with pytest.raises(ValueError, match="entry_index"):
        lane_change_pet_s(t, ego_rear, follower_front, 500)


@given(st.floats(-20.0, 200.0), st.floats(0.0, 40.0), st.floats(0.0, 40.0))
def test_scalar_conflict_measures_equal_the_vectorised_ones(gap, v_follow, v_lead):
    from sumo_lc.kpi.safety import conflict_measures

    ttc, headway, drac = conflict_measures(gap, v_follow, v_lead)
    assert ttc == float(time_to_collision_s(gap, v_follow, v_lead))
    assert headway == float(time_headway_s(gap, v_follow))
    assert drac == float(drac_mps2(gap, v_follow, v_lead))


def _sampled_ttc(a, b, horizon=10.0, dt=0.005):
    """Brute force: step both boxes forward and test the overlap (the definition)."""
    for k in range(int(horizon / dt) + 1):
        t = k * dt
        boxes = [OrientedBox(np.array([x + v * math.cos(yaw) * t]),
                             np.array([y + v * math.sin(yaw) * t]), np.array([yaw]),
                             np.array([length]), np.array([width]))
                 for x, y, yaw, length, width, v in (a, b)]
        if boxes_overlap(boxes[0], boxes[1])[0]:
            return t
    return math.inf


@settings(max_examples=25, deadline=None)
@given(dx=st.floats(-40, 40), dy=st.floats(-6, 6), yaw_a=st.floats(-0.3, 0.3),
       yaw_b=st.floats(-0.3, 0.3), va=st.floats(0, 35), vb=st.floats(0, 35))
def test_ttc_2d_is_the_first_touch_of_the_extrapolated_boxes(dx, dy, yaw_a, yaw_b, va, vb):
    a = (0.0, 0.0, yaw_a, 4.6, 1.8, va)
    b = (dx, dy, yaw_b, 4.5, 1.9, vb)
    exact = float(ttc_2d_s(*a, *b, horizon_s=10.0))
    sampled = _sampled_ttc(a, b)
    if math.isinf(exact):
        assert math.isinf(sampled) or sampled >= 10.0 - 0.01
    else:
        assert sampled == pytest.approx(exact, abs=0.006)


def test_ttc_2d_closed_forms():
    # same lane: gap 30 - 4.6 = 25.4 m closing at 10 m/s
    assert float(ttc_2d_s(0, 0, 0, 4.6, 1.8, 20, 30, 0, 0, 4.6, 1.8, 10)) == pytest.approx(2.54)
    # next lane, parallel: never; overlapping now: 0; a missing vehicle: NaN
    assert math.isinf(ttc_2d_s(0, 0, 0, 4.6, 1.8, 20, 30, 3.5, 0, 4.6, 1.8, 10))
    assert float(ttc_2d_s(0, 0, 0, 4.6, 1.8, 20, 2, 0.5, 0, 4.6, 1.8, 10)) == 0.0
    assert math.isnan(ttc_2d_s(0, 0, 0, 4.6, 1.8, 20, math.nan, 0, 0, 4.6, 1.8, 10))


_pose = st.tuples(st.floats(-8, 8), st.floats(-4, 4), st.floats(-0.6, 0.6),
                  st.floats(2.0, 12.0), st.floats(1.0, 2.6))


@given(_pose, _pose, st.floats(-20, 20))
def test_footprint_shifts_are_exactly_the_shifts_at_which_the_rectangles_touch(a, b, s):
    lo, hi = footprint_shifts_m(*a, *b)

    def touch(shift: float) -> bool:
        ax, ay, ayaw, al, aw = a
        return bool(boxes_overlap(OrientedBox(ax + shift, ay, ayaw, al, aw), OrientedBox(*b)))

    if lo > hi:  # no shift along the road makes them touch
        assert not touch(s) and not touch(0.0)
        return
    eps = 1e-7  # touching is a boundary: a rounding either side of it
    assert touch(lo + eps) and touch(hi - eps) and touch(0.5 * (lo + hi))
    assert not touch(lo - eps) and not touch(hi + eps)
    for shift in (0.0, s):
        if abs(shift - lo) > eps and abs(shift - hi) > eps:
            assert touch(shift) == (lo < shift < hi)


def test_footprint_gap_of_aligned_rectangles_is_the_bumper_gap():
    lo, hi = footprint_shifts_m(0.0, 0.0, 0.0, 4.6, 1.8, 30.0, 0.5, 0.0, 4.0, 1.8)
    assert lo == pytest.approx(30.0 - 2.0 - 2.3) and hi == pytest.approx(30.0 + 2.0 + 2.3)
    assert footprint_shifts_m(0.0, 0.0, 0.0, 4.6, 1.8, 30.0, 1.81, 0.0, 4.0, 1.8) == (
        math.inf, -math.inf)
