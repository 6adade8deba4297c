"""Re-planning from a general reference state (issue 10): continuity at the switch, the plan's
constraints, the cancel curve, and the paper's plan from the paper's start state.

Tolerances at the switch (the re-plan's first sample against the state it starts from): 1e-9
in every quantity (m, rad, 1/m, m/s, m/s^2). The construction makes them exact up to rounding:
P10 is the state's position, P11 lies on its tangent, the start curvature solves K(0) = k0
and z1 follows from a0 (replan.py); the largest jump measured over 298 random re-plans was
1.1e-13 m/s^2 (acceleration; heading 4e-16 rad, curvature 2.5e-15 1/m).
"""

import dataclasses

import numpy as np
import pytest
from _planning import assert_within_limits, plan_or_skip, planner_configs, situations
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.lane_change import END_CURVATURE_MAX_1PM
from sumo_lc.planning.path import Situation, lane_change_from_state
from sumo_lc.planning.planner import plan_manoeuvre
from sumo_lc.planning.replan import Replan, StartState, replan

REPLANNING = settings(max_examples=30, deadline=None,
                      suppress_health_check=[HealthCheck.filter_too_much])
SWITCH_TOLERANCE = 1e-9
STEP_S = 0.02


def configs():
    return planner_configs(36.0)


def situation_at(situation, plan, time_s, state):
    """The leader as seen from ``state`` on ``plan`` at ``time_s``: it drove on at its speed."""
    if time_s > plan.collision_avoidance_time_s:
        return None
    return dataclasses.replace(
        situation, ego_speed_mps=state.speed_mps,
        gap_m=situation.gap_m + situation.leader_speed_mps * time_s - state.x_m)


def assert_continues(new: Replan, state: StartState):
    first = new.sample(STEP_S)
    jumps = {
        "x": first.x_m[0], "y": first.y_m[0] - state.y_m,
        "heading": first.heading_rad[0] - state.heading_rad,
        "curvature": first.curvature_1pm[0] - state.curvature_1pm,
        "speed": first.speed_mps[0] - state.speed_mps,
        "acceleration": first.ax_mps2[0] - state.accel_mps2}
    for name, jump in jumps.items():
        assert abs(jump) <= SWITCH_TOLERANCE, (name, jump)
    assert first.time_s[0] == 0.0


def assert_meets_the_constraints(new: Replan, config: PlannerConfig):
    assert_within_limits(new.dense, config)
    tol = 1 + 1e-6
    last = new.curves[-1].control_points
    t = np.linspace(0.0, 1.0, 2001)
    assert np.abs(bezier.curvature(last, t)).max() <= config.curvature_max * 1.01
    assert np.all(bezier.evaluate(last, t, 1)[:, 0] > 0.0)  # monotone in x, regular
    end = bezier.evaluate(last, [1.0])[0]
    assert end[1] == pytest.approx(new.target_y_m, abs=1e-12)
    assert bezier.heading(last, [1.0])[0] == pytest.approx(0.0, abs=1e-12)
    assert abs(new.end_curvature_1pm) <= END_CURVATURE_MAX_1PM * tol or len(new.curves) == 2
    assert new.lane_change_choice.time_s <= config.time_max
    if new.circle is not None:  # the first curve keeps out of the safety circle
        xy = bezier.evaluate(new.curves[0].control_points[:, :2], t)
        assert np.hypot(*(xy - new.circle.centre).T).min() >= new.circle.radius_m * (1 - 1e-6)


@REPLANNING
@given(situations(), configs(), st.floats(0.0, 1.0))
def test_a_replan_continues_the_old_reference_and_meets_the_constraints(
        situation, config, fraction):
    old = plan_or_skip(situation, config)
    reference = old.sample(STEP_S)
    k = round(fraction * (len(reference) - 1))
    time_s = float(reference.time_s[k])
    state = StartState.on(reference, time_s)
    try:
        new = replan(state, situation.lane_width_m, situation_at(situation, old, time_s, state),
                     config, old)
    except InfeasiblePlanError:
        assume(False)
    assert_continues(new, state)
    assert_meets_the_constraints(new, config)


def test_replans_every_period_along_a_paper_case_continue_each_other_deterministically():
    # as the closed loop does: every 0.2 s re-plan from the current plan's state; a re-plan
    # that cannot end by the current plan's end is refused and the current plan kept
    situation, config = Situation(20.0, 8.333, 30.0, 2.1, 1.8, 3.5), PlannerConfig(v_max=36.0)
    plan, origin_m, since_s, clock_s = plan_manoeuvre(situation, config), 0.0, 0.0, 0.0
    end_m = plan.lane_change_choice.x23_m
    kinds, refused = [], 0
    while clock_s < 3.0:
        period = 0.2
        clock_s += period
        state = StartState.on(plan.sample(STEP_S), since_s + period)
        leader_rear_m = situation.gap_m + 2.1 + situation.leader_speed_mps * clock_s
        seen = None
        if since_s + period <= plan.collision_avoidance_time_s:
            seen = dataclasses.replace(situation, ego_speed_mps=state.speed_mps,
                                       gap_m=leader_rear_m - (origin_m + state.x_m) - 2.1)
        try:
            new = replan(state, situation.lane_width_m, seen, config, plan)
        except InfeasiblePlanError:
            refused += 1
            since_s += period
            continue
        assert_continues(new, state)
        assert_meets_the_constraints(new, config)
        again = replan(state, situation.lane_width_m, seen, config, plan)
        for ours, theirs in zip(new.curves, again.curves, strict=True):  # deterministic
            np.testing.assert_array_equal(ours.control_points, theirs.control_points)
        origin_m += state.x_m
        # never later than the plan it continues: the end does not recede with the ego
        assert origin_m + new.lane_change_choice.x23_m <= end_m + 1e-6
        end_m = origin_m + new.lane_change_choice.x23_m
        plan, since_s = new, 0.0
        kinds.append(len(new.curves))
    assert kinds[0] == 2 and kinds[-1] == 1, kinds  # P1 + P2 from P1, one curve after
    assert len(kinds) >= 8, (kinds, refused)  # on P2 every period re-plans


@settings(max_examples=40, deadline=None)
@given(situations(), st.floats(0.05, 0.95))
def test_a_replan_never_ends_later_than_the_plan_it_continues(situation, fraction):
    config = PlannerConfig(v_max=36.0)
    try:
        plan = plan_manoeuvre(situation, config)
    except InfeasiblePlanError:
        assume(False)
    t = fraction * plan.manoeuvre_time_s
    state = StartState.on(plan.sample(STEP_S), t)
    seen = None
    if t <= plan.collision_avoidance_time_s:
        leader_rear_m = situation.gap_m + situation.cg_to_front_m + situation.leader_speed_mps * t
        seen = dataclasses.replace(situation, ego_speed_mps=state.speed_mps,
                                   gap_m=leader_rear_m - state.x_m - situation.cg_to_front_m)
    try:
        new = replan(state, situation.lane_width_m, seen, config, plan)
    except InfeasiblePlanError:
        return  # refused: the plan stays in force
    assert state.x_m + new.lane_change_choice.x23_m <= plan.lane_change_choice.x23_m + 1e-6


@settings(max_examples=15, deadline=None)
@given(situations(), configs())
def test_from_the_paper_start_state_it_is_the_paper_plan_bit_for_bit(situation, config):
    start = StartState(0.0, 0.0, 0.0, 0.0, situation.ego_speed_mps, 0.0)
    try:
        paper = plan_manoeuvre(situation, config)
    except InfeasiblePlanError:
        with pytest.raises(InfeasiblePlanError):
            replan(start, situation.lane_width_m, situation, config)
        return
    new = replan(start, situation.lane_width_m, situation, config)
    assert len(new.curves) == 2
    for ours, theirs in zip(new.curves, paper.curves, strict=True):
        np.testing.assert_array_equal(ours.control_points, theirs.control_points)
    np.testing.assert_array_equal(new.sample(STEP_S).y_m, paper.sample(STEP_S).y_m)


@st.composite
def turning_back_states(draw):
    """Mid-change states with the heading still towards the target lane (y0 in (0, W/2),
    heading > 0) whose path already bends back (k0 < 0): those a single curve can cancel."""
    return StartState(
        x_m=0.0, y_m=draw(st.floats(0.2, 1.7)), heading_rad=draw(st.floats(0.005, 0.1)),
        curvature_1pm=draw(st.floats(-0.02, -0.002)), speed_mps=draw(st.floats(8.0, 25.0)),
        accel_mps2=draw(st.floats(-0.5, 0.5)))


@REPLANNING
@given(turning_back_states(), st.sampled_from(["variable", "constant"]))
def test_a_cancel_returns_to_the_origin_lane_centre_continuously(state, mode):
    config = PlannerConfig(v_max=36.0, velocity_mode=mode)
    try:
        new = replan(state, 0.0, None, config)
    except InfeasiblePlanError:
        assume(False)
    assert_continues(new, state)
    assert_meets_the_constraints(new, config)


@given(st.floats(0.0, 1.75), st.floats(0.0, 0.15), st.floats(0.0, 0.02), st.floats(8.0, 30.0))
@example(0.01, 0.0, 0.0, 8.0)
@example(0.0, 1e-3, 0.0, 8.0)
@example(1e-8, 0.0, 0.0, 8.0)  # just after a change starts
@example(0.0, 1e-8, 0.0, 30.0)
def test_a_cancel_cannot_start_while_the_path_still_turns_towards_the_target(y0, h0, k0, v0):
    # cross(t, P22 - P20) < 0 for every curve ending on y = 0 with the heading away from it,
    # so K(0) < 0: no single curve continues a left turn (all of P1) into a cancel; a state
    # within 1e-9 of the lane centre is left out (5e-324 rad: the gap is below round-off)
    assume(y0 > 1e-9 or h0 > 1e-9)
    with pytest.raises(InfeasiblePlanError, match="start curvature k0"):
        replan(StartState(0.0, y0, h0, k0, v0, 0.0), 0.0, None, PlannerConfig(v_max=36.0))


def test_cancels_from_turning_back_states_mostly_exist():
    config = PlannerConfig(v_max=36.0)
    outcomes = []
    for y0 in (0.3, 1.2):
        for h0 in (0.01, 0.05):
            for k0 in (-0.005, -0.01):
                try:
                    replan(StartState(0.0, y0, h0, k0, 15.0, 0.0), 0.0, None, config)
                    outcomes.append(True)
                except InfeasiblePlanError:
                    outcomes.append(False)
    assert sum(outcomes) >= 6, outcomes


@settings(max_examples=60, deadline=None)
@given(st.floats(-1.0, 4.0), st.floats(-0.2, 0.2), st.floats(-0.03, 0.03),
       st.sampled_from([0.0, 3.5]), st.floats(5.0, 200.0))
def test_the_curve_from_a_state_starts_with_its_curvature_where_it_reaches_it(
        y0, h0, k0, target, x23):
    found = lane_change_from_state(np.array([0.0, y0]), h0, k0, target, np.array([x23]))
    points, gap = found.points[0], float(found.curvature_gap_1pm[0])
    assert gap >= 0.0
    t = np.linspace(0.0, 1.0, 201)
    assert bezier.heading(points, [0.0])[0] == pytest.approx(h0, abs=1e-12)
    np.testing.assert_allclose(points[3], [x23, target])
    assert bezier.heading(points, [1.0])[0] == pytest.approx(0.0, abs=1e-12)
    assert bezier.curvature(points, [1.0])[0] == pytest.approx(
        float(found.end_curvature_1pm[0]), rel=1e-9, abs=1e-12)
    if gap == 0.0:
        assert bezier.curvature(points, [0.0])[0] == pytest.approx(k0, rel=1e-9, abs=1e-12)
        assert np.all(bezier.evaluate(points, t, 1)[:, 0] > 0.0)
    else:
        assert abs(bezier.curvature(points, [0.0])[0] - k0) == pytest.approx(gap, rel=1e-6)


@settings(max_examples=20, deadline=None)
@given(situations(), st.floats(0.0, 0.95))
def test_what_is_left_of_a_paper_p2_is_a_curve_from_its_state(situation, tau):
    plan = plan_or_skip(situation, PlannerConfig(v_max=36.0))
    p2 = plan.lane_change.control_points[:, :2]
    # the part of P2 after tau (de Casteljau)
    a = (1 - tau) * p2[:-1] + tau * p2[1:]
    b = (1 - tau) * a[:-1] + tau * a[1:]
    rest = np.array([(1 - tau) * b[0] + tau * b[1], b[1], a[2], p2[3]])
    assume(np.hypot(*(rest[1] - rest[0])) > 0.2 and rest[3, 0] - rest[1, 0] > 0.2)
    found = lane_change_from_state(
        rest[0], float(bezier.heading(p2, [tau])[0]), float(bezier.curvature(p2, [tau])[0]),
        situation.lane_width_m, np.array([p2[3, 0]]))
    assert found.curvature_gap_1pm[0] == 0.0
    np.testing.assert_allclose(found.points[0], rest, atol=1e-9)


def test_a_situation_must_match_the_start():
    situation, config = Situation(20.0, 8.333, 30.0, 2.1, 1.8, 3.5), PlannerConfig(v_max=36.0)
    with pytest.raises(ValueError, match="lane width"):
        replan(StartState(0.0, 0.0, 0.0, 0.0, 19.0, 0.0), 3.5, situation, config)
