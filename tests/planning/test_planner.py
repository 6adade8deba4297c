"""Properties of the Bezier planner (Eq. 9-41) over a wide range of situations."""

import dataclasses

import numpy as np
import pytest
from _planning import assert_meets_its_constraints, plan_or_skip, planner_configs, situations
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier, velocity
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation, tangent_point
from sumo_lc.planning.planner import plan_manoeuvre

PAPER_V_MAX_MPS = 25.0
PLANNING = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.filter_too_much])


def paper_config(**kwargs) -> PlannerConfig:
    """The planner with the paper's speed limit, v_max = 25 m/s (the scenario files' value)."""
    return PlannerConfig(v_max=PAPER_V_MAX_MPS, **kwargs)


def configs():
    return planner_configs(PAPER_V_MAX_MPS)


@PLANNING
@given(situations(), configs())
def test_start_and_end_states(situation, config):
    plan = plan_or_skip(situation, config)
    p1, p2 = (c.control_points for c in plan.curves)
    start, d1, d2 = (bezier.evaluate(p1[:, :2], [0.0], k)[0] for k in (0, 1, 2))
    np.testing.assert_allclose(start, 0.0, atol=1e-12)  # origin at the ego's CoM
    assert d1[0] == pytest.approx(situation.ego_speed_mps)  # Eq. 8: X1'(0) = v0
    assert d1[1] == 0.0 and d2[1] == 0.0 and d2[0] == pytest.approx(0.0, abs=1e-9)
    end, e1, e2 = (bezier.evaluate(p2[:, :2], [1.0], k)[0] for k in (0, 1, 2))
    assert end[1] == pytest.approx(situation.lane_width_m)  # Eq. 24: on the target lane
    assert e1[1] == pytest.approx(0.0, abs=1e-9) and e2[1] == pytest.approx(0.0, abs=1e-9)
    assert e2[0] == pytest.approx(0.0, abs=1e-9)  # X2''(1) = 0
    # speed: z10 = z11 = v0 (Eq. 29), z22 = z23 (Eq. 39) -> zero acceleration at both ends
    assert p1[0, 2] == p1[1, 2] == situation.ego_speed_mps
    assert p2[2, 2] == p2[3, 2]


@PLANNING
@given(situations(), configs())
def test_position_heading_and_speed_slope_are_continuous_at_the_joint(situation, config):
    plan = plan_or_skip(situation, config)
    p1, p2 = (c.control_points for c in plan.curves)
    np.testing.assert_array_equal(p1[3], p2[0])  # P13 = P20, speed included
    h1 = bezier.heading(p1[:, :2], [1.0])[0]
    h2 = bezier.heading(p2[:, :2], [0.0])[0]
    assert h1 == pytest.approx(h2, abs=1e-9)  # Eq. 17-18
    # Eq. 39: dZ/dX equal on both sides, hence a_x continuous
    s1 = (p1[3, 2] - p1[2, 2]) / (p1[3, 0] - p1[2, 0])
    s2 = (p2[1, 2] - p2[0, 2]) / (p2[1, 0] - p2[0, 0])
    assert s1 == pytest.approx(s2, abs=1e-9)
    ax = plan.dense.ax_mps2
    j = plan.dense.joint_index
    assert ax[j - 1] == pytest.approx(ax[j], abs=1e-6)


@PLANNING
@given(situations(), configs())
def test_p13_is_the_tangent_point_and_p1_stays_outside_the_circle(situation, config):
    plan = plan_or_skip(situation, config)
    p1 = plan.collision_avoidance.control_points[:, :2]
    c, r = plan.circle.centre, plan.circle.radius_m
    assert np.hypot(*(p1[3] - c)) == pytest.approx(r, rel=1e-9)
    assert np.dot(p1[3] - c, p1[3] - p1[2]) == pytest.approx(0.0, abs=1e-7)
    assert p1[3, 1] > c[1]  # the far side from the leader
    pts = bezier.evaluate(p1, np.linspace(0.0, 1.0, 2001))
    assert np.hypot(*(pts - c).T).min() >= r * (1 - 1e-9)
    # Eq. 13
    assert situation.ego_speed_mps < p1[3, 0] < c[0]


@PLANNING
@given(situations(), configs())
def test_every_returned_plan_meets_its_constraints(situation, config):
    plan = plan_or_skip(situation, config)
    assert_meets_its_constraints(plan, config)
    choice = plan.lane_change_choice
    x20, y20 = plan.lane_change.control_points[0, :2]
    v0t = situation.ego_speed_mps * choice.time_s  # Eq. 22
    assert choice.x23_m - x20 < v0t < situation.lane_width_m - y20 + choice.x23_m - x20
    assert config.time_min <= choice.time_s <= config.time_max
    assert config.length_min <= choice.length_m <= config.length_max


@settings(max_examples=15, deadline=None)
@given(situations(), configs())
def test_same_inputs_same_plan(situation, config):
    try:
        a = plan_manoeuvre(situation, config)
    except InfeasiblePlanError as err:
        with pytest.raises(InfeasiblePlanError) as again:
            plan_manoeuvre(situation, config)
        assert str(again.value) == str(err)
        return
    b = plan_manoeuvre(situation, config)
    np.testing.assert_array_equal(a.collision_avoidance.control_points,
                                  b.collision_avoidance.control_points)
    np.testing.assert_array_equal(a.lane_change.control_points, b.lane_change.control_points)


@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.1, 5.0), st.floats(0, 2 * np.pi),
       st.floats(1.01, 20.0))
def test_tangent_point_meets_the_tangent_conditions(cx, cy, r, angle, factor):
    centre = np.array([cx, cy])
    point = centre + r * factor * np.array([np.cos(angle), np.sin(angle)])
    t = tangent_point(point, centre, r)
    assert np.hypot(*(t - centre)) == pytest.approx(r, rel=1e-9)
    # Eq. 15 as printed in METHOD.md: |T - P|^2 + r^2 = |C - P|^2
    lhs = np.sum((t - point) ** 2) + r**2
    assert lhs == pytest.approx(np.sum((centre - point) ** 2), rel=1e-9)
    # counter-clockwise of the line to the centre
    u, v = centre - point, t - point
    assert u[0] * v[1] - u[1] * v[0] >= 0


def paper(v0=20.0, vf=8.333, gap=30.0):
    return Situation(v0, vf, gap, 2.1, 1.8, 3.5)


@pytest.mark.parametrize("kwargs, condition", [
    (dict(vf=20.0), "ego not faster than leader"),
    (dict(vf=25.0), "ego not faster than leader"),
    (dict(gap=15.0), "Eq. 13"),
])
def test_infeasible_situations_raise_the_typed_error(kwargs, condition):
    with pytest.raises(InfeasiblePlanError) as err:
        plan_manoeuvre(paper(**kwargs), paper_config())
    assert condition in err.value.condition


def test_p12_inside_the_safety_circle_is_refused():
    # a circle so large that it swallows P12
    with pytest.raises(InfeasiblePlanError, match="P12 inside safety circle"):
        plan_manoeuvre(paper(gap=20.0),
                       paper_config(safety_radius=1.5, min_reserved_distance=7.5))


def test_limits_that_cannot_be_met_are_refused():
    with pytest.raises(InfeasiblePlanError, match="a_y"):
        plan_manoeuvre(paper(gap=25.0), paper_config(ay_max=0.5, velocity_mode="constant"))


def test_case1_variable_speed_slows_down_and_lowers_the_lateral_peak():
    variable = plan_manoeuvre(paper(), paper_config())
    constant = plan_manoeuvre(paper(), paper_config(velocity_mode="constant"))
    assert variable.lane_change.control_points[3, 2] < 20.0 - 0.3
    assert variable.max_lateral_accel_mps2 < constant.max_lateral_accel_mps2
    assert variable.manoeuvre_time_s > constant.manoeuvre_time_s


def test_case2_variable_speed_speeds_up_and_shortens_the_lane_change():
    variable = plan_manoeuvre(paper(v0=10.0), paper_config())
    constant = plan_manoeuvre(paper(v0=10.0), paper_config(velocity_mode="constant"))
    assert variable.lane_change.control_points[3, 2] > 10.0 + 0.5
    assert variable.manoeuvre_time_s < constant.manoeuvre_time_s
    assert variable.max_lateral_accel_mps2 > constant.max_lateral_accel_mps2


def test_case3_path_adapts_to_gap_and_leader_speed():
    x13 = [plan_manoeuvre(paper(gap=g), paper_config()).collision_avoidance.control_points[3, 0]
           for g in (25.0, 30.0, 35.0)]
    assert x13[0] < x13[1] < x13[2]  # Fig. 12
    p = [plan_manoeuvre(paper(vf=vf), paper_config()).collision_avoidance.control_points[3]
         for vf in (8.333, 11.111, 13.889)]
    assert p[0][0] < p[1][0] < p[2][0]  # Fig. 13: a slower leader reserves more distance


def test_constant_speed_time_is_path_length_over_speed():
    plan = plan_manoeuvre(paper(), paper_config(velocity_mode="constant"))
    length = sum(c.arc_length() for c in plan.curves)
    assert plan.manoeuvre_time_s == pytest.approx(length / 20.0, rel=1e-9)


def test_sampled_trajectory_agrees_with_the_curves():
    plan = plan_manoeuvre(paper(), paper_config())
    traj = plan.sample(0.02, tail_s=1.0)
    assert traj.time_s[0] == 0.0 and np.allclose(np.diff(traj.time_s), 0.02)
    assert traj.duration_s == pytest.approx(plan.manoeuvre_time_s + 1.0, abs=0.02)
    # distance travelled = integral of speed over time = arc length
    inside = traj.time_s <= plan.manoeuvre_time_s
    step = np.hypot(np.diff(traj.x_m[inside]), np.diff(traj.y_m[inside]))
    mean_speed = 0.5 * (traj.speed_mps[inside][1:] + traj.speed_mps[inside][:-1])
    np.testing.assert_allclose(step, mean_speed * 0.02, rtol=2e-3)
    # heading is the direction of motion, a_y = K v^2
    np.testing.assert_allclose(traj.ay_mps2, traj.curvature_1pm * traj.speed_mps**2, atol=1e-9)
    assert traj.y_m[-1] == pytest.approx(3.5) and traj.heading_rad[-1] == 0.0


def test_speed_profile_check_rejects_a_profile_over_the_limit():
    plan = plan_manoeuvre(paper(), paper_config())
    limits = velocity.SpeedLimits.from_config(dataclasses.replace(paper_config(), v_max=19.0))
    with pytest.raises(InfeasiblePlanError, match="v_max"):
        velocity.check_limits(plan.collision_avoidance.control_points[:, :2],
                              plan.collision_avoidance.control_points[:, 2], limits, "test")
