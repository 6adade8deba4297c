"""The end of the ego's lane (an acceleration lane's): how far a footprint reaches past it
(:func:`~sumo_lc.kpi.phases.lane_end_overrun_m`, the ``off_lane_end`` outcome) against the
corners of the oriented rectangle, and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from sumo_lc.geometry.boxes import OrientedBox
from sumo_lc.kpi.phases import lane_end_overrun_m

W, LENGTH, WIDTH, LA, END = 3.5, 4.6, 1.8, 2.1, 500.0


@given(st.floats(480.0, 520.0), st.floats(-1.0, 5.0), st.floats(-0.5, 0.5))
def test_the_overrun_is_the_farthest_corner_in_the_lane_past_its_end(x, y, yaw) -> None:
    box = OrientedBox.from_reference(x, y, yaw, LENGTH, WIDTH, ref_to_front_m=LA)
    corners = np.asarray(box.corners_m())
    assume(np.abs(corners[:, 1] - 0.5 * W).min() > 1e-9)  # no corner on the line itself
    inside = corners[corners[:, 1] < 0.5 * W]
    expected = float(inside[:, 0].max()) - END if inside.size else -math.inf
    got = lane_end_overrun_m(x, y, yaw, LENGTH, WIDTH, LA, END, W)
    assert got == pytest.approx(expected, abs=1e-9) if inside.size else got == -math.inf


def test_closed_forms() -> None:
    # straight along the lane: the front bumper's distance past the end
    assert lane_end_overrun_m(END - LA + 0.3, 0.0, 0.0, LENGTH, WIDTH, LA, END, W) == (
        pytest.approx(0.3))
    assert lane_end_overrun_m(END - LA - 7.0, 0.0, 0.0, LENGTH, WIDTH, LA, END, W) == (
        pytest.approx(-7.0))
    # wholly over the lane line (the right corners at y - w/2 >= W/2): not in the lane
    assert lane_end_overrun_m(END + 10.0, 0.5 * W + 0.5 * WIDTH, 0.0, LENGTH, WIDTH, LA, END,
                              W) == -math.inf
    # half over the line: its right front corner still counts
    assert lane_end_overrun_m(END - LA + 1.0, 0.5 * W, 0.0, LENGTH, WIDTH, LA, END, W) == (
        pytest.approx(1.0))
    assert lane_end_overrun_m(1e6, 0.0, 0.0, LENGTH, WIDTH, LA, math.inf, W) == -math.inf
