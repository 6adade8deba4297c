"""The ego's road on a bend without SUMO (:mod:`sumo_lc.cosim.ego_road`): a reference laid on
a circle and read back is the plan, the plant's steady cornering holds its circle, and lane
keeping with the MPC on a circle of radius R reads a_y = v^2 / R from the recorded motion."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import advance
from sumo_lc.controllers.interface import EgoBody
from sumo_lc.controllers.references import keep_lane_reference
from sumo_lc.cosim.ego_road import EgoRoad, extended, steady_cornering
from sumo_lc.cosim.perception import perceive
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.frenet import CartesianState, to_frenet
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.geometry.lanes import CircularLane
from sumo_lc.kpi.run import kinematics_from_positions
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams
from sumo_lc.vehicle.plant import VehiclePlant

R_M = 400.0


def _road(radius_m: float, s0_m: float = 100.0, side: int = 1) -> EgoRoad:
    """A road frame on a circle of signed radius ``radius_m`` (origin at its start), the
    plant's frame tangent at ``s0_m`` with x = s there; both mirrored for ``side`` = -1 (a
    change to the right)."""
    start = -math.pi / 2 if radius_m > 0 else math.pi / 2
    lane = CircularLane(0.0, 0.0, radius_m, start, 1500.0, 3.5)
    h = float(lane.heading_at(s0_m))
    p = lane.position(s0_m, 0.0)
    plant = RoadFrame(float(p[0]) - s0_m * math.cos(h), float(p[1]) - s0_m * math.sin(h), h,
                      side)
    return EgoRoad(LaneFrame(lane, side=side), plant, (lane,), extension_s=1.0)


def _lane_change(x0_m: float = 100.0, speed_mps: float = 20.0) -> Trajectory:
    """A lane change in the road frame: quintic y from 0 to 3.5 m over 100 m, speed rising."""
    t = np.linspace(0.0, 5.0, 251)
    v = speed_mps + 0.2 * t
    x = x0_m + speed_mps * t + 0.1 * t**2
    u = np.clip((x - x0_m) / 100.0, 0.0, 1.0)
    y = 3.5 * (10 * u**3 - 15 * u**4 + 6 * u**5)
    dy = 3.5 * (30 * u**2 - 60 * u**3 + 30 * u**4) / 100.0
    ddy = 3.5 * (60 * u - 180 * u**2 + 120 * u**3) / 100.0**2
    heading = np.arctan(dy)
    kappa = ddy / (1.0 + dy**2) ** 1.5
    speed = v * np.sqrt(1.0 + dy**2)
    return Trajectory(time_s=t, x_m=x, y_m=y, heading_rad=heading, curvature_1pm=kappa,
                      speed_mps=speed, ax_mps2=np.full(t.size, 0.2), ay_mps2=speed**2 * kappa)


@pytest.mark.parametrize("side", [1, -1], ids=["left", "right"])
@pytest.mark.parametrize("radius_m", [R_M, -R_M])
def test_a_plan_laid_on_a_circle_and_read_back_is_the_plan(radius_m: float, side: int) -> None:
    """Either side: for a change to the right (``side`` -1) the plan's y is to the lane's
    right (d = -y), and the plant's frame, curvature and a_y are mirrored alike."""
    road = _road(radius_m, side=side)
    plan = _lane_change()
    mapped = road.plant_reference(plan)
    assert road.plant_reference(plan) is mapped  # a plan handed over again: mapped once
    n = len(plan)
    net = road.plant_frame.to_network(mapped.x_m[:n], mapped.y_m[:n])
    yaw = road.plant_frame.yaw_to_network(mapped.heading_rad[:n])
    assert isinstance(road.frame, LaneFrame)
    back = to_frenet(road.frame.lane, CartesianState(
        net[:, 0], net[:, 1], yaw, mapped.speed_mps[:n], mapped.ax_mps2[:n],
        side * mapped.curvature_1pm[:n]))
    np.testing.assert_allclose(back.s_m, plan.x_m, atol=1e-6)
    np.testing.assert_allclose(back.d_m, side * plan.y_m, atol=1e-6)
    np.testing.assert_allclose(back.d_prime, side * np.tan(plan.heading_rad), atol=1e-9)
    np.testing.assert_allclose(mapped.ay_mps2, mapped.speed_mps**2 * mapped.curvature_1pm)
    # the road's part at the start (y = 0): v^2 kappa in the road frame, negated mirrored
    assert road.road_ay(20.0, 100.0, 0.0) == pytest.approx(side * 20.0**2 / radius_m,
                                                           rel=1e-12)
    assert road.lane_curvature_at(100.0) == pytest.approx(side / radius_m, rel=1e-12)
    # the plan's x-speed is the foot point's speed along the centre line
    np.testing.assert_allclose(back.s_dot_mps, plan.speed_mps * np.cos(plan.heading_rad),
                               rtol=1e-9)
    # past the plan's end the reference goes on along the lane, not off it
    tail = road.plant_frame.to_network(mapped.x_m[n:], mapped.y_m[n:])
    d_tail = road.frame.lane.local_coordinates(tail)[:, 1]
    np.testing.assert_allclose(d_tail, side * plan.y_m[-1], atol=1e-6)


def test_a_reference_is_extended_along_its_last_heading() -> None:
    plan = _lane_change()
    longer = extended(plan, 1.0)
    assert len(longer) == len(plan) + 10
    np.testing.assert_allclose(longer.time_s[-1], plan.time_s[-1] + 1.0)
    far = plan.at(plan.time_s[-1] + 1.0)
    np.testing.assert_allclose((longer.x_m[-1], longer.y_m[-1]), (far.x_m[0], far.y_m[0]))


@pytest.mark.parametrize("radius_m", [R_M, -R_M, 150.0])
def test_steady_cornering_holds_its_circle(radius_m: float) -> None:
    params = VehicleParams()
    v = 20.0
    state = steady_cornering(params, v, 1.0 / radius_m, 0.0, 0.0, 0.0)
    plant = VehiclePlant(params, state, dt_s=0.02)
    for _ in range(50):
        nxt = plant.step(state.steering_rad, 0.0)
    assert nxt.yaw_rate_radps == pytest.approx(v / radius_m, rel=2e-3)
    assert nxt.vy_mps == pytest.approx(state.vy_mps, abs=2e-3)


@pytest.mark.slow  # builds the MPC and drives 8 s
@pytest.mark.parametrize("side", [1, -1], ids=["left", "right"])
@pytest.mark.parametrize("radius_m", [R_M, -R_M])
def test_lane_keeping_on_a_circle_reads_a_y_of_v_squared_over_r(radius_m: float,
                                                                side: int) -> None:
    """In the mirrored frame of a change to the right too: a_y of the network path is
    v^2 / R (left positive), the plant's frame reads it mirrored."""
    v, s0 = 20.0, 100.0
    road = _road(radius_m, s0, side)
    params, config = VehicleParams(), MpcConfig()
    start = steady_cornering(params, v, road.lane_curvature_at(s0), s0, 0.0, 0.0)
    plant = VehiclePlant(params, start, dt_s=config.sample_time)
    mpc = MpcController(config, params)
    xy, offsets, own_ay = [], [], []
    for k in range(400):
        t = k * config.sample_time
        body = road.body_from_plant(plant.state, _EGO)
        reference = keep_lane_reference(t, body.x_m, v, 0.0, 70.0)
        sample = advance(plant, mpc, road.plant_reference(reference), t)
        xy.append(road.plant_frame.to_network(sample.state.x_m, sample.state.y_m))
        offsets.append(body.y_m)
        own_ay.append(road.reference_manoeuvre_ay(reference, sample.reference))
    t = config.sample_time * np.arange(len(xy))
    pos = np.array(xy)
    kin = kinematics_from_positions(t, pos[:, 0], pos[:, 1])
    settled = t > 2.0  # the MPC's first second: its steering settles from the plant's start
    np.testing.assert_allclose(kin.ay_mps2[settled][:-5], v**2 / radius_m, rtol=1e-3)
    assert max(abs(d) for d in offsets) < 0.01
    assert max(abs(a) for a in own_ay) < 1e-6  # lane keeping: no manoeuvre of its own


class _Ego:
    length, width, cg_to_front = 4.6, 1.8, 2.1


_EGO = _Ego()  # type: ignore[assignment]


def _car_on(lane, veh_id: str, s: float, d: float) -> SumoVehicle:
    """A car at 20 m/s with its front bumper at (s, d) of ``lane``, heading along it."""
    p = lane.position(s, d)
    return SumoVehicle(veh_id, float(p[0]), float(p[1]), float(lane.heading_at(s)), 20.0,
                       0.0, 4.6, 1.8, 1, 0.0, 0.0)


def test_perception_on_a_bend_sees_cars_in_the_lanes_frame_and_none_off_it() -> None:
    """Perception in a lane's frame: a car one lane to the left, 30 m ahead along the arc,
    is the target lane's leader at its arc-length gap; a car past the lane's end is not
    perceived (it is on no road of the ego's)."""
    road = _road(R_M)
    assert isinstance(road.frame, LaneFrame)
    lane = road.frame.lane
    ego = EgoBody(100.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1)
    # its rear 30 m ahead of the ego's front
    ahead = _car_on(lane, "ahead", 100.0 + 2.1 + 30.0 + 4.6, 3.5)
    beyond = _car_on(lane, "beyond", 1499.0, 0.0)
    p = lane.position(1500.0, 0.0) + 40.0 * np.array(
        [math.cos(float(lane.heading_at(1500.0))), math.sin(float(lane.heading_at(1500.0)))])
    beyond = dataclasses.replace(beyond, front_x_m=float(p[0]), front_y_m=float(p[1]))
    sur = perceive(ego, [ahead, beyond], road.frame, 3.5, "leader", "ego",
                   sensor_range_m=2000.0)
    assert [n.veh_id for n in sur.vehicles] == ["ahead"]
    assert sur.target_leader is not None
    assert sur.target_leader.gap_m == pytest.approx(30.0, abs=1e-6)
    assert sur.target_leader.y_m == pytest.approx(3.5, abs=1e-6)


def test_perception_on_a_bend_mirrored_sees_the_right_hand_lane_as_the_target() -> None:
    """For a change to the right the road frame is mirrored: a car one lane to the right,
    30 m ahead along the arc, is the target lane's leader at y = +W; one to the left is at
    y = -W and not in the target lane."""
    road = _road(R_M, side=-1)
    assert isinstance(road.frame, LaneFrame)
    lane = road.frame.lane
    ego = EgoBody(100.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1)
    right = _car_on(lane, "right", 100.0 + 2.1 + 30.0 + 4.6, -3.5)
    left = _car_on(lane, "left", 100.0 + 2.1 + 20.0 + 4.6, 3.5)
    sur = perceive(ego, [right, left], road.frame, 3.5, "leader", "ego",
                   sensor_range_m=2000.0)
    assert sur.target_leader is not None and sur.target_leader.veh_id == "right"
    assert sur.target_leader.gap_m == pytest.approx(30.0, abs=1e-6)
    assert sur.target_leader.y_m == pytest.approx(3.5, abs=1e-6)
    assert sur.target_leader.yaw_rad == pytest.approx(0.0, abs=1e-9)
    seen_left = next(n for n in sur.vehicles if n.veh_id == "left")
    assert seen_left.y_m == pytest.approx(-3.5, abs=1e-6)
