"""The reference lane changes of the tracking tests: the paper's cases as quintic moves."""

from __future__ import annotations

from sumo_lc.planning.quintic import LANE_WIDTH_M, quintic_lane_change
from sumo_lc.planning.trajectory import Trajectory

__all__ = ["CASES", "LANE_WIDTH_M", "case", "quintic_lane_change"]

CASES = {
    "20mps_constant": dict(speed_mps=20.0, duration_s=4.0),
    "20mps_variable": dict(speed_mps=20.0, duration_s=4.0, speed_change_mps=-2.0),
    "10mps_constant": dict(speed_mps=10.0, duration_s=3.0),
    "10mps_variable": dict(speed_mps=10.0, duration_s=3.0, speed_change_mps=-2.0),
}
"""The paper's Case 1 (72 km/h) and Case 2 (36 km/h), constant and variable speed."""


def case(name: str) -> Trajectory:
    """The reference of one of :data:`CASES`."""
    return quintic_lane_change(**CASES[name])
