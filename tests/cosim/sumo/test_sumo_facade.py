"""The SUMO facade against a real SUMO (libsumo), no mocks (``road``: tests/conftest.py)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from sumo_lc.config.traffic import TrafficConfig
from sumo_lc.cosim.sumo import facade as sumo_facade
from sumo_lc.cosim.sumo.facade import (
    SumoOptions,
    SumoSession,
    navigation_angle_deg,
    yaw_from_navigation,
)
from sumo_lc.cosim.sumo.network import (
    DEFAULT_NETWORK,
    NETWORKS_DIR,
    RoadGeometry,
    ego_frame_at,
    load_road,
)
from sumo_lc.cosim.sumo.routes import EGO_ID, LEADER_ID, VehicleStart, routes_xml, write_routes
from sumo_lc.cosim.sumo.ssm import parse_ssm
from sumo_lc.errors import ParameterError, SumoStartError
from sumo_lc.geometry.boxes import boxes_overlap

DT = 0.02
LENGTH, WIDTH, LA = 4.5, 1.8, 1.2
# The paper's case 1: ego 20 m/s, leader 8.33 m/s, 30 m bumper gap.
EGO = VehicleStart(front_pos_m=100.0, speed_mps=20.0, length_m=LENGTH, width_m=WIDTH)
LEADER = VehicleStart(front_pos_m=134.5, speed_mps=8.33, length_m=LENGTH, width_m=WIDTH)
STARTS = {LEADER_ID: LEADER, EGO_ID: EGO}
POSE_TOL_M = 1e-9  # measured: 0 on positions, ~1e-13 after the CoM <-> bumper conversions
YAW_TOL_RAD = 1e-9


def _routes(tmp_path: Path, road: RoadGeometry, traffic: TrafficConfig | None = None,
            leader: VehicleStart = LEADER, ego: VehicleStart = EGO,
            depart_s: float = 0.0) -> Path:
    return write_routes(tmp_path / "test.rou.xml", traffic or TrafficConfig(), road, leader,
                        ego, depart_s)


def _options(tmp_path: Path, road: RoadGeometry, **kw: object) -> SumoOptions:
    return SumoOptions(network=DEFAULT_NETWORK, routes=_routes(tmp_path, road), **kw)


def test_angle_conversion_round_trip() -> None:
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert yaw_from_navigation(navigation_angle_deg(yaw)) == pytest.approx(yaw, abs=1e-12)
    assert navigation_angle_deg(0.0) == 90.0  # east
    assert navigation_angle_deg(math.pi / 2) == 0.0  # north


def test_start_close_twice_and_exact_unsafe_insertion(tmp_path: Path, road: RoadGeometry) -> None:
    for _ in range(2):
        with SumoSession.start(_options(tmp_path, road)) as sim:
            with pytest.raises(SumoStartError, match="already open"):
                SumoSession.start(_options(tmp_path, road))
            sim.verify_insertion(STARTS)  # raises unless exact
            assert sim.time_s == pytest.approx(0.0)  # the state at departure, as fcd.xml stamps it
            lead = sim.leader(EGO_ID)
            assert lead is not None and lead.veh_id == LEADER_ID
            assert lead.gap_m == pytest.approx(30.0, abs=1e-9)
            back = sim.follower(LEADER_ID)
            assert back is not None and back.veh_id == EGO_ID
            assert back.gap_m == pytest.approx(30.0, abs=1e-9)
            assert sim.follower(EGO_ID) is None and sim.leader(LEADER_ID) is None
        with pytest.raises(SumoStartError, match="closed"):
            sim.step()


def test_unsafe_close_insertion_is_not_delayed(tmp_path: Path, road: RoadGeometry) -> None:
    ego = VehicleStart(front_pos_m=128.0, speed_mps=20.0, length_m=LENGTH, width_m=WIDTH)
    opts = SumoOptions(network=DEFAULT_NETWORK, routes=_routes(tmp_path, road, ego=ego))
    with SumoSession.start(opts) as sim:
        sim.verify_insertion({LEADER_ID: LEADER, EGO_ID: ego})


def test_missing_vehicle_is_named(tmp_path: Path, road: RoadGeometry) -> None:
    opts = SumoOptions(network=DEFAULT_NETWORK, routes=_routes(tmp_path, road, depart_s=1.0))
    with SumoSession.start(opts) as sim, pytest.raises(SumoStartError, match="'leader'"):
        sim.verify_insertion(STARTS, depart_s=0.0)


def test_leader_holds_constant_speed(tmp_path: Path, road: RoadGeometry) -> None:
    with SumoSession.start(_options(tmp_path, road)) as sim:
        sim.verify_insertion(STARTS)
        sim.hold_constant_speed(LEADER_ID, LEADER.speed_mps)
        for k in range(1, 201):
            sim.step()
            pose = sim.get_pose(LEADER_ID)
            assert pose.speed_mps == pytest.approx(LEADER.speed_mps, abs=1e-9)
            assert pose.lane_pos_m == pytest.approx(LEADER.front_pos_m + k * DT * 8.33, abs=1e-6)
            assert pose.lane_index == 0 and pose.lateral_offset_m == 0.0


def _lateral(t: float, duration_s: float, width_m: float) -> tuple[float, float]:
    """Quintic lateral move 0 -> width_m over duration_s: offset [m] and lateral speed [m/s]."""
    s = min(t / duration_s, 1.0)
    y = width_m * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vy = width_m * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s if s < 1 else 0.0
    return y, vy


@pytest.mark.parametrize("lateral_resolution", [0.25, None])
@pytest.mark.parametrize("motion", ["straight", "lane_change", "mid_lane"])
def test_set_pose_get_pose_round_trip(tmp_path: Path, road: RoadGeometry, motion: str,
                                      lateral_resolution: float | None) -> None:
    opts = _options(tmp_path, road, lateral_resolution_m=lateral_resolution)
    frame = ego_frame_at(road, EGO.front_pos_m - LA)  # origin at the ego's CoM
    width = {"straight": 0.0, "lane_change": road.lane_centre_spacing_m, "mid_lane": 1.1}[motion]
    with SumoSession.start(opts) as sim:
        sim.verify_insertion(STARTS)
        sim.take_over(EGO_ID, cg_to_front_m=LA)
        sim.hold_constant_speed(LEADER_ID, LEADER.speed_mps)
        x, errors, lanes = 0.0, [], set()
        for k in range(1, 251):
            t = k * DT
            v = 20.0 - 1.5 * min(t, 3.0)  # braking, then constant
            x += v * DT
            y, vy = _lateral(t, 4.0, width)
            yaw = math.atan2(vy, v)
            (xn, yn), = frame.to_network([x], [y])
            yaw_n = float(frame.yaw_to_network(yaw))
            sim.set_pose(EGO_ID, xn, yn, yaw_n, v)
            sim.step()
            p = sim.get_pose(EGO_ID)
            errors.append((abs(p.x_m - xn), abs(p.y_m - yn), abs(p.yaw_rad - yaw_n),
                           abs(p.speed_mps - v)))
            lanes.add(p.lane_index)
        err = np.max(errors, axis=0)
        assert err[0] < POSE_TOL_M and err[1] < POSE_TOL_M
        assert err[2] < YAW_TOL_RAD and err[3] < 1e-9
        assert lanes == ({0, 1} if motion == "lane_change" else {0})
        final = sim.get_pose(EGO_ID)
        assert final.lateral_offset_m == pytest.approx(0.0 if motion == "lane_change" else width,
                                                       abs=1e-9)
        assert final.accel_mps2 == pytest.approx(0.0, abs=1e-9)
        states = {s.veh_id: s for s in sim.vehicle_states()}
        assert set(states) == {EGO_ID, LEADER_ID}
        ego = states[EGO_ID]
        front = np.array((final.x_m, final.y_m)) + LA * np.array(
            (math.cos(final.yaw_rad), math.sin(final.yaw_rad)))
        assert np.allclose((ego.front_x_m, ego.front_y_m), front, atol=1e-9)
        assert ego.length_m == LENGTH and ego.width_m == WIDTH
        near = sim.vehicles_near(final.x_m, final.y_m, 5.0)
        assert [s.veh_id for s in near] == [EGO_ID]


def test_neighbours_in_the_target_lane(tmp_path: Path, road: RoadGeometry) -> None:
    with SumoSession.start(_options(tmp_path, road)) as sim:
        sim.verify_insertion(STARTS)
        sim.take_over(EGO_ID, cg_to_front_m=LA)
        sim.hold_constant_speed(LEADER_ID, LEADER.speed_mps)
        lead = sim.get_pose(LEADER_ID)  # footprint centre
        target_y = road.target_lane.shape_m[0, 1]
        # ego front 10 m behind the leader's rear, in the target lane
        ego_front_x = lead.x_m - LENGTH / 2 + 8.33 * DT - 10.0
        sim.set_pose(EGO_ID, ego_front_x - LA, target_y, 0.0, 8.33)
        sim.step()
        assert sim.get_pose(EGO_ID).lane_index == 1
        (right_leader,) = sim.neighbours(EGO_ID, "right", ahead=True)
        assert right_leader.veh_id == LEADER_ID
        assert right_leader.gap_m == pytest.approx(10.0, abs=1e-6)
        (left_follower,) = sim.neighbours(LEADER_ID, "left", ahead=False)
        assert left_follower.veh_id == EGO_ID
        assert left_follower.gap_m == pytest.approx(10.0, abs=1e-6)
        assert sim.neighbours(LEADER_ID, "left", ahead=True) == ()
        assert sim.leader(EGO_ID) is None


def test_forced_rear_end_collision_and_ssm(tmp_path: Path, road: RoadGeometry) -> None:
    ssm, coll = tmp_path / "ssm.xml", tmp_path / "collisions.xml"
    opts = _options(tmp_path, road, ssm_output=ssm, collision_output=coll,
                    fcd_output=tmp_path / "fcd.xml")
    with SumoSession.start(opts) as sim:
        sim.verify_insertion(STARTS)
        sim.take_over(EGO_ID, cg_to_front_m=LA)
        sim.hold_constant_speed(LEADER_ID, LEADER.speed_mps)
        x = sim.get_pose(EGO_ID).x_m
        y = road.ego_lane.shape_m[0, 1]
        found = ()
        for _ in range(200):
            x += 20.0 * DT
            sim.set_pose(EGO_ID, x, y, 0.0, 20.0)
            sim.step()
            found = sim.collisions()
            if found:
                break
        assert found, "no collision reported"
        (c,) = found
        assert (c.collider, c.victim, c.type) == (EGO_ID, LEADER_ID, "collision")
        assert c.collider_speed_mps == pytest.approx(20.0)
        states = {s.veh_id: s for s in sim.vehicle_states()}
        assert bool(boxes_overlap(states[EGO_ID].box, states[LEADER_ID].box))
        # 30 m closed at 11.67 m/s: contact after ~2.57 s
        assert sim.time_s == pytest.approx(30.0 / (20.0 - 8.33), abs=2 * DT)
    result = parse_ssm(ssm)
    (conflict,) = result.conflicts
    assert (conflict.ego, conflict.foe) == (EGO_ID, LEADER_ID)
    assert result.min_ttc_s < 0.1 and result.max_drac_mps2 > 3.0
    assert math.isinf(result.min_pet_s)
    assert coll.read_text().count("<collision ") >= 1
    assert (tmp_path / "fcd.xml").stat().st_size > 0


def test_background_traffic_is_deterministic(tmp_path: Path, road: RoadGeometry) -> None:
    traffic = TrafficConfig(flow_lane0_vph=1500.0, flow_lane1_vph=1800.0)
    routes = _routes(tmp_path, road, traffic=traffic)

    def run(seed: int) -> tuple:
        opts = SumoOptions(network=DEFAULT_NETWORK, routes=routes, step_length_s=0.1,
                           seed=seed)
        with SumoSession.start(opts) as sim:
            sim.verify_insertion(STARTS, tol_m=1e-6)
            for _ in range(300):
                sim.step()
            return sim.vehicle_states()

    first, second = run(7), run(7)
    assert first == second
    assert run(8) != first
    lanes = {s.lane_index for s in first if s.veh_id.startswith(("bg_", "pre_"))}
    assert lanes == {0, 1}


def test_route_file_is_deterministic_and_validated(road: RoadGeometry) -> None:
    traffic = TrafficConfig(flow_lane0_vph=600, flow_lane1_vph=900.0, speed_basis="mps",
                            speed_mean=30.0, speed_std=3.0, speed_min=20.0, speed_max=36.0)
    assert isinstance(traffic.flow_lane0_vph, float)  # TOML int accepted as float
    text = routes_xml(traffic, road, LEADER, EGO)
    assert text == routes_xml(traffic, road, LEADER, EGO)
    root = ET.fromstring(text)
    vehicles = {v.get("id"): v for v in root.iter("vehicle")}
    assert vehicles[EGO_ID].get("insertionChecks") == "none"
    assert float(vehicles[LEADER_ID].get("departSpeed")) == 8.33
    flows = {f.get("departLane"): f for f in root.iter("flow")}
    assert flows["1"].get("period") == f"exp({900 / 3600!r})"
    background = next(t for t in root.iter("vType") if t.get("id") == "background")
    limit = road.speed_limit_mps
    assert background.get("speedFactor") == (
        f"normc({30 / limit!r},{3 / limit!r},{20 / limit!r},{36 / limit!r})")
    assert "<flow" not in routes_xml(TrafficConfig(), road, LEADER, EGO)  # the paper's setting
    with pytest.raises(ParameterError, match="speed_mean"):
        TrafficConfig(speed_mean=3.0, speed_max=2.0)
    with pytest.raises(ParameterError, match="flow_lane1_vph"):
        TrafficConfig(flow_lane1_vph=-1.0)
    with pytest.raises(ParameterError, match="arrivals"):
        TrafficConfig(arrivals="bursty")


def test_bad_inputs_raise_sumo_start_error(tmp_path: Path, road: RoadGeometry) -> None:
    routes = _routes(tmp_path, road)
    missing = tmp_path / "nope.net.xml"
    with pytest.raises(SumoStartError, match=r"nope\.net\.xml"):
        SumoSession.start(SumoOptions(network=missing, routes=routes))
    broken = tmp_path / "broken.net.xml"
    broken.write_text("<net><broken")  # libsumo itself would segfault on this
    with pytest.raises(SumoStartError, match=r"broken\.net\.xml"):
        SumoSession.start(SumoOptions(network=broken, routes=routes))
    with pytest.raises(SumoStartError, match=r"nope\.rou\.xml"):
        SumoSession.start(SumoOptions(network=DEFAULT_NETWORK, routes=tmp_path / "nope.rou.xml"))
    bad_edge = tmp_path / "bad_edge.rou.xml"
    bad_edge.write_text(routes.read_text().replace('edges="road"', 'edges="nowhere"'))
    with pytest.raises(SumoStartError, match="nowhere"):
        SumoSession.start(SumoOptions(network=DEFAULT_NETWORK, routes=bad_edge))
    with pytest.raises(SumoStartError, match="commandline options"):
        SumoSession.start(SumoOptions(network=DEFAULT_NETWORK, routes=routes,
                                      extra_args=("--bogus-option", "1")))
    with SumoSession.start(SumoOptions(network=DEFAULT_NETWORK, routes=routes)) as sim:
        sim.step()
        with pytest.raises(SumoStartError, match="nobody"):
            sim.get_pose("nobody")
        with pytest.raises(SumoStartError, match="take_over"):
            sim.set_pose(EGO_ID, 0.0, 0.0, 0.0, 1.0)
        sim.draw_polygon("p", [(0.0, 0.0), (1.0, 1.0)])  # no GUI: no-op


def test_gui_without_display_fails_cleanly(tmp_path: Path, road: RoadGeometry,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SumoStartError, match="display"):
        SumoSession.start(_options(tmp_path, road, gui=True))


def test_traci_path_used_for_the_gui(tmp_path: Path, road: RoadGeometry,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """The gui path drives a separate SUMO process through traci; run it with the plain
    ``sumo`` binary (no display here) to check the same facade works over traci."""
    real_binary = sumo_facade._sumo_binary
    monkeypatch.setattr(sumo_facade, "_sumo_binary", lambda name: real_binary("sumo"))
    monkeypatch.setenv("DISPLAY", ":fake")
    with SumoSession.start(_options(tmp_path, road, gui=True)) as sim:
        sim.verify_insertion(STARTS)
        sim.take_over(EGO_ID, cg_to_front_m=LA)
        sim.hold_constant_speed(LEADER_ID, LEADER.speed_mps)
        x, y = sim.get_pose(EGO_ID).x_m, road.ego_lane.shape_m[0, 1]
        for _ in range(20):
            x += 20.0 * DT
            sim.set_pose(EGO_ID, x, y + 0.5, 0.05, 20.0)
            sim.step()
        pose = sim.get_pose(EGO_ID)
        assert (pose.x_m, pose.y_m, pose.yaw_rad) == pytest.approx((x, y + 0.5, 0.05), abs=1e-9)
        assert {s.veh_id for s in sim.vehicle_states()} == {EGO_ID, LEADER_ID}
        sim.draw_polygon("plan", [(x, y), (x + 10.0, y + 1.0)])
        sim.draw_polygon("plan", [(x, y), (x + 20.0, y + 2.0)])  # redraw: same id
        assert sim.collisions() == ()
    with SumoSession.start(_options(tmp_path, road)) as sim:  # libsumo again afterwards
        sim.verify_insertion(STARTS)


def test_braking_limits_are_read_from_each_vehicles_vtype(tmp_path: Path,
                                                         road: RoadGeometry) -> None:
    traffic = TrafficConfig(flow_lane1_vph=1800.0, decel_mps2=3.7)
    options = SumoOptions(network=DEFAULT_NETWORK, routes=_routes(tmp_path, road, traffic))
    with SumoSession.start(options) as sim:
        sim.verify_insertion(STARTS)
        for _ in range(50):
            sim.step()
        background = [v for v in sim.vehicle_ids() if v not in STARTS]
        assert background
        limits = sim.braking_limits(background[0])
        assert limits.decel_mps2 == pytest.approx(3.7)
        assert limits.emergency_decel_mps2 == pytest.approx(9.0)  # SUMO's passenger default


def test_on_a_road_of_several_edges_vehicles_depart_on_the_edge_their_position_is_on() -> None:
    road = load_road(NETWORKS_DIR / "curve.net.xml")
    first = road.edge_lengths_m[0]
    ego = VehicleStart(front_pos_m=first + 50.0, speed_mps=20.0, length_m=LENGTH,
                       width_m=WIDTH)
    root = ET.fromstring(routes_xml(TrafficConfig(), road, LEADER, ego))
    assert next(root.iter("route")).get("edges") == "approach left_bend right_bend exit"
    vehicles = {v.get("id"): v for v in root.iter("vehicle")}
    assert vehicles[EGO_ID].get("departEdge") == "1"
    assert float(vehicles[EGO_ID].get("departPos")) == pytest.approx(50.0)
    assert vehicles[LEADER_ID].get("departEdge") is None  # on the first edge: as before
