"""The issue's example of a limit violation: on the nominal plant, ``sumo-lc track`` of
case3_gap25 brakes harder than planner.ax_max although its plan does not, and says so."""

import math

import sumo_lc
from sumo_lc.cli.track import limit_warnings, with_limit_kpis
from sumo_lc.control.plan_tracking import track_plan
from sumo_lc.kpi.limits import LimitExcess


def test_track_flags_case3_gap25_braking_harder_than_ax_max():
    scenario = sumo_lc.load_scenario("case3_gap25")
    run = with_limit_kpis(track_plan(scenario, "variable"))
    k = run.result.kpis
    assert k.max_abs_ax_mps2 > scenario.planner.ax_max
    assert k.plan_ax_excess_time_s == 0.0
    assert 0.0 < k.ax_excess_time_s < 1.0 and 0.0 < k.ax_excess_max_mps2 < 0.5
    assert all(math.isfinite(v) for v in LimitExcess.of_kpis(k).kpi_fields().values())
    warnings = limit_warnings({"variable": run})
    assert len(warnings) == 1 and warnings[0].startswith(
        "variable: driven |a_x| above planner.ax_max = 2 m/s^2")
