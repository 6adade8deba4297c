"""The safety monitor: the RSS closed form, the predictions, the acceleration estimate, the
decision on constructed situations, and the cross-section checks of its keys."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.scenario import load_scenario
from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.controllers.monitor import (
    AccelerationEstimator,
    Decision,
    Role,
    check,
    emergency_distance_m,
    predict_front_x,
    predict_speed_mps,
    predict_travel_m,
    responding_speed_mps,
    rss_safe_distance_m,
    travelled_m,
)
from sumo_lc.controllers.references import keep_lane_reference, placed_at
from sumo_lc.errors import ScenarioError
from sumo_lc.planning.quintic import quintic_lane_change
from sumo_lc.planning.trajectory import Trajectory

W = 3.5
START_S, START_X, DURATION_S = 10.0, 100.0, 4.0
END_S = START_S + DURATION_S
CONFIG = MonitorConfig(response_time=0.5, max_accel=1.0, min_brake=4.0, max_brake=8.0)
"""RSS's cautious calibration: the hand-worked numbers below use it."""
CHANGE = placed_at(quintic_lane_change(20.0, DURATION_S, lateral_m=W, dt_s=0.02, tail_s=30.0),
                   START_S, START_X)
"""A 4 s lane change at 20 m/s from x = 100 m at t = 10 s, as the controller tracks it."""

configs = st.builds(
    lambda rho, accel, b_min, extra: MonitorConfig(response_time=rho, max_accel=accel,
                                                   min_brake=b_min, max_brake=b_min + extra),
    st.floats(0.0, 3.0), st.floats(0.0, 10.0), st.floats(0.5, 10.0), st.floats(0.0, 5.0))
speeds = st.floats(0.0, 60.0)


def ego_on(reference: Trajectory, time_s: float) -> EgoBody:
    """The ego exactly on ``reference`` at ``time_s``."""
    x, y, yaw, v = (float(c[0]) for c in reference.columns_at(
        time_s, ("x_m", "y_m", "heading_rad", "speed_mps")))
    return EgoBody(x, y, yaw, v, length_m=4.6, width_m=1.8, cg_to_front_m=2.1)


def car(veh_id: str, front_x_m: float, speed_mps: float, y_m: float) -> Neighbour:
    """A 4.6 m x 1.8 m car along the road (the gap field is not read by the monitor)."""
    return Neighbour(veh_id, math.nan, speed_mps, front_x_m, True, front_x_m - 2.3, y_m, 0.0,
                     4.6, 1.8)


def ahead_of(ego: EgoBody, veh_id: str, gap_m: float, speed_mps: float, y_m: float) -> Neighbour:
    return car(veh_id, ego.front_x_m + gap_m + 4.6, speed_mps, y_m)


def behind(ego: EgoBody, veh_id: str, gap_m: float, speed_mps: float) -> Neighbour:
    return car(veh_id, ego.rear_x_m - gap_m, speed_mps, W)


def verdict(time_s: float, leader=None, target_leader=None, target_follower=None,
            accelerations=None, reference: Trajectory = CHANGE):
    ego = ego_on(CHANGE, time_s)
    return check(reference, time_s, ego, Surroundings(leader, target_leader, target_follower,
                                                      None),
                 accelerations or {}, W, CONFIG, end_s=END_S)


# ------------------------------------------------------------------------------ RSS


def test_rss_closed_form_by_hand() -> None:
    # rho 0.5 s, a 1, b_min 4, b_max 8: 10 + 0.125 + 20.5^2 / 8 - 20^2 / 16
    assert rss_safe_distance_m(20.0, 20.0, CONFIG) == pytest.approx(37.65625)
    assert rss_safe_distance_m(0.0, 30.0, CONFIG) == 0.0  # clipped
    np.testing.assert_allclose(rss_safe_distance_m(np.array([20.0, 0.0]), 20.0, CONFIG),
                               [37.65625, 0.0])


@given(configs, speeds, speeds, st.floats(0.0, 20.0))
def test_rss_is_non_negative_and_monotone(config: MonitorConfig, v_r: float, v_f: float,
                                          more: float) -> None:
    d = rss_safe_distance_m(v_r, v_f, config)
    assert d >= 0.0
    assert rss_safe_distance_m(v_r + more, v_f, config) >= d
    assert rss_safe_distance_m(v_r, v_f + more, config) <= d


# ------------------------------------------------------------------------------ predictions


def test_prediction_by_hand_never_reverses() -> None:
    after = np.array([0.0, 1.0, 2.0, 5.0])
    np.testing.assert_allclose(predict_travel_m(20.0, -5.0, after), [0.0, 17.5, 30.0, 40.0])
    np.testing.assert_allclose(predict_speed_mps(20.0, -5.0, after), [20.0, 15.0, 10.0, 0.0])
    np.testing.assert_allclose(predict_travel_m(10.0, 1.0, after), [0.0, 10.5, 22.0, 62.5])
    n = car("a", 50.0, 20.0, 0.0)
    np.testing.assert_allclose(predict_front_x(n, -5.0, after), 50.0 + np.array(
        [0.0, 17.5, 30.0, 40.0]))


@given(speeds, st.floats(-10.0, 5.0), st.lists(st.floats(0.0, 30.0), min_size=2, max_size=8))
def test_predicted_travel_is_monotone_and_kinematic(v: float, a: float,
                                                    after: list[float]) -> None:
    t = np.sort(np.array(after))
    travel = predict_travel_m(v, a, t)
    assert np.all(np.diff(travel) >= -1e-9) and np.all(travel >= -1e-12)
    if a < 0.0:
        assert travel.max() <= v * v / (-2.0 * a) + 1e-6


def test_emergency_distance_by_hand() -> None:
    # equal speeds, the leader braking at b_max: the response time's travel
    assert emergency_distance_m(20.0, 20.0, -8.0, CONFIG) == pytest.approx(10.0)
    # a standing obstacle: v rho + v^2 / (2 b_max)
    assert emergency_distance_m(20.0, 0.0, 0.0, CONFIG) == pytest.approx(35.0)
    # a slower leader at constant speed: the most the gap shrinks, at equal speeds (t = 2 s)
    assert emergency_distance_m(20.0, 8.0, 0.0, CONFIG) == pytest.approx(15.0)
    assert emergency_distance_m(10.0, 20.0, 0.0, CONFIG) == 0.0


@given(configs, speeds, speeds, st.floats(-10.0, 3.0))
@settings(max_examples=50)
def test_emergency_distance_is_the_largest_shrinking_of_the_gap(
        config: MonitorConfig, v_e: float, v_f: float, a_f: float) -> None:
    rho, b = config.response_time, config.max_brake
    t = np.linspace(0.0, rho + v_e / b, 20001)
    ego = v_e * np.minimum(t, rho) + predict_travel_m(v_e, -b, np.maximum(t - rho, 0.0))
    brute = max(float(np.max(ego - predict_travel_m(v_f, a_f, t))), 0.0)
    exact = emergency_distance_m(v_e, v_f, a_f, config)
    assert exact >= brute - 1e-9
    assert exact == pytest.approx(brute, abs=1e-3)


# ------------------------------------------------------------------------------ estimating


def test_acceleration_estimate_follows_speeds_and_forgets() -> None:
    est = AccelerationEstimator(window_s=0.3, memory_s=0.5)
    seen = {}
    for k in range(40):
        t = 0.02 * k
        leader = car("L", 0.0, 20.0 - 3.0 * t, 0.0)
        follower = car("F", 0.0, 25.0, W) if k < 10 else None
        seen = est.update(Surroundings(leader, None, follower, None), t)
        if k == 0:
            assert seen == {"L": 0.0, "F": 0.0}  # one sample: no slope yet
    assert seen["L"] == pytest.approx(-3.0) and set(seen) == {"L"}
    assert est.acceleration_mps2("F") == 0.0  # not seen for 0.6 s: forgotten
    with pytest.raises(ValueError, match="reset"):
        est.update(Surroundings(None, None, None, None), 0.1)
    est.reset()
    assert est.update(Surroundings(car("L", 0.0, 5.0, 0.0), None, None, None), 0.1) == {
        "L": 0.0}


def test_acceleration_estimate_damps_speed_noise() -> None:
    rng = np.random.default_rng(0)
    est = AccelerationEstimator()
    errors = []
    for k in range(2000):
        t = 0.02 * k
        speed = 20.0 + 1.0 * t + rng.normal(0.0, 0.1)
        got = est.update(Surroundings(car("L", 0.0, speed, 0.0), None, None, None), t)["L"]
        if k >= 15:
            errors.append(got - 1.0)
    # 16 samples over 0.3 s: slope noise = 0.1 / sqrt(sum (t - mean t)^2) = 0.27 m/s^2
    assert np.std(errors) == pytest.approx(0.1 / math.sqrt(16 * 255 / 12 * 0.02**2), rel=0.1)
    assert abs(np.mean(errors)) < 0.05


# ------------------------------------------------------------------------------ deciding


def test_free_road_continues() -> None:
    v = verdict(10.5)
    assert v.decision is Decision.CONTINUE and v.conflict is None
    far = verdict(10.5, leader=ahead_of(ego_on(CHANGE, 10.5), "L", 150.0, 20.0, 0.0),
                  target_follower=behind(ego_on(CHANGE, 10.5), "F", 150.0, 20.0))
    assert far.decision is Decision.CONTINUE
    assert "closest" in far.reason


def test_a_follower_closing_fast_before_the_crossing_cancels() -> None:
    ego = ego_on(CHANGE, 10.5)
    assert ego.y_m < 0.5 * W
    v = verdict(10.5, target_follower=behind(ego, "F", 20.0, 30.0))
    assert v.decision is Decision.CANCEL
    assert v.conflict is not None and v.conflict.veh_id == "F"
    assert v.conflict.role is Role.TARGET_FOLLOWER
    assert v.conflict.gap_m < v.conflict.required_m
    assert "target-lane follower F" in v.reason and "cancel" in v.reason
    # the follower matters only once the planned footprint reaches the target lane
    assert v.conflict.time_s > 10.5
    # a cancel curve that stays in the origin lane is what the controller can choose instead
    stay = keep_lane_reference(10.5, ego.x_m, ego.speed_mps, 0.0, 36.0)
    follower = Surroundings(None, None, behind(ego, "F", 20.0, 30.0), None)
    assert check(stay, 10.5, ego, follower, {}, W, CONFIG, end_s=END_S).conflict is None
    assert check(CHANGE, 10.5, ego, follower, {}, W, CONFIG, end_s=END_S).conflict is not None


def test_a_follower_closing_fast_after_the_crossing_aborts() -> None:
    ego = ego_on(CHANGE, 12.5)
    assert ego.y_m > 0.5 * W
    v = verdict(12.5, target_follower=behind(ego, "F", 30.0, 30.0))
    assert v.decision is Decision.ABORT and v.conflict is not None
    assert v.conflict.veh_id == "F" and "after the crossing" in v.reason


def test_a_leader_braking_hard_inside_the_stopping_distance_is_an_emergency() -> None:
    ego = ego_on(CHANGE, 10.5)
    leader = ahead_of(ego, "L", 6.0, 20.0, 0.0)
    v = verdict(10.5, leader=leader, accelerations={"L": -8.0})
    assert v.decision is Decision.EMERGENCY_BRAKE and v.conflict is not None
    assert v.conflict.gap_m == pytest.approx(6.0)
    assert v.conflict.required_m == pytest.approx(emergency_distance_m(
        ego.speed_mps, 20.0, -8.0, CONFIG))
    assert "leader L" in v.reason and "emergency brake" in v.reason
    # the leader being evaded is held to the plan's margin, not to RSS: at the ego's speed it
    # is no conflict; a slow one the change does not escape in time asks for a new speed
    calm = verdict(10.5, leader=ahead_of(ego, "L", 25.0, 20.0, 0.0))
    assert calm.decision is Decision.CONTINUE
    slow = verdict(10.5, leader=ahead_of(ego, "L", 25.0, 5.0, 0.0))
    assert slow.decision is Decision.REPLAN_SPEED and "re-plan the speed" in slow.reason
    assert "the margin is" in slow.reason


def test_a_leader_left_behind_in_the_origin_lane_is_no_conflict() -> None:
    ego = ego_on(CHANGE, 13.5)  # fully in the target lane: the footprint left lane 0
    assert verdict(13.5, leader=ahead_of(ego, "L", 2.0, 15.0, 0.0)).decision is (
        Decision.CONTINUE)


def test_a_target_leader_too_close_asks_for_a_new_speed_profile() -> None:
    ego = ego_on(CHANGE, 11.0)
    v = verdict(11.0, target_leader=ahead_of(ego, "A", 15.0, 18.0, W))
    assert v.decision is Decision.REPLAN_SPEED and v.conflict is not None
    assert v.conflict.role is Role.TARGET_LEADER


def test_a_neighbour_without_a_footprint_is_refused() -> None:
    bare = Neighbour("X", 10.0, 20.0, 130.0)
    with pytest.raises(ValueError, match="neighbour X lacks its footprint"):
        verdict(10.5, leader=bare)


@given(t=st.floats(START_S, END_S), lead=st.none() | st.tuples(st.floats(0.1, 80.0), speeds),
       target_lead=st.none() | st.tuples(st.floats(0.1, 80.0), speeds),
       follow=st.none() | st.tuples(st.floats(0.1, 80.0), speeds),
       accels=st.tuples(*[st.floats(-9.0, 3.0)] * 3), moves=st.tuples(*[st.floats(0.0, 50.0)] * 3))
@settings(max_examples=150, deadline=None)
def test_moving_the_others_away_never_makes_the_verdict_worse(t, lead, target_lead, follow,
                                                              accels, moves) -> None:
    ego = ego_on(CHANGE, t)
    acc = dict(zip(("L", "A", "F"), accels, strict=True))

    def at(extra: tuple[float, float, float]):
        return verdict(
            t, leader=None if lead is None else ahead_of(ego, "L", lead[0] + extra[0],
                                                         lead[1], 0.0),
            target_leader=None if target_lead is None else ahead_of(
                ego, "A", target_lead[0] + extra[1], target_lead[1], W),
            target_follower=None if follow is None else behind(ego, "F", follow[0] + extra[2],
                                                               follow[1]),
            accelerations=acc)

    near, far = at((0.0, 0.0, 0.0)), at(moves)
    assert far.decision.severity <= near.decision.severity, (near.reason, far.reason)
    assert at((0.0, 0.0, 0.0)) == near  # deterministic


# ------------------------------------------------------------------------------ bad keys


@pytest.mark.parametrize("overrides, message", [
    (["planner.replan_period=0.2", "monitor.max_brake=9.5"],
     "monitor.max_brake = 9.5 m/s^2 is above the friction limit vehicle.friction * g = 0.9 * "
     "9.80665 = 8.83 m/s^2"),
    (["planner.replan_period=0.2", "vehicle.friction=0.4"],
     "monitor.min_brake = 6.0 m/s^2 is above the friction limit"),
    (["monitor.horizon=5"], "monitor.horizon is set but the safety monitor is off"),
    (["planner.replan_period=0.01"], "planner.replan_period = 0.01 s is shorter than the "
                                     "control period simulation.step_length = 0.02 s"),
    (["planner.replan_period=0.05", "simulation.step_length=0.1"], "= 0.05 s is shorter"),
])
def test_keys_that_contradict_another_section_are_refused(overrides, message) -> None:
    with pytest.raises(ScenarioError, match=r"^--set: ") as err:
        load_scenario("case1_72kmh", overrides)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_replan_period_of_one_control_period_is_accepted() -> None:
    scenario = load_scenario("case1_72kmh", ["planner.replan_period=0.02",
                                             "monitor.max_brake=8.8"])
    assert scenario.planner.replan_period == 0.02


# ------------------------------------------------------------------------------ the new follower


@given(free=speeds, ego=speeds, after=st.floats(0.0, 10.0), respond=st.floats(0.0, 5.0),
       decel=st.floats(0.5, 6.0))
@settings(max_examples=100, deadline=None)
def test_a_responding_follower_brakes_after_its_response_down_to_the_ego_speed(
        free, ego, after, respond, decel) -> None:
    speed = float(responding_speed_mps(free, ego, after, respond, decel))
    assert min(free, ego) - 1e-9 <= speed <= free + 1e-9
    if after <= respond:
        assert speed == pytest.approx(free)
    else:  # closed form: braking at decel since respond, floored at the ego's speed
        assert speed == pytest.approx(max(free - decel * (after - respond), min(free, ego)))


def test_travel_of_sampled_speeds_is_exact_for_constant_braking() -> None:
    after = np.linspace(0.0, 3.0, 31)
    speed = 30.0 - 2.0 * after
    assert travelled_m(speed[np.newaxis, :], after)[0, -1] == pytest.approx(
        30.0 * 3.0 - 0.5 * 2.0 * 9.0)


def test_a_fast_follower_far_enough_at_entry_is_safe_because_it_responds() -> None:
    # a follower at 28 m/s 110 m behind the ego at 20 m/s: held at constant speed it would be
    # inside its RSS distance at the end of the 4 s change; it brakes once the ego is in its
    # lane (FOLLOWER_RESPONSE_DECEL_MPS2 after its response), and RSS holds at entry and after
    ego = ego_on(CHANGE, START_S)
    gap_m = 110.0
    assert gap_m - (28.0 - 20.0) * DURATION_S < rss_safe_distance_m(28.0, 20.0, CONFIG)
    sur = Surroundings(None, None, behind(ego, "F", gap_m, 28.0), None)
    calm = check(CHANGE, START_S, ego, sur, {}, W, CONFIG, end_s=END_S)
    assert calm.decision is Decision.CONTINUE, calm.reason
    assert 0.0 <= calm.behind_margin_m == calm.margin_m < math.inf
    # too close at entry: the change is cancelled before the crossing
    close = Surroundings(None, None, behind(ego, "F", 90.0, 28.0), None)
    near = check(CHANGE, START_S, ego, close, {}, W, CONFIG, end_s=END_S)
    assert near.decision is Decision.CANCEL and near.behind_margin_m < 0.0


def test_the_follower_acceleration_estimate_below_the_deadband_is_not_extrapolated() -> None:
    ego = ego_on(CHANGE, START_S)
    sur = Surroundings(None, None, behind(ego, "F", 45.0, 28.0), None)

    def margin(accel: float) -> float:
        return check(CHANGE, START_S, ego, sur, {"F": accel}, W, CONFIG,
                     end_s=END_S).behind_margin_m

    steady = margin(0.0)
    # dawdling noise either way, and braking it has not yet shown to be a response, count as 0
    assert margin(0.7) == pytest.approx(steady) and margin(-0.7) == pytest.approx(steady)
    assert margin(-3.0) == pytest.approx(steady)
    # a follower really accelerating is predicted doing so
    assert margin(2.0) < steady - 1.0
