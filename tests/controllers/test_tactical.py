"""The tactical layer of the closed loop: driving on without a plan, every vehicle in range,
the tracker, the vType braking limits, gap choice (pure functions and real SUMO runs)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers import gaps, monitor, tactical
from sumo_lc.controllers.bezier import BezierConstant, BezierVariable
from sumo_lc.controllers.closed_loop import ChangeOption, ChangeSupervisor, Mode, choose_option
from sumo_lc.controllers.interface import (
    EgoBody,
    Neighbour,
    Observation,
    Phase,
    RunSetup,
    Surroundings,
)
from sumo_lc.controllers.mandatory import LaneEnd
from sumo_lc.controllers.monitor import follower_min_brake_mps2, rss_safe_distance_m
from sumo_lc.controllers.references import keep_lane_reference, towards_speed
from sumo_lc.controllers.tactical import desired_speed_mps, entry_speed_mps, lane_flow_speed_mps
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.lateral_return import lateral_return
from sumo_lc.planning.quintic import quintic_lane_change

W = 3.5
CHANGE = quintic_lane_change(20.0, 4.0, lateral_m=W, dt_s=0.02, tail_s=6.0)
EGO = EgoBody(100.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1)


def _setup(scenario) -> RunSetup:
    return RunSetup(scenario=scenario, step_s=0.02, start_time_s=0.0, end_time_s=30.0,
                    lane_width_m=W, speed_limit_mps=36.0)


def _leader(gap_m: float, speed_mps: float = 8.333) -> Neighbour:
    front = EGO.front_x_m + gap_m + 4.6
    return Neighbour("leader", gap_m, speed_mps, front, True, front - 2.3, 0.0, 0.0, 4.6, 1.8)


@pytest.mark.parametrize("controller", [BezierVariable, BezierConstant])
def test_without_a_plan_the_closed_loop_keeps_its_lane_and_the_one_shot_gives_up(
        load_case, controller):
    # 20 m behind a leader 11.7 m/s slower: no Bezier change exists (the paper's Eq. 13)
    obs = Observation(0, 0.0, EGO, Surroundings(_leader(20.0), None, None, None))
    one_shot = controller()
    one_shot.reset(_setup(load_case("leader_brakes", "leader.gap=20")))
    assert one_shot.step(obs).outcome is Outcome.INFEASIBLE_PLAN
    closed = controller()
    closed.reset(_setup(load_case("leader_brakes", "leader.gap=20",
                                  "planner.replan_period=0.2")))
    action = closed.step(obs)
    assert action.outcome is None and action.phase is Phase.KEEP_LANE
    assert action.note.startswith("no plan, keeping the lane")
    # it brakes behind the leader (the IDM), up to the MPC's limit
    assert action.reference.ax_mps2[0] < -3.0
    assert action.reference.ax_mps2[0] >= closed.min_accel_mps2 - 1e-9
    assert closed.summary().planning_failures == 1


def test_a_run_without_a_plan_is_driven_and_changes_lane_once_it_can(run_case):
    # 20 m behind a leader 11.7 m/s slower: before, infeasible_plan at t = 0 and nothing
    # simulated; now the ego brakes behind it, tries again every 0.5 s and changes lane once
    # a plan exists
    result = run_case("leader_brakes", "leader.gap=20", "leader.brake_time=-1",
                      "planner.replan_period=0.2", "simulation.duration=12",
                      "simulation.fcd=false")
    k, ts = result.kpis, result.timeseries
    assert k.outcome == Outcome.COMPLETED.value
    assert k.planning_failures >= 2
    assert ts["note"].str.startswith("no plan, keeping the lane").any()
    assert math.isfinite(k.min_gap_m) and k.min_gap_m > 0.0
    assert k.simulated_time_s > 5.0


def test_the_rss_defaults_are_the_documented_closed_forms():
    config = MonitorConfig()
    # d = v rho + a rho^2 / 2 + (v + rho a)^2 / (2 b_min) - v^2 / (2 b_max)
    def closed(v, b_min):
        return v * 0.5 + 0.5 * 0.5 * 0.25 + (v + 0.25) ** 2 / (2 * b_min) - v * v / 12.0
    assert rss_safe_distance_m(20.0, 20.0, config, 4.5) == pytest.approx(closed(20, 4.5))
    assert closed(20, 4.5) == pytest.approx(22.29, abs=0.01)
    assert closed(30, 4.5) == pytest.approx(41.74, abs=0.01)
    assert rss_safe_distance_m(20.0, 20.0, config) == pytest.approx(closed(20, 6.0))
    assert closed(20, 6.0) == pytest.approx(10.90, abs=0.01)


def test_a_follower_is_never_assumed_to_brake_harder_than_its_vtype_decel():
    config = MonitorConfig()
    follower = Neighbour("f", 30.0, 25.0, 60.0, True, 57.7, W, 0.0, 4.6, 1.8, False,
                         decel_mps2=4.5, emergency_decel_mps2=9.0)
    assert follower_min_brake_mps2(follower, config) == 4.5
    unknown = Neighbour("f", 30.0, 25.0, 60.0, True, 57.7, W, 0.0, 4.6, 1.8, False)
    assert follower_min_brake_mps2(unknown, config) == config.min_brake
    # the same gap behind the ego in the target lane: safe for a 6 m/s^2 follower, not for
    # one whose driver brakes at 4.5
    ego = EgoBody(100.0, W, 0.0, 25.0, 4.6, 1.8, 2.1)
    ref = keep_lane_reference(0.0, 100.0, 25.0, 0.0, 36.0, W)
    gap = 0.5 * (rss_safe_distance_m(25.0, 25.0, config, 4.5)
                 + rss_safe_distance_m(25.0, 25.0, config, 6.0))
    def seen(n):
        placed = dataclasses.replace(n, gap_m=gap, front_x_m=ego.rear_x_m - gap,
                                     x_m=ego.rear_x_m - gap - 2.3)
        return Surroundings(None, None, placed, None)
    quick = monitor.check(ref, 0.0, ego, seen(dataclasses.replace(follower, decel_mps2=6.0)),
                          {}, W, config, end_s=0.9)
    normal = monitor.check(ref, 0.0, ego, seen(follower), {}, W, config, end_s=0.9)
    assert quick.decision is monitor.Decision.CONTINUE
    assert normal.decision is not monitor.Decision.CONTINUE


@given(start=st.floats(0.0, 3.0), target=st.floats(0.0, 40.0), rate=st.floats(0.5, 4.0))
@settings(max_examples=60, deadline=None)
def test_a_change_of_speed_keeps_the_path_the_rate_and_is_continuous(start, target, rate):
    new = towards_speed(CHANGE, start, target, rate)
    head = CHANGE.at(start)
    at = new.at(start)
    for name in ("x_m", "y_m", "heading_rad", "curvature_1pm", "speed_mps"):
        assert getattr(at, name)[0] == pytest.approx(getattr(head, name)[0], abs=1e-6), name
    before = new.time_s < start - 1e-9
    np.testing.assert_array_equal(new.speed_mps[before],
                                  CHANGE.speed_mps[CHANGE.time_s < start - 1e-9])
    on = (new.x_m <= CHANGE.x_m[-1]) & ~before
    np.testing.assert_allclose(new.y_m[on], np.interp(new.x_m[on], CHANGE.x_m, CHANGE.y_m),
                               atol=2e-3)
    after = ~before
    rates = np.diff(new.speed_mps[after]) / np.diff(new.time_s[after])
    assert np.all(np.abs(rates) <= rate + 1e-6)
    span = new.time_s[-1] - start
    v0 = float(head.speed_mps[0])
    if span >= abs(target - v0) / rate:
        assert new.speed_mps[-1] == pytest.approx(target, abs=1e-6)


def test_the_desired_speed_after_the_change_is_the_setting_or_the_lanes_flow():
    def car(veh_id, speed, y):
        return Neighbour(veh_id, 20.0, speed, 150.0, False, 147.7, y, 0.0, 4.6, 1.8)
    sur = Surroundings(None, None, None, None,
                       (car("a", 26.0, W), car("b", 30.0, W), car("c", 8.0, 0.0)))
    assert lane_flow_speed_mps(sur, 1, W) == pytest.approx(28.0)
    assert desired_speed_mps(-1.0, sur, W, 36.0) == pytest.approx(28.0)
    assert desired_speed_mps(-1.0, sur, W, 25.0) == 25.0  # never above the limit
    assert desired_speed_mps(22.0, sur, W, 36.0) == 22.0  # ego.desired_speed
    assert desired_speed_mps(-1.0, Surroundings(None, None, None, None), W, 36.0) == 36.0
    # entering: the gap's front vehicle sets the speed, at most the desired one and v_max
    lead = car("a", 26.0, W)
    ahead = Surroundings(None, lead, None, None, (lead,))
    assert entry_speed_mps(ahead, W, 28.0, 36.0) == 26.0
    assert entry_speed_mps(ahead, W, 24.0, 36.0) == 24.0
    assert entry_speed_mps(Surroundings(None, None, None, None), W, 28.0, 20.0) == 20.0


@pytest.mark.slow
def test_the_closed_loop_enters_a_faster_lane_at_speed_and_keeps_its_own_speed_after(run_case):
    # traffic_dense seed 7: the change starts behind the 8.3 m/s leader into a lane flowing at
    # about 28 m/s; before, it kept 8.3-9.5 m/s through the change and after it (the IDM's
    # desired speed was the plan's final one)
    result = run_case("traffic_dense", "simulation.seed=7", "simulation.gap_acceptance=false",
                      "planner.replan_period=0.2", "simulation.fcd=false")
    ts, k = result.timeseries, result.kpis
    assert k.outcome == Outcome.COMPLETED.value
    change = ts[ts["phase"] == Phase.LANE_CHANGE.value]
    assert change["ego_speed"].iloc[-1] > change["ego_speed"].iloc[0] + 2.0
    ax = np.diff(change["ref_speed"].to_numpy()) / np.diff(change["time"].to_numpy())
    assert ax.max() <= 2.0 + 1e-3  # planner.ax_max
    follow = ts[ts["phase"] == Phase.FOLLOW.value]
    assert follow["ego_speed"].iloc[-1] > change["ego_speed"].iloc[-1] + 2.0
    # recorded at least simulation.record_after = 5 s after completion
    assert ts["time"].iloc[-1] >= k.lane_change_end_s + 5.0 - 0.05


def _lane1(veh_id: str, front_x: float, speed: float) -> Neighbour:
    ahead = front_x - 2.3 >= EGO.x_m
    gap = front_x - 4.6 - EGO.front_x_m if ahead else EGO.rear_x_m - front_x
    return Neighbour(veh_id, gap, speed, front_x, False, front_x - 2.3, W, 0.0, 4.6, 1.8,
                     ahead, decel_mps2=4.5)


def test_the_gaps_are_enumerated_rear_to_front_with_their_open_ends():
    cars = (_lane1("b", 40.0, 28.0), _lane1("a", 160.0, 28.0), _lane1("m", 100.0, 28.0))
    sur = Surroundings(None, None, None, None, cars)
    assert [g.name for g in gaps.enumerate_gaps(sur, W)] == ["-/b", "b/m", "m/a", "a/-"]


@given(gap_m=st.floats(5.0, 200.0), v_f=st.floats(5.0, 40.0), v_e=st.floats(2.0, 35.0))
@settings(max_examples=80, deadline=None)
def test_a_gap_fits_exactly_when_its_follower_is_far_enough_behind(gap_m, v_f, v_e):
    ego = dataclasses.replace(EGO, speed_mps=v_e)
    follower = _lane1("f", ego.rear_x_m - gap_m, v_f)
    model = gaps.FitModel()
    align = gaps.predict_gap(gaps.Gap(follower, None), ego, model)
    need = gaps.follower_distance_m(follower, v_e, model)
    if gap_m >= need:
        assert align == 0.0
    elif v_e > v_f:  # the ego pulls away: it fits once the gap has grown to need
        expected = (need - gap_m) / (v_e - v_f)
        assert align == pytest.approx(expected) if expected <= gaps.HORIZON_S else (
            align == math.inf)
    else:
        assert align == math.inf
    # a gap that fits never asks its follower for more than comfortable braking behind the
    # ego accelerating into the lane
    if align == 0.0:
        assert gaps.imposed_decel_mps2(v_f, v_e, gap_m, model.entry_accel_mps2) <= (
            gaps.COMFORT_DECEL_MPS2 + 1e-9)


@given(v_f=st.floats(5.0, 40.0), v_e=st.floats(2.0, 35.0))
@settings(max_examples=60, deadline=None)
def test_the_fitting_distance_holds_rss_from_the_entry_on_against_a_responding_follower(
        v_f, v_e):
    model = gaps.FitModel()
    follower = _lane1("f", EGO.rear_x_m - 50.0, v_f)
    need = gaps.follower_distance_m(follower, v_e, model)
    # at the entry the follower, at constant speed so far, is at least its RSS distance back
    t_in = gaps.ENTRY_FRACTION * model.change_s
    a = model.entry_accel_mps2
    gap_in = need - (v_f - v_e) * t_in + 0.5 * a * t_in * t_in
    rss_in = monitor.rss_safe_distance_m(v_f, v_e + a * t_in, model.monitor,
                                         monitor.follower_min_brake_mps2(follower,
                                                                         model.monitor))
    assert gap_in >= rss_in - 1e-6


def test_the_cheapest_gap_is_chosen_kept_with_hysteresis_and_a_change_has_a_reason():
    # a large gap arriving from behind (fits later) and a full lane otherwise
    near = _lane1("n", EGO.rear_x_m - 10.0, 28.0)
    far = _lane1("f", EGO.rear_x_m - 400.0, 28.0)
    ahead = _lane1("a", EGO.front_x_m + 30.0, 28.0)
    sur = Surroundings(None, None, None, None, (far, near, ahead))
    first = gaps.choose(sur, EGO, W, None)
    assert first.chosen is not None and first.changed
    assert "first choice" in first.note and first.note.startswith("chose gap")
    assert len(first.considered) == 4
    again = gaps.choose(sur, EGO, W, first.chosen.gap.name)
    assert again.chosen.gap.name == first.chosen.gap.name and not again.changed
    gone = gaps.choose(Surroundings(None, None, None, None, (ahead,)), EGO, W, "x/y")
    assert gone.changed and "no longer in range" in gone.note
    # nothing fits: no choice, and the note says why
    wall = tuple(_lane1(f"c{i}", EGO.x_m + 8.0 * i, EGO.speed_mps) for i in range(-3, 4))
    none = gaps.choose(Surroundings(None, None, None, None, wall), EGO, W, None)
    assert none.chosen is None and none.note.startswith("no gap fits")


def test_lining_up_slows_for_a_gap_behind_and_never_beyond_the_bounds():
    behind = _lane1("b", EGO.rear_x_m - 150.0, EGO.speed_mps)
    lead = _lane1("l", EGO.rear_x_m - 60.0, EGO.speed_mps)
    option = gaps.option_for(gaps.Gap(behind, lead), EGO, gaps.FitModel())
    accel = gaps.alignment_accel_mps2(option, EGO, gaps.FitModel())
    assert gaps.ALIGN_ACCEL_MPS2[0] <= accel < 0.0


def test_time_to_spare_is_the_ttc_against_the_comfortable_change():
    assert not tactical.has_time_to_spare(20.0, _leader(30.0))  # case 1: TTC 2.6 s
    assert tactical.has_time_to_spare(20.0, _leader(100.0))  # TTC 8.6 s > 1.5 x 5 s
    assert tactical.has_time_to_spare(20.0, _leader(10.0, speed_mps=25.0))  # not closing
    config = PlannerConfig().resolved(36.0)
    assert tactical.comfort_config(config).ay_max == tactical.COMFORT_AY_MPS2


def test_a_change_with_time_to_spare_is_comfortable_and_the_paper_case_stays_evasive(run_case):
    spare = run_case("case1_72kmh", "leader.gap=100", "planner.replan_period=0.2",
                     "simulation.duration=14", "simulation.fcd=false").kpis
    paper = run_case("case1_72kmh", "planner.replan_period=0.2", "simulation.duration=8",
                     "simulation.fcd=false").kpis
    assert spare.outcome == paper.outcome == Outcome.COMPLETED.value
    assert spare.max_abs_ay_r79_mps2 <= 1.0  # UN R79's filtered a_y
    assert paper.max_abs_ay_r79_mps2 > 1.5  # the evasive plan the paper's figures show
    assert spare.lane_change_duration_s > paper.lane_change_duration_s


def _beside_a_fast_follower(origin_lane_end: LaneEnd | None = None):
    """A supervised quintic change at t = 2 s (y = 1.7 m, just short of the lane line) that
    first sees a target-lane follower 51 m back at 48 m/s (closing_follower at 40 m/s traffic):
    finishing would need 14 m/s^2 of it. Returns the supervisor after that step and the ego."""
    config = PlannerConfig().resolved(36.0)
    t = 2.0
    at = CHANGE.at(t)
    x, y, yaw, v = (float(getattr(at, c)[0]) for c in ("x_m", "y_m", "heading_rad",
                                                         "speed_mps"))
    ego = EgoBody(x, y, yaw, v, 4.6, 1.8, 2.1)
    gap = 51.0
    follower = Neighbour("f", gap, 48.0, ego.rear_x_m - gap, True, ego.rear_x_m - gap - 2.3,
                         W, 0.0, 4.6, 1.8, False, decel_mps2=4.5, emergency_decel_mps2=9.0)
    obs = Observation(100, t, ego, Surroundings(None, None, follower, None, (follower,)))
    start_obs = Observation(0, 0.0, EgoBody(0.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1),
                            Surroundings(None, None, None, None))

    def replan(start, target_y, leader, previous):
        return lateral_return(start, target_y, config)

    sup = ChangeSupervisor(CHANGE, _Quintic(), start_obs, replan, lane_width_m=W, step_s=0.02,
                           replan_period_s=0.2, tail_s=6.0, config=MonitorConfig(),
                           max_brake_mps2=6.0, collision_avoidance_end_s=0.0,
                           leader_margin_m=5.0, estimator=monitor.AccelerationEstimator(),
                           origin_lane_end=origin_lane_end)
    sup.step(obs)
    return sup, ego


def test_the_option_asking_the_follower_least_beyond_its_normal_braking_is_chosen():
    # finishing asks the 48 m/s follower to shed 15 m/s beyond its decel; a return, whose
    # centre crosses the line only briefly, asks less of it
    sup, _ = _beside_a_fast_follower()
    assert sup.mode is Mode.CANCEL
    assert "by imposed braking and margin" in sup.note
    assert "abort +inf m, f brakes 9.0 m/s^2 (within emergency braking, 15.3 m/s" in sup.note


@pytest.mark.parametrize("room_m", [8.0, 30.0, 45.0, 60.0, 120.0])
def test_a_cancel_into_an_ending_lane_stops_before_its_end_or_is_not_taken(room_m):
    # the same conflict (the abort excluded) with the origin lane ending room_m ahead of the
    # ego's front (an on-ramp): a return must stop its front the stop margin before the end
    probe, ego = _beside_a_fast_follower()
    end = LaneEnd(ego.front_x_m + room_m)
    sup, _ = _beside_a_fast_follower(end)
    need = end.stopping_decel_mps2(ego.front_x_m, ego.speed_mps)
    if need > 6.0:  # not even braking hard stops in time: no return
        assert sup.mode is not Mode.CANCEL
        assert "the origin lane ends" in sup.note
        return
    if need > 3.0:
        # only the hard return may stop in time, and braking hard while its centre is briefly
        # over the line brings the 48 m/s follower into it: finishing asks less
        assert sup.mode is Mode.ABORT
        assert "cancel braking hard +inf m, f brakes inf m/s^2" in sup.note
        return
    assert sup.mode is Mode.CANCEL
    ref = sup.reference
    if need < end.brake_onset_mps2:  # far enough: the keep-lane stop comes after the return
        np.testing.assert_array_equal(ref.speed_mps, probe.reference.speed_mps)
        return
    # braking at the constant deceleration that stops the front at the stop margin (along
    # the path: the sideways part of the return makes it stop a few cm short in x)
    front = ref.x_m + ego.cg_to_front_m * np.cos(ref.heading_rad)
    stop_front = front[-1] + ref.speed_mps[-1] ** 2 / (2.0 * need)
    assert end.end_x_m - end.stop_margin_m - 0.3 <= stop_front
    assert stop_front <= end.end_x_m - end.stop_margin_m + 1e-6
    moving = ref.speed_mps > 1e-6
    assert np.abs(ref.ax_mps2[moving][1:] + need).max() < 1e-6


class _Quintic:
    collision_avoidance_time_s = 0.0

    def sample(self, dt_s: float, tail_s: float = 0.0):
        return quintic_lane_change(20.0, 4.0, lateral_m=W, dt_s=dt_s, tail_s=tail_s)


@pytest.mark.parametrize("lateral_speed, decision", [
    (math.nan, monitor.Decision.CONTINUE), (0.0, monitor.Decision.CONTINUE),
    (-0.3, monitor.Decision.CONTINUE),  # below the threshold: sensor noise, not a cut-in
    (-1.0, monitor.Decision.REPLAN_SPEED)])
def test_a_cut_in_is_predicted_from_its_lateral_motion_before_it_crosses(lateral_speed,
                                                                         decision):
    # the ego keeps lane 0 at 20 m/s; a car 20 m ahead in lane 1 at 15 m/s, still wholly in
    # its lane, moving towards the ego's lane at 1 m/s: it overlaps lane 0 after 0.85 s, where
    # the ego would be closer than RSS allows
    ego = EGO
    ref = keep_lane_reference(0.0, ego.x_m, 20.0, 0.0, 36.0)
    front = ego.front_x_m + 20.0 + 4.6
    car = Neighbour("c", 20.0, 15.0, front, False, front - 2.3, W, 0.0, 4.6, 1.8, True,
                    lateral_speed_mps=lateral_speed)
    sur = Surroundings(None, None, None, None, (car,))
    verdict = monitor.check(ref, 0.0, ego, sur, {}, W, MonitorConfig(), end_s=0.9)
    assert verdict.decision is decision
    if decision is not monitor.Decision.CONTINUE:
        assert verdict.conflict.role is monitor.Role.CUT_IN_AHEAD
        assert verdict.conflict.time_s >= 0.8  # predicted, not yet over the line


def test_a_cancel_keeping_its_margin_is_preferred_to_an_emergency_brake():
    def option(name, mode, margin, feasible=True):
        return ChangeOption(name, mode, CHANGE, None, margin, feasible)

    # the same conflict (the leader) bounds every option: keep returning, do not stop
    options = [option("cancel", Mode.CANCEL, 13.69), option("abort", Mode.ABORT, -1.5),
               option("emergency brake", Mode.EMERGENCY, 13.71)]
    assert choose_option(options).name == "cancel"
    options[2] = option("emergency brake", Mode.EMERGENCY, 20.0)
    assert choose_option(options).name == "cancel"  # a return keeping its margin: no stop
    options = [option("cancel", Mode.CANCEL, -3.0), option("abort", Mode.ABORT, -1.5),
               option("emergency brake", Mode.EMERGENCY, -0.8)]
    # every margin ahead lost: the stop's is clearly the best
    assert choose_option(options).name == "emergency brake"
    # an excluded abort is not taken even with the largest margin
    options = [option("abort", Mode.ABORT, 30.0, feasible=False),
               option("emergency brake", Mode.EMERGENCY, -3.0)]
    assert choose_option(options).name == "emergency brake"


@st.composite
def _target_lanes(draw):
    """A target lane of 0-8 vehicles around the ego (speeds, vType decel known or not, a yaw)
    and the ego's speed and the fit model's settings: the gap choice's representative inputs."""
    count = draw(st.integers(0, 8))
    cars = []
    for i in range(count):
        front = draw(st.floats(-250.0, 250.0))
        speed = draw(st.floats(0.0, 50.0))
        decel = draw(st.sampled_from([4.5, 3.0, 7.5, math.nan]))
        yaw = draw(st.floats(-0.1, 0.1))
        car = _lane1(f"c{i}", EGO.x_m + front, speed)
        cars.append(dataclasses.replace(car, decel_mps2=decel, yaw_rad=yaw))
    ego = dataclasses.replace(EGO, speed_mps=draw(st.floats(0.0, 40.0)))
    model = gaps.FitModel(change_s=draw(st.sampled_from([3.0, 4.0, 6.5])),
                          entry_accel_mps2=draw(st.floats(0.0, 3.0)),
                          lead_time_gap_s=draw(st.sampled_from([0.0, 1.0])))
    return Surroundings(None, None, None, None, tuple(cars)), ego, model


@given(_target_lanes())
@settings(max_examples=50, deadline=None)
def test_the_vectorised_gap_options_are_the_gap_by_gap_ones(case):
    sur, ego, model = case
    candidates = gaps.enumerate_gaps(sur, W)
    fast = gaps.options_for(candidates, ego, model)
    slow = [gaps.option_for(g, ego, model) for g in candidates]
    assert [o.gap.name for o in fast] == [o.gap.name for o in slow]
    for a, b in zip(fast, slow, strict=True):
        assert a.rejection is b.rejection, (a, b)
        for name in ("align_s", "imposed_decel_mps2", "speed_change_mps", "cost"):
            x, y = getattr(a, name), getattr(b, name)
            assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-9,
                                                                        abs=1e-9), name
        if a.gap.follower is not None:
            assert a.follower_need_m == pytest.approx(
                gaps.follower_distance_m(a.gap.follower, ego.speed_mps, model), rel=1e-12)
        if a.gap.leader is not None:
            assert a.leader_need_m == pytest.approx(
                gaps.leader_distance_m(a.gap.leader, ego.speed_mps, model), rel=1e-12)
    # and so the choice: the same gap, with the same note
    def by_gap(previous):
        options = slow
        valid = [o for o in options if o.rejection is None]
        if not valid:
            return None
        best = min(valid, key=lambda o: o.cost)
        kept = next((o for o in valid if o.gap.name == previous), None)
        return (kept if kept is not None and kept.cost <= best.cost + gaps.SWITCH_MARGIN_S
                else best).gap.name
    for previous in (None, *(o.gap.name for o in slow[:2])):
        chosen = gaps.choose(sur, ego, W, previous, model).chosen
        assert (chosen.gap.name if chosen is not None else None) == by_gap(previous)


def test_a_fast_follower_and_a_leader_not_closed_on():
    ego_speed = 8.3
    fast = _lane1("f", EGO.rear_x_m - 100.0, ego_speed + tactical.FAST_FOLLOWER_CLOSING_MPS)
    slow = _lane1("s", EGO.rear_x_m - 100.0, ego_speed + 2.0)
    ahead = _lane1("a", EGO.front_x_m + 20.0, 40.0)  # ahead: never the follower
    assert tactical.follower_closing_fast(Surroundings(None, None, None, None, (fast, ahead)),
                                          ego_speed, W)
    assert not tactical.follower_closing_fast(
        Surroundings(None, None, None, None, (slow, ahead)), ego_speed, W)
    # the nearest vehicle behind decides: a slow one between the ego and a fast one
    nearer = _lane1("n", EGO.rear_x_m - 30.0, ego_speed)
    assert not tactical.follower_closing_fast(
        Surroundings(None, None, None, None, (fast, nearer)), ego_speed, W)
    assert not tactical.follower_closing_fast(Surroundings(None, None, None, None), 8.3, W)
    assert tactical.closing_on(20.0, _leader(30.0))  # the paper's case 1: evade first
    assert not tactical.closing_on(8.333, _leader(14.0))  # behind it at its speed
