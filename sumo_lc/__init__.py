"""sumo_lc: lane-change collision avoidance with cubic 3-D Bezier planning (Chen et al. 2019),
MPC tracking and SUMO co-simulation.

Public API::

    import sumo_lc
    scenario = sumo_lc.load_scenario("case1_72kmh", overrides={"leader.gap": 35})
    plan = sumo_lc.plan(scenario)
    plan.collision_avoidance.control_points   # 4x3: x [m], y [m], z = speed [m/s]
    plan.lane_change.control_points
    trajectory = plan.sample(0.02)            # time-sampled reference for the MPC
"""

from __future__ import annotations

from sumo_lc.config.scenario import Scenario, available_scenarios, load_scenario
from sumo_lc.errors import (
    InfeasiblePlanError,
    ScenarioError,
    SolverError,
    SumoLcError,
    SumoStartError,
)
from sumo_lc.planning.planner import Plan, plan_manoeuvre
from sumo_lc.planning.trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "InfeasiblePlanError",
    "Plan",
    "Scenario",
    "ScenarioError",
    "SolverError",
    "SumoLcError",
    "SumoStartError",
    "Trajectory",
    "available_scenarios",
    "load_scenario",
    "plan",
]


def plan(scenario: Scenario, previous: Plan | None = None) -> Plan:
    """Plan the scenario's manoeuvre at its trigger (see :func:`plan_manoeuvre`)."""
    return plan_manoeuvre(scenario.situation, scenario.planner, previous)
