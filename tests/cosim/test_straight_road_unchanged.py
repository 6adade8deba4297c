"""On the straight one-edge roads every run is what it was before the ego's road could be a
lane's (s, d) frame (:mod:`sumo_lc.cosim.ego_road`) and before the origin and target lanes
became choices (:mod:`sumo_lc.controllers.lane_choice`): the per-step records of a paper case,
a cut-in and a dense-traffic run hash to the values of the code without either (commit
baf7cf1), every column but the MPC's measured solve time."""

import hashlib

import pandas as pd
import pytest

import sumo_lc
from sumo_lc.cosim.run import ControllerCache, run_scenario

pytestmark = pytest.mark.slow  # three whole runs in SUMO

UNCHANGED = {
    "case1_72kmh": "76bb1f3929ed2c0e2412efcd4e59be7685825ee746bfe4d881f64b0cac855861",
    "cut_in": "1f2011d7470ced30f3db2c67f8a97149b2ce5aa568207994f0fa5d9f6601dacd",
    "traffic_dense": "54e907d3562fa2eec57d51ea413da201840b80a75a6dbdad93e5c5476cff75de",
}
"""SHA-256 of each run's ``timeseries`` (:func:`records_digest`) made by commit baf7cf1
(``python -m tests.cosim.test_straight_road_unchanged`` prints them; the numbers are this
machine's build of SUMO, CasADi and numpy: another build may differ in the last bits)."""


ADDED = ("lane_curvature", "ref_manoeuvre_ay")
"""Columns recorded since that commit (0 and the reference's a_y on a straight road)."""


def records_digest(frame: pd.DataFrame) -> str:
    """SHA-256 of a run's per-step table without its wall-clock column and the columns
    added since (:data:`ADDED`), as CSV."""
    kept = frame.drop(columns=["solve_time_s", *(c for c in ADDED if c in frame)])
    return hashlib.sha256(kept.to_csv().encode()).hexdigest()


def digests() -> dict[str, str]:
    cache = ControllerCache()
    return {name: records_digest(run_scenario(sumo_lc.load_scenario(name),
                                              cache=cache).timeseries)
            for name in UNCHANGED}


def test_straight_road_runs_are_bit_identical_to_the_rigid_frame_code() -> None:
    assert digests() == UNCHANGED


def test_on_a_straight_road_the_added_columns_are_zero_curvature_and_the_reference_ay() -> None:
    frame = run_scenario(sumo_lc.load_scenario("case1_72kmh")).timeseries
    assert (frame["lane_curvature"] == 0.0).all()
    assert frame["ref_manoeuvre_ay"].equals(frame["ref_ay"])


if __name__ == "__main__":
    print(digests())
