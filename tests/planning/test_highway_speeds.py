"""Planning at highway speeds (60-130 km/h) and ``planner.v_max`` against the road's limit.

``v_max`` defaults to the road's speed limit (``-1``, :meth:`PlannerConfig.resolved`); the fixed
start of each curve (z10 = z11 = v0 of Eq. 29) is never held to the 1 % margin of the SQP's
grid, and a plan that cannot be made names the condition of Eq. 13-41 it breaks, not the
solver's message.
"""

import re

import pytest
from _planning import assert_meets_its_constraints
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.errors import InfeasiblePlanError, ParameterError
from sumo_lc.planning.config import ROAD_SPEED_LIMIT, PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import plan_manoeuvre

KMH = 1 / 3.6
MOTORWAY_LIMIT_MPS = 130 * KMH
"""A road limited to 130 km/h (the highway network's lanes: 36.11 m/s)."""
CONDITION = re.compile(r"(Eq\. \d+|P12 inside|y13|speed >= v_min|ego not faster|gap)")
"""How the planner's conditions begin: an equation of the paper or a named geometric one."""


def motorway(v0_mps: float, slower_mps: float, time_gap_s: float) -> Situation:
    return Situation(ego_speed_mps=v0_mps, leader_speed_mps=v0_mps - slower_mps,
                     gap_m=time_gap_s * v0_mps, cg_to_front_m=2.1, vehicle_width_m=1.8,
                     lane_width_m=3.5)


@settings(max_examples=60, deadline=None)
@given(v0_kmh=st.floats(60.0, 130.0), slower_kmh=st.floats(10.0, 60.0),
       time_gap_s=st.floats(1.5, 3.0), mode=st.sampled_from(["variable", "constant"]))
def test_a_highway_plan_meets_its_constraints_or_names_the_condition(
        v0_kmh, slower_kmh, time_gap_s, mode):
    config = PlannerConfig(velocity_mode=mode).resolved(MOTORWAY_LIMIT_MPS)
    situation = motorway(v0_kmh * KMH, slower_kmh * KMH, time_gap_s)
    try:
        plan = plan_manoeuvre(situation, config)
    except InfeasiblePlanError as err:
        assert CONDITION.match(err.condition), err.condition
        assert "SLSQP" not in str(err) and "SQP on" not in str(err)
        return
    assert_meets_its_constraints(plan, config)


@pytest.mark.parametrize("v0_kmh", [60, 70, 80, 90, 100, 110, 120, 130])
def test_the_defaults_plan_the_whole_highway_range_at_two_seconds(v0_kmh):
    """Variable speed (the default) plans every leader 10-60 km/h slower, 2 s ahead; at
    130 km/h the ego drives at v_max itself."""
    config = PlannerConfig().resolved(MOTORWAY_LIMIT_MPS)
    for slower_kmh in (10, 20, 30, 40, 50, 60):
        plan = plan_manoeuvre(motorway(v0_kmh * KMH, slower_kmh * KMH, 2.0), config)
        assert_meets_its_constraints(plan, config)


def test_a_start_just_under_v_max_plans():
    """The issue's case: v0 = 24.8 m/s under v_max = 25 m/s, within the SQP's 1 % margin."""
    config = PlannerConfig(v_max=25.0)
    plan = plan_manoeuvre(Situation(24.8, 8.333, 40.0, 2.1, 1.8, 3.5), config)
    assert_meets_its_constraints(plan, config)


def test_a_start_above_v_max_names_both_speeds():
    with pytest.raises(InfeasiblePlanError) as err:
        plan_manoeuvre(motorway(34.0, 5.0, 2.0), PlannerConfig(v_max=30.0))
    assert err.value.condition == "Eq. 33 speed <= v_max"
    assert "v0 = 34.000 m/s above planner.v_max = 30.000 m/s" in str(err.value)


def test_v_max_defaults_to_the_road_limit():
    assert PlannerConfig().v_max == ROAD_SPEED_LIMIT and not PlannerConfig().is_resolved
    resolved = PlannerConfig().resolved(36.11)
    assert resolved.v_max == 36.11 and resolved.is_resolved
    assert PlannerConfig(v_max=25.0).resolved(36.11).v_max == 25.0  # the paper's, kept
    assert PlannerConfig(v_max=36.11).resolved(36.11).v_max == 36.11


def test_v_max_above_the_road_limit_is_refused_naming_both():
    with pytest.raises(ParameterError) as err:
        PlannerConfig(v_max=40.0).resolved(36.0)
    assert str(err.value) == ("planner.v_max = 40.0: at most the road's speed limit 36 m/s "
                              "(the network's lane speed), or -1 for that limit")
    with pytest.raises(ParameterError, match=r"planner\.v_min = 37\.0"):
        PlannerConfig(v_min=37.0).resolved(36.0)


@pytest.mark.parametrize("v_max", [-0.5, 0.0])
def test_v_max_is_minus_one_or_a_speed(v_max):
    with pytest.raises(ParameterError, match="-1 \\(the road's speed limit\\) or a number"):
        PlannerConfig(v_max=v_max)


def test_planning_without_the_road_limit_is_refused():
    with pytest.raises(ParameterError, match=r"PlannerConfig\.resolved"):
        plan_manoeuvre(motorway(30.0, 5.0, 2.0), PlannerConfig())
