"""A real Bezier plan (the paper's case 1) made in the straight planning frame and laid along
the shipped curve's lanes with :func:`sumo_lc.geometry.frenet.lay_along`."""

from __future__ import annotations

import numpy as np
import pytest

from sumo_lc.cosim.sumo.network import (
    NETWORKS_DIR,
    ego_frame_at,
    load_lane_sequence,
    load_road,
    route_lane_ids,
)
from sumo_lc.geometry.frenet import CartesianState, lay_along, to_frenet
from sumo_lc.geometry.lanes import StraightLane
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import Plan, plan_manoeuvre

CURVE = NETWORKS_DIR / "curve.net.xml"
EDGES = ("approach", "left_bend", "right_bend", "exit")
W = 3.5


@pytest.fixture(scope="module")
def plan() -> Plan:
    """Case 1: 20 m/s behind a leader at 8.33 m/s, 30 m ahead."""
    return plan_manoeuvre(Situation(20.0, 8.333, 30.0, 2.1, 1.8, W),
                          PlannerConfig().resolved(36.0))


def _plan_state(plan: Plan, extra_m: float = 30.0) -> CartesianState:
    """The dense plan, then straight on along y = W for ``extra_m`` (as the MPC's reference
    goes on past the plan's end)."""
    dense = plan.dense
    tail = np.linspace(0.0, extra_m, 31)[1:]
    v_end = dense.speed_mps[-1]
    return CartesianState(
        np.concatenate((dense.x_m, dense.x_m[-1] + tail)),
        np.concatenate((dense.y_m, np.full_like(tail, dense.y_m[-1]))),
        np.concatenate((dense.heading_rad, np.zeros_like(tail))),
        np.concatenate((dense.speed_mps, np.full_like(tail, v_end))),
        np.concatenate((dense.ax_mps2, np.zeros_like(tail))),
        np.concatenate((dense.curvature_1pm, np.zeros_like(tail))))


def test_a_plan_laid_on_the_left_bend_reads_back_as_planned(plan: Plan) -> None:
    """In the lane's Frenet frame the mapped plan is the plan: s = s0 + x and d = y, d' the
    plan's slope tan(heading); and its end is lane keeping on the target lane: on lane 1's
    centre line (as SUMO's shape gives it), along its heading, with its curvature; its
    speed there is the plan's end speed scaled by 1 - kappa d for the inner lane."""
    lane0 = load_lane_sequence(CURVE, route_lane_ids(CURVE, EDGES, 0))
    lane1 = load_lane_sequence(CURVE, route_lane_ids(CURVE, EDGES, 1))
    s0 = lane0.piece_starts_m[1] + 30.0  # inside the left bend (radius 405.25 m on lane 0)
    state = _plan_state(plan)
    mapped = lay_along(lane0, state, s0)
    back = to_frenet(lane0, mapped)
    np.testing.assert_allclose(back.s_m, s0 + state.x_m, atol=1e-6)
    np.testing.assert_allclose(back.d_m, state.y_m, atol=1e-6)
    np.testing.assert_allclose(back.d_prime, np.tan(state.yaw_rad), atol=1e-9)
    np.testing.assert_allclose(back.s_dot_mps, state.speed_mps * np.cos(state.yaw_rad),
                               rtol=1e-9)
    # the start: lane keeping on lane 0, a_y = v^2 kappa of the bend plus the plan's own
    kappa0 = float(lane0.curvature_at(s0))
    assert kappa0 == pytest.approx(1.0 / 405.25, rel=0.08)
    assert mapped.curvature_1pm[0] == pytest.approx(kappa0 + state.curvature_1pm[0], abs=1e-12)
    # the end: on lane 1, along it
    end = np.column_stack((mapped.x_m[-30:], mapped.y_m[-30:]))
    on1 = lane1.local_coordinates(end)
    assert np.abs(on1[:, 1]).max() < 0.01
    np.testing.assert_allclose(mapped.yaw_rad[-30:], lane1.heading_at(on1[:, 0]), atol=1e-3)
    np.testing.assert_allclose(mapped.curvature_1pm[-30:], lane1.curvature_at(on1[:, 0]),
                               atol=2e-4)
    scale = 1.0 - lane0.curvature_at(back.s_m[-30:]) * W
    np.testing.assert_allclose(mapped.speed_mps[-30:], state.speed_mps[-30:] * scale,
                               rtol=1e-9)
    np.testing.assert_allclose(mapped.lateral_accel_mps2,
                               mapped.speed_mps**2 * mapped.curvature_1pm, rtol=1e-12)


def test_on_the_straight_road_laying_a_plan_is_the_ego_frame_transform(plan: Plan) -> None:
    """On the two-lane straight road, with the lane's frame the ego frame at 400 m: the
    mapped plan is the rigid transform of today (RoadFrame) to 1e-9."""
    road = load_road()
    frame = ego_frame_at(road, 400.0)
    lane = StraightLane(frame, W, -400.0, road.ego_lane.length_m - 400.0)
    state = _plan_state(plan)
    mapped = lay_along(lane, state, 0.0)
    np.testing.assert_allclose(np.column_stack((mapped.x_m, mapped.y_m)),
                               frame.to_network(state.x_m, state.y_m), atol=1e-9)
    np.testing.assert_allclose(mapped.yaw_rad, frame.yaw_to_network(state.yaw_rad), atol=1e-12)
    np.testing.assert_allclose(mapped.speed_mps, state.speed_mps, rtol=1e-12)
    np.testing.assert_allclose(mapped.curvature_1pm, state.curvature_1pm, atol=1e-12)
    np.testing.assert_allclose(mapped.accel_mps2, state.accel_mps2, atol=1e-9)
