"""Shared by the planning tests: random situations, and the constraints every plan meets."""

from __future__ import annotations

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import Plan, plan_manoeuvre
from sumo_lc.planning.trajectory import Trajectory


@st.composite
def situations(draw):
    """A slower leader ahead, at city to highway speeds (SI units)."""
    v0 = draw(st.floats(8.0, 33.0))
    return Situation(
        ego_speed_mps=v0,
        leader_speed_mps=draw(st.floats(0.0, v0 - 1.0)),
        gap_m=draw(st.floats(15.0, 90.0)),
        cg_to_front_m=draw(st.floats(1.0, 2.5)),
        vehicle_width_m=draw(st.floats(1.5, 2.0)),
        lane_width_m=draw(st.floats(3.0, 4.0)),
    )


@st.composite
def planner_configs(draw, v_max_mps: float):
    """Planner settings around the defaults: safety radius, speed mode, a_y and friction."""
    return PlannerConfig(
        v_max=v_max_mps,
        safety_radius=draw(st.floats(0.3, 1.0)),
        velocity_mode=draw(st.sampled_from(["variable", "constant"])),
        ay_max=draw(st.floats(2.5, 6.0)),
        friction=draw(st.floats(0.4, 1.0)),
    )


def plan_or_skip(situation: Situation, config: PlannerConfig) -> Plan:
    """The plan, or the example is skipped (hypothesis ``assume``) when there is none."""
    try:
        return plan_manoeuvre(situation, config)
    except InfeasiblePlanError:
        assume(False)
        raise  # unreachable: assume(False) raises


def assert_within_limits(dense: Trajectory, config: PlannerConfig) -> None:
    """Eq. 30-33 and 35 on a dense profile (to 1e-6): speed band, |a_y|, |a_x|, friction."""
    tol = 1 + 1e-6
    assert dense.speed_mps.max() <= config.v_max * tol
    assert dense.speed_mps.min() >= config.v_min / tol
    assert np.abs(dense.ay_mps2).max() <= config.lateral_accel_limit_mps2 * tol
    assert np.abs(dense.ax_mps2).max() <= config.ax_max * tol
    assert np.hypot(dense.ax_mps2, dense.ay_mps2).max() <= config.friction_accel_mps2 * tol


def assert_meets_its_constraints(plan: Plan, config: PlannerConfig) -> None:
    """Eq. 23, 30-33 and 35 on the plan's dense profile (to 1e-6), z10 = z11 = v0 (Eq. 29)."""
    assert_within_limits(plan.dense, config)
    tol = 1 + 1e-6
    k2 = bezier.curvature(plan.lane_change.control_points, np.linspace(0, 1, 401))
    assert np.abs(k2).max() <= config.curvature_max * tol
    p1 = plan.collision_avoidance.control_points
    assert p1[0, 2] == p1[1, 2] == plan.situation.ego_speed_mps
