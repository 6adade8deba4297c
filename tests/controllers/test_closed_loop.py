"""The closed loop of the Bezier controllers: re-timing on the planned path, the end of a
change, the outcomes from the motion, and the loop in real SUMO."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers.bezier import BezierVariable
from sumo_lc.controllers.closed_loop import ChangeSupervisor, with_origin_leader
from sumo_lc.controllers.interface import (
    EgoBody,
    Neighbour,
    Observation,
    Phase,
    RunSetup,
    Surroundings,
)
from sumo_lc.controllers.lane_change import following_decel_mps2, lateral_move_end_s
from sumo_lc.controllers.monitor import AccelerationEstimator
from sumo_lc.controllers.references import retimed, stop_on_path
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.kpi.phases import EMERGENCY_DECEL_MPS2, unfinished_outcome
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.lateral_return import lateral_return
from sumo_lc.planning.quintic import quintic_lane_change
from sumo_lc.planning.replan import StartState

W = 3.5
CHANGE = quintic_lane_change(20.0, 4.0, lateral_m=W, dt_s=0.02, tail_s=6.0)


@given(start=st.floats(0.0, 5.0), cap=st.floats(0.0, 25.0), decel=st.floats(0.5, 9.0))
@example(start=1.5999999999999996, cap=0.0, decel=5.0)  # round-off below a sample time
@settings(max_examples=60, deadline=None)
def test_retiming_keeps_the_path_and_is_continuous_at_the_switch(start, cap, decel):
    new = retimed(CHANGE, start, cap, decel)
    head = CHANGE.at(start)
    for name in ("x_m", "y_m", "heading_rad", "curvature_1pm", "speed_mps"):
        assert getattr(new, name)[0] == pytest.approx(getattr(head, name)[0], abs=1e-9), name
    # every new point lies on the old path (monotone in x; 1 mm: the chords' sag)
    on = new.x_m <= CHANGE.x_m[-1]
    np.testing.assert_allclose(new.y_m[on], np.interp(new.x_m[on], CHANGE.x_m, CHANGE.y_m),
                               atol=1e-3)
    # the speed never rises, reaches the cap (or keeps a lower speed) and brakes at decel
    assert np.all(np.diff(new.speed_mps) <= 1e-12)
    assert new.speed_mps[-1] == pytest.approx(min(cap, head.speed_mps[0]), abs=1e-9) or (
        new.time_s[-1] - start < (head.speed_mps[0] - cap) / decel)
    assert np.all(-np.diff(new.speed_mps) / np.diff(new.time_s) <= decel + 1e-9)


def test_a_stop_on_the_path_ends_at_rest_where_braking_says():
    new = retimed(CHANGE, 1.0, 0.0, 5.0)
    v0 = float(CHANGE.at(1.0).speed_mps[0])
    assert new.speed_mps[-1] == 0.0
    travelled = np.sum(np.hypot(np.diff(new.x_m), np.diff(new.y_m)))
    assert travelled == pytest.approx(v0**2 / (2 * 5.0), rel=1e-3)


def test_the_change_ends_when_the_reference_settles_on_its_target():
    assert lateral_move_end_s(CHANGE, W) == pytest.approx(4.0, abs=0.021)
    assert lateral_move_end_s(CHANGE, 0.0) == pytest.approx(float(CHANGE.time_s[-1]))


def _motion(y, speed=None, ax=None):
    t = np.arange(len(y)) * 0.02
    n = len(y)
    return (t, np.asarray(y, float), np.zeros(n), np.full(n, 20.0) if speed is None else speed,
            np.zeros(n) if ax is None else ax)


def test_outcomes_of_an_unfinished_change_come_from_the_motion():
    t = np.arange(0, 10, 0.02)
    back = np.where(t < 3, 1.2 * np.sin(np.pi * t / 3), 0.0)  # out to 1.2 m and back
    over = np.where(t < 5, 2.4 * np.sin(np.pi * t / 5), 0.0)  # past W/2 and back
    assert unfinished_outcome(*_motion(back), W, 1.0) is Outcome.CANCELLED
    assert unfinished_outcome(*_motion(over), W, 1.0) is Outcome.ABORTED
    assert unfinished_outcome(*_motion(np.zeros_like(t)), W, 1.0) is None
    late = np.where(t < 9.5, 1.2 * np.sin(np.pi * t / 9.5), 0.0)  # back, not yet held 1 s
    assert unfinished_outcome(*_motion(late), W, 1.0) is None
    speed = np.maximum(20.0 - 6.0 * t, 0.0)
    hard = np.where(speed > 0, -6.0, 0.0)
    assert unfinished_outcome(*_motion(np.zeros_like(t), speed, hard), W, 1.0) is (
        Outcome.EMERGENCY_STOP)
    gentle = np.where(speed > 0, -(EMERGENCY_DECEL_MPS2 - 1.0), 0.0)
    assert unfinished_outcome(*_motion(np.zeros_like(t), speed, gentle), W, 1.0) is None


@pytest.mark.slow
def test_closed_loop_stops_where_the_one_shot_plan_collides(run_case):
    # leader_brakes: the leader brakes at 9 m/s^2 at once; the ego (20 m/s, 30 m behind)
    # can stop: 0.5 s response + 20^2 / 12 = 43 m against 30 m + the leader's 3.9 m to rest
    # would not be enough at 6 m/s^2, but the monitor brakes within 0.14 s
    hard = ("leader.brake_decel=9", "leader.brake_time=0.1")
    closed = run_case("leader_brakes", *hard, "planner.replan_period=0.2")
    assert closed.kpis.outcome == Outcome.EMERGENCY_STOP.value
    assert closed.kpis.monitor_emergency_brakes == 1
    assert closed.kpis.min_gap_m > 0.5
    phases = set(closed.timeseries["phase"])
    assert "emergency_brake" in phases


@pytest.mark.slow
def test_closed_loop_replans_a_paper_case_and_completes(run_case):
    result = run_case("case1_72kmh", "planner.replan_period=0.2", "simulation.duration=8")
    k = result.kpis
    assert k.outcome == Outcome.COMPLETED.value
    assert k.replans >= 1 and math.isfinite(k.replan_time_median_s)
    notes = set(result.timeseries["note"])
    assert any(n.startswith("re-planned") for n in notes)
    assert k.max_lateral_error_m < 0.05


@given(now=st.floats(0.0, 30.0), x=st.floats(-5.0, 95.0), speed=st.floats(0.0, 30.0),
       decel=st.floats(1.0, 9.0))
@settings(max_examples=60, deadline=None)
def test_an_emergency_stop_starts_where_the_ego_is_and_stays_on_the_path(now, x, speed, decel):
    stop = stop_on_path(CHANGE, now, x, speed, decel)
    on_path = float(np.clip(x, CHANGE.x_m[0], CHANGE.x_m[-1]))
    assert stop.time_s[0] == now and stop.speed_mps[0] == pytest.approx(speed, abs=1e-12)
    assert stop.x_m[0] == pytest.approx(on_path, abs=1e-9)
    assert stop.y_m[0] == pytest.approx(np.interp(on_path, CHANGE.x_m, CHANGE.y_m), abs=1e-9)
    np.testing.assert_allclose(stop.y_m, np.interp(stop.x_m, CHANGE.x_m, CHANGE.y_m), atol=1e-3)
    assert np.all(np.diff(stop.time_s) > 0.0)
    assert np.all(-np.diff(stop.speed_mps) / np.diff(stop.time_s) <= decel + 1e-9)
    stopped_by = now + speed / decel
    assert np.all(stop.speed_mps[stop.time_s >= stopped_by + 1e-9] == 0.0)


def test_an_emergency_stop_keeps_the_ego_on_its_path_on_late_noisy_sensors(run_case):
    # re-anchored on the ego every period: anchored once on the old reference, the ego (lagging
    # a stop at its own braking limit) ended 1.4 m off the path and drove off the road
    result = run_case("leader_brakes", "planner.replan_period=0.2", "simulation.seed=3",
                      "perception.latency_steps=3", "perception.position_noise=0.05",
                      "perception.speed_noise=0.1", "plant.tyre_stiffness_scale=0.85",
                      "simulation.duration=6", "simulation.fcd=false")
    assert result.kpis.outcome == Outcome.EMERGENCY_STOP.value
    assert result.kpis.max_lateral_error_m < 0.1


def test_the_closed_loop_runs_on_late_noisy_sensors(run_case):
    # late reports carry their own measurement time: the monitor's estimator, which refuses
    # a clock that goes back, sees them in order (now - k dt once fell a round-off behind)
    result = run_case("case3_gap25", "planner.replan_period=0.2", "perception.latency_steps=2",
                      "perception.position_noise=0.05", "perception.speed_noise=0.1",
                      "simulation.duration=8", "simulation.fcd=false")
    assert result.kpis.outcome == Outcome.COMPLETED.value
    assert result.kpis.replans >= 1


@given(y0=st.floats(0.0, 1.7), heading=st.floats(-0.05, 0.12), curvature=st.floats(-0.01, 0.01),
       speed=st.floats(8.0, 35.0), accel=st.floats(-1.5, 1.5))
@settings(max_examples=60, deadline=None)
def test_a_cancel_continues_the_reference_and_ends_on_the_origin_lane(y0, heading, curvature,
                                                                      speed, accel):
    config = PlannerConfig().resolved(36.0)
    start = StartState(0.0, y0, heading, curvature, speed, accel)
    try:
        back = lateral_return(start, 0.0, config)
    except InfeasiblePlanError:
        return  # a return this sharp is refused, never returned out of limits
    ref = back.sample(0.02, tail_s=1.0)
    first = StartState.on(ref, 0.0)
    assert first.x_m == pytest.approx(0.0, abs=1e-12)
    assert first.y_m == pytest.approx(y0, abs=1e-9)
    assert first.heading_rad == pytest.approx(heading, abs=1e-9)
    assert first.curvature_1pm == pytest.approx(curvature, abs=1e-9)
    assert first.speed_mps == pytest.approx(speed, abs=1e-9)
    assert first.accel_mps2 == pytest.approx(accel, abs=1e-9)
    assert ref.y_m[-1] == pytest.approx(0.0, abs=1e-9) and abs(ref.heading_rad[-1]) < 1e-9
    dense = back.sample(0.002)
    assert np.abs(dense.ay_mps2).max() <= config.lateral_accel_limit_mps2 + 1e-6


def test_following_braking_closed_form():
    leader = Neighbour("L", 30.0, 8.0, 100.0)
    assert following_decel_mps2(20.0, leader) == pytest.approx(12.0**2 / (2 * 28.0))
    assert following_decel_mps2(8.0, leader) == 0.0
    assert following_decel_mps2(20.0, Neighbour("L", 1.0, 8.0, 100.0)) == math.inf


def test_the_change_is_decided_before_the_trigger_gap_once_following_would_brake_hard(
        load_case):
    # trigger gap 15 m, but following from 30 m at 11.7 m/s closing needs 2.4 m/s^2: decide now
    scenario = load_case("case1_72kmh", "simulation.trigger_gap=15")
    controller = BezierVariable()
    controller.reset(RunSetup(scenario=scenario, step_s=0.02, start_time_s=0.0,
                              end_time_s=40.0, lane_width_m=W, speed_limit_mps=36.0))
    ego = EgoBody(100.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1)
    leader = Neighbour("leader", 30.0, 8.333, 134.7, True, 130.0, 0.0, 0.0, 4.6, 1.8)
    action = controller.step(Observation(0, 0.0, ego, Surroundings(leader, None, None, None)))
    assert action.phase is Phase.LANE_CHANGE
    far = Neighbour("leader", 80.0, 8.333, 184.7, True, 180.0, 0.0, 0.0, 4.6, 1.8)
    controller.reset(controller.setup)
    action = controller.step(Observation(0, 0.0, ego, Surroundings(far, None, None, None)))
    assert action.phase is Phase.KEEP_LANE  # 80 m: the IDM brakes at 1.8 m/s^2: not yet
    # 65 m: constant braking would need only 1.1 m/s^2, but the fallback, the IDM (desired gap
    # 2 + 1.5 v + v dv / (2 sqrt(a b)) = 87 m), brakes at 1.5 (87 / 65)^2 = 2.7: decide now
    nearer = Neighbour("leader", 65.0, 8.333, 169.7, True, 165.0, 0.0, 0.0, 4.6, 1.8)
    assert following_decel_mps2(20.0, nearer) < 2.0
    controller.reset(controller.setup)
    action = controller.step(Observation(0, 0.0, ego, Surroundings(nearer, None, None, None)))
    assert action.phase is Phase.LANE_CHANGE


@pytest.mark.slow
def test_the_closed_loop_waits_for_a_gap_and_takes_it_without_cancel_or_abort(run_case):
    # traffic_dense seed 3 (gap acceptance on): before, the change started into a gap the
    # monitor then cancelled twice; now the ego waits behind its leader for the gap its
    # choice predicts, starts once the monitor accepts it, accelerates from the start (it is
    # not closing on its leader) and enters without a cancel or an abort
    result = run_case("traffic_dense", "simulation.seed=3", "planner.replan_period=0.2",
                      "simulation.duration=14", "simulation.fcd=false")
    ts, k = result.timeseries, result.kpis
    assert k.outcome == Outcome.COMPLETED.value
    assert k.monitor_cancels == 0 and k.monitor_aborts == 0 and k.gaps_considered >= 2
    waiting = ts[(ts["phase"] == Phase.KEEP_LANE.value) & (ts["time"] < k.lane_change_start_s)]
    notes = waiting["note"]
    assert (notes.str.startswith("not started, the monitor would cancel it")
            | notes.str.startswith("chose gap") | notes.str.startswith("no gap fits")).all()
    change = ts[ts["phase"] == Phase.LANE_CHANGE.value]
    assert change["ref_speed"].iloc[-1] > change["ref_speed"].iloc[0] + 4.0
    assert k.max_decel_others_mps2 <= 3.0


@pytest.mark.slow
def test_a_change_the_follower_closes_on_is_cancelled_and_tried_again(run_case):
    # closing_follower_seeded seed 4, gap acceptance off: the change starts, the follower
    # closes in, the monitor cancels it before the crossing, the ego returns to its lane's
    # centre and plans again later
    result = run_case("closing_follower_seeded", "simulation.seed=4",
                      "simulation.gap_acceptance=false", "planner.replan_period=0.2",
                      "simulation.duration=20", "simulation.fcd=false")
    ts, k = result.timeseries, result.kpis
    assert k.monitor_cancels == 1
    cancel = ts[ts["phase"] == Phase.CANCEL.value]
    assert len(cancel) > 0
    after = ts[ts["time"] > cancel["time"].max()]
    assert abs(after["road_y"].iloc[0]) < 0.2  # back on the origin lane's centre
    # refused while followers pass (the monitor's veto, or no gap chosen that fits yet)
    assert (after["note"].str.startswith("not started")
            | after["note"].str.startswith("chose gap")).any()
    assert (after["phase"] == Phase.LANE_CHANGE.value).any()  # then a later attempt
    # which completes without receding: re-plans end no later than the plan they continue
    # (before that guard this change took 11 s)
    assert k.outcome == Outcome.COMPLETED.value and k.lane_change_duration_s < 6.0


class _Manoeuvre:
    """A re-plan of the supervisor's test: the quintic change, with a chosen joint time."""

    def __init__(self, collision_avoidance_time_s: float) -> None:
        self.collision_avoidance_time_s = collision_avoidance_time_s

    def sample(self, dt_s: float, tail_s: float = 0.0):
        return quintic_lane_change(20.0, 4.0, lateral_m=W, dt_s=dt_s, tail_s=tail_s)


def test_the_joint_never_moves_later_when_a_replan_is_adopted():
    # re-plans that each restart the collision avoidance would keep the ego before the joint
    # for ever (and hand it the leader to avoid again): the joint only ever moves earlier
    joints = iter([5.0, 0.0])
    nobody = Surroundings(None, None, None, None)

    def observe(step: int) -> Observation:
        t = 0.02 * step
        x, y, yaw, v = (float(getattr(CHANGE.at(t), c)[0])
                        for c in ("x_m", "y_m", "heading_rad", "speed_mps"))
        return Observation(step, t, EgoBody(x, y, yaw, v, 4.6, 1.8, 2.1), nobody)

    supervisor = ChangeSupervisor(
        CHANGE, _Manoeuvre(1.0), observe(0), lambda *_: _Manoeuvre(next(joints)),
        lane_width_m=W, step_s=0.02, replan_period_s=0.2, tail_s=6.0, config=MonitorConfig(),
        max_brake_mps2=6.0, collision_avoidance_end_s=1.0, leader_margin_m=5.0,
        estimator=AccelerationEstimator())
    supervisor.step(observe(10))  # a periodic re-plan whose joint would be at 0.2 + 5 s
    assert supervisor.stats().replans == 1
    assert supervisor.collision_avoidance_end_s == pytest.approx(1.0)
    supervisor.step(observe(20))  # one without collision avoidance: the joint is now
    assert supervisor.stats().replans == 2
    assert supervisor.collision_avoidance_end_s == pytest.approx(0.4)


def _car(veh_id: str, gap_m: float, y_m: float, ahead: bool = True) -> Neighbour:
    front = 100.0 + 2.5 + gap_m + 4.6 if ahead else 100.0 - 2.1 - gap_m
    return Neighbour(veh_id, gap_m, 8.3, front, False, front - 2.3, y_m, 0.0, 4.6, 1.8, ahead)


def test_a_return_to_the_origin_lane_sees_its_leader_from_beside_it():
    # the ego is beside its leader (perception leaves the leader slot empty): a cancel goes
    # back behind it, so the return's speed and checks must see it
    slow = _car("L", 12.0, 0.0)
    other = _car("T", 40.0, W)
    beside = Surroundings(None, other, None, None, (slow, other))
    seen = with_origin_leader(beside, W)
    assert seen.leader is slow and seen.target_leader is other
    assert with_origin_leader(seen, W) is seen  # a leader in the slot stays
    empty = Surroundings(None, other, None, None, (other,))
    assert with_origin_leader(empty, W) is empty


@pytest.mark.slow
def test_the_closed_loop_changes_lane_on_the_100_kmh_highway(run_case):
    # a 28-31 m/s lane at 1200 veh/h beside a leader at 80 km/h: the closed loop finds a gap
    # its follower keeps behind without emergency braking
    k = run_case("highway_100kmh", "planner.replan_period=0.2", "simulation.fcd=false").kpis
    assert k.outcome == Outcome.COMPLETED.value and k.collision_partner == ""
    assert k.emergency_brakings_all == 0
    assert k.max_decel_others_mps2 <= 3.0
