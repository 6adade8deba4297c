"""Shared by the planning tests: random situations, and the constraints every plan meets."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from sumo_lc.planning import bezier
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import Plan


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


def assert_meets_its_constraints(plan: Plan, config: PlannerConfig) -> None:
    """Eq. 23, 30-33 and 35 on the plan's dense profile (to 1e-6), z10 = z11 = v0 (Eq. 29)."""
    d = plan.dense
    tol = 1 + 1e-6
    assert d.speed_mps.max() <= config.v_max * tol
    assert d.speed_mps.min() >= config.v_min / tol
    assert np.abs(d.ay_mps2).max() <= config.lateral_accel_limit_mps2 * tol
    assert np.abs(d.ax_mps2).max() <= config.ax_max * tol
    assert np.hypot(d.ax_mps2, d.ay_mps2).max() <= config.friction_accel_mps2 * tol
    k2 = bezier.curvature(plan.lane_change.control_points, np.linspace(0, 1, 401))
    assert np.abs(k2).max() <= config.curvature_max * tol
    p1 = plan.collision_avoidance.control_points
    assert p1[0, 2] == p1[1, 2] == plan.situation.ego_speed_mps
