"""The scripted cut-in (``[cut_in]``, :mod:`sumo_lc.cosim.cut_in`): its motion, its route, the
facade moving it in real SUMO, and the ``cut_in`` scenario's closed loop (slow)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.scenario import load_scenario
from sumo_lc.config.sections import CutInConfig
from sumo_lc.config.traffic import TrafficConfig
from sumo_lc.cosim.cut_in import CutInMotion, cut_in_start, lateral_fraction
from sumo_lc.cosim.sumo.facade import SumoOptions, SumoSession
from sumo_lc.cosim.sumo.network import DEFAULT_NETWORK, RoadGeometry, ego_frame_at
from sumo_lc.cosim.sumo.routes import (
    CUT_IN_ID,
    EGO_ID,
    LEADER_ID,
    VehicleStart,
    routes_xml,
    write_routes,
)

W = 3.5
DT = 0.02


@settings(max_examples=200, deadline=None)
@given(u=st.floats(-1.0, 2.0), v=st.floats(-1.0, 2.0))
def test_lateral_fraction_is_a_smooth_monotone_step(u: float, v: float) -> None:
    s_u, slope_u = lateral_fraction(u)
    s_v, _ = lateral_fraction(v)
    assert 0.0 <= s_u <= 1.0 and slope_u >= 0.0
    if u <= v:
        assert s_u <= s_v + 1e-12
    assert lateral_fraction(1.0 - u)[0] == pytest.approx(1.0 - s_u, abs=1e-12)  # symmetric


def test_lateral_fraction_ends_at_rest() -> None:
    assert lateral_fraction(0.0) == (0.0, 0.0)
    assert lateral_fraction(1.0) == (1.0, 0.0)
    assert lateral_fraction(0.5) == (0.5, 1.875)  # the peak slope, 15/8


@settings(max_examples=50, deadline=None)
@given(time_s=st.floats(0.0, 20.0), duration_s=st.floats(1.0, 20.0),
       speed_mps=st.floats(0.5, 40.0))
def test_the_motion_holds_its_speed_and_moves_one_lane_over_its_duration(
        time_s: float, duration_s: float, speed_mps: float) -> None:
    config = CutInConfig(time=time_s, speed=speed_mps, duration=duration_s)
    motion = CutInMotion(config, W, start_front_x_m=250.0, start_time_s=0.02)
    times = np.linspace(0.02, time_s + duration_s + 2.0, 400)
    poses = np.array([motion.front_pose_at(t) for t in times])
    np.testing.assert_allclose(poses[:, 0], 250.0 + speed_mps * (times - 0.02), atol=1e-9)
    before, after = times <= time_s, times >= time_s + duration_s
    assert np.all(poses[before, 1] == 0.0) and np.all(poses[before, 2] == 0.0)
    np.testing.assert_allclose(poses[after, 1], W, atol=1e-12)
    np.testing.assert_allclose(poses[after, 2], 0.0, atol=1e-12)
    peak = math.atan2(15.0 * W / (8.0 * duration_s), speed_mps)
    assert np.all(poses[:, 2] <= peak + 1e-12)
    assert not motion.moving(time_s - 0.01) and motion.moving(time_s)


def test_the_route_file_inserts_the_cut_in_car_ahead_of_the_leader(road: RoadGeometry) -> None:
    scenario = load_scenario("cut_in")
    start = cut_in_start(scenario)
    assert start is not None
    from_run = _leader_and_ego(scenario)
    text = routes_xml(TrafficConfig(), road, *from_run, cut_in=start)
    assert text == routes_xml(TrafficConfig(), road, *from_run, cut_in=start)
    line = next(ln for ln in text.splitlines() if f'id="{CUT_IN_ID}"' in ln)
    assert 'departLane="0"' in line and 'departPos="244.6"' in line
    assert 'departSpeed="12.0"' in line and 'insertionChecks="none"' in line
    assert CUT_IN_ID not in routes_xml(TrafficConfig(), road, *from_run)


def test_the_facade_moves_the_cut_in_car_into_the_target_lane(tmp_path: Path,
                                                             road: RoadGeometry) -> None:
    """Real SUMO: SUMO holds the car's speed until ``time``, then move_front_to places it on
    the scripted move, exactly (lane position, lateral offset, speed) and into lane 1. SUMO
    drives leader and ego."""
    scenario = load_scenario("cut_in")
    leader, ego = _leader_and_ego(scenario)
    start = cut_in_start(scenario)
    routes = write_routes(tmp_path / "r.rou.xml", TrafficConfig(), road, leader, ego,
                          cut_in=start)
    frame = ego_frame_at(road, 0.0)
    with SumoSession.start(SumoOptions(network=DEFAULT_NETWORK, routes=routes)) as sim:
        sim.verify_insertion({LEADER_ID: leader, EGO_ID: ego, CUT_IN_ID: start})
        sim.hold_constant_speed(CUT_IN_ID, start.speed_mps)
        motion = CutInMotion(scenario.cut_in, W, start.front_pos_m, sim.time_s)
        end_s = scenario.cut_in.time + scenario.cut_in.duration + 0.5
        while sim.time_s < end_s:
            nxt = sim.time_s + DT
            if motion.moving(nxt):
                x, y, yaw = frame.pose_to_network(*motion.front_pose_at(nxt))
                sim.move_front_to(CUT_IN_ID, x, y, yaw, start.speed_mps)
            sim.step()
            pose = sim.get_pose(CUT_IN_ID)
            want_x, want_y, _ = motion.front_pose_at(sim.time_s)
            assert pose.lane_pos_m == pytest.approx(want_x, abs=1e-6)
            offset = want_y - W * pose.lane_index
            assert pose.lateral_offset_m == pytest.approx(offset, abs=1e-6)
            assert pose.speed_mps == pytest.approx(start.speed_mps, abs=1e-9)
        assert pose.lane_index == 1 and pose.lateral_offset_m == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_the_cut_in_enters_the_target_lane_ahead_and_the_closed_loop_avoids_it(run_case):
    result = run_case("cut_in", "simulation.fcd=false")
    f, k = result.timeseries, result.kpis
    assert k.outcome == "completed" and k.collision_partner == ""
    cut = load_scenario("cut_in").cut_in
    # perception counts it in the target lane once its footprint is over the lane line
    motion = CutInMotion(cut, W, 0.0, 0.0)
    times = np.arange(cut.time, cut.time + cut.duration, DT / 4)
    left_edge_y = [y - 0.5 * cut.length * math.sin(yaw)
                   + 0.5 * (cut.length * abs(math.sin(yaw)) + cut.width * abs(math.cos(yaw)))
                   for _, y, yaw in (motion.front_pose_at(t) for t in times)]
    crossing_s = float(times[np.argmax(np.array(left_edge_y) > 0.5 * W)])
    seen = f.loc[f["target_leader_id"] == CUT_IN_ID]
    assert not seen.empty
    first = seen.iloc[0]
    assert crossing_s - DT <= first["time"] <= crossing_s + 2 * DT
    assert first["phase"] == "lane_change" and first["target_leader_gap"] > 0.0
    assert f.loc[f["time"] < cut.time, "target_leader_id"].fillna("").eq("").all()
    # the closed loop reacted: the ego slowed down behind it, by re-planning the speed
    assert k.monitor_speed_replans + k.monitor_cancels + k.monitor_emergency_brakes >= 1
    assert f["note"].astype(str).str.startswith("speed re-planned").any()
    assert seen["target_leader_gap"].min() > 5.0


def _leader_and_ego(scenario) -> tuple[VehicleStart, VehicleStart]:
    """Leader and ego where :func:`sumo_lc.cosim.run.run_scenario` inserts them."""
    sim, ego, leader = scenario.simulation, scenario.ego, scenario.leader
    return (VehicleStart(sim.ego_start + leader.gap + leader.length, leader.speed,
                         leader.length, leader.width),
            VehicleStart(sim.ego_start, ego.speed, ego.length, ego.width))
