"""sumo_lc: lane-change collision avoidance with cubic 3-D Bezier planning (Chen et al. 2019),
MPC tracking and SUMO co-simulation.

Public API::

    import sumo_lc
    scenario = sumo_lc.load_scenario("case1_72kmh", overrides={"leader.gap": 35})
    plan = sumo_lc.plan(scenario)
    plan.collision_avoidance.control_points   # 4x3: x [m], y [m], z = speed [m/s]
    plan.lane_change.control_points
    trajectory = plan.sample(0.02)            # time-sampled reference for the MPC

``import sumo_lc`` is light: it loads the errors only. The scenario loader and the planner
(numpy, scipy, pandas) are imported on first use of the names that need them (PEP 562), and
casadi, libsumo and matplotlib only by the modules that run the MPC, SUMO or the plots.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from sumo_lc.errors import (
    InfeasiblePlanError,
    ScenarioError,
    SolverError,
    SumoLcError,
    SumoStartError,
)

if TYPE_CHECKING:
    from sumo_lc.config.scenario import Scenario, available_scenarios, load_scenario
    from sumo_lc.planning.planner import Plan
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

_LAZY = {
    "Scenario": "sumo_lc.config.scenario",
    "available_scenarios": "sumo_lc.config.scenario",
    "load_scenario": "sumo_lc.config.scenario",
    "Plan": "sumo_lc.planning.planner",
    "Trajectory": "sumo_lc.planning.trajectory",
}
"""Public names imported on first access, and the module each comes from."""


def plan(scenario: Scenario, previous: Plan | None = None) -> Plan:
    """Plan the scenario's manoeuvre at its trigger (see :func:`plan_manoeuvre`), with
    ``planner.v_max`` resolved against the network's speed limit as a run resolves it."""
    from sumo_lc.cosim.sumo.network import load_road
    from sumo_lc.planning.planner import plan_manoeuvre

    limit = load_road(scenario.network_path).speed_limit_mps
    return plan_manoeuvre(scenario.situation, scenario.planner.resolved(limit), previous)


def __getattr__(name: str) -> Any:
    """Import a public name of :data:`_LAZY` from its module on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    """The module's names, the lazily imported ones included."""
    return sorted({*globals(), *__all__})
