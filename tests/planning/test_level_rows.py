"""A level keep-lane reference hands its rows to the interpolation as they are: the same
table, bit for bit, as the one unwrapped from its heading, and so the same windows."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.controllers.references import keep_lane_reference
from sumo_lc.planning.trajectory import COLUMNS, Trajectory


@settings(max_examples=30)
@given(t=st.floats(0.0, 100.0), x=st.floats(-50.0, 500.0), v=st.floats(0.0, 40.0),
       a=st.floats(-9.0, 3.0), lane=st.sampled_from([0.0, 3.5, -3.2]))
def test_the_level_table_is_the_unwrapped_one(t: float, x: float, v: float, a: float,
                                              lane: float) -> None:
    level = keep_lane_reference(t, x, v, a, 33.0, lane)
    checked = Trajectory(**{name: getattr(level, name).copy() for name in COLUMNS})
    assert level._table.tobytes() == checked._table.tobytes()
    window = t + 0.02 * np.arange(1, 21)
    assert (level.columns_at(window, ("x_m", "y_m", "heading_rad", "speed_mps")).tobytes()
            == checked.columns_at(window, ("x_m", "y_m", "heading_rad", "speed_mps")).tobytes())
