"""Full-state Frenet conversion: round trips both ways, closed forms on a circle, and the
straight lane giving today's road-frame numbers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.frenet import (
    CartesianState,
    FrenetState,
    lateral_accel_parts,
    lay_along,
    map_between,
    read_along,
    to_cartesian,
    to_frenet,
)
from sumo_lc.geometry.lanes import CircularLane, LaneDomainError, StraightLane
from sumo_lc.geometry.polyline import PolylineLane

R_M = 400.0
LEFT = CircularLane(0.0, 0.0, R_M, -math.pi / 2, 900.0, 3.5)
RIGHT = CircularLane(0.0, 0.0, -R_M, math.pi / 2, 900.0, 3.5)
WIGGLY = PolylineLane.from_shape(  # a lane whose curvature changes sign and rate
    np.stack((np.linspace(0.0, 800.0, 161), 30.0 * np.sin(np.linspace(0.0, 800.0, 161) / 90.0)),
             -1), 3.5, smoothing_m=0.0)
LANES = {"left": LEFT, "right": RIGHT, "wiggly": WIGGLY}

FIELDS = ("s_m", "s_dot_mps", "s_ddot_mps2", "d_m", "d_prime", "d_pprime_1pm")


def _close(a: object, b: object, fields: tuple[str, ...], atol: float) -> None:
    for name in fields:
        np.testing.assert_allclose(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)),
                                   atol=atol, rtol=1e-9, err_msg=name)


frenet_states = st.builds(
    FrenetState, s_m=st.floats(50.0, 750.0), s_dot_mps=st.floats(0.5, 40.0),
    s_ddot_mps2=st.floats(-8.0, 4.0), d_m=st.floats(-6.0, 6.0),
    d_prime=st.floats(-0.3, 0.3), d_pprime_1pm=st.floats(-0.02, 0.02))


@given(state=frenet_states, name=st.sampled_from(sorted(LANES)))
def test_frenet_to_cartesian_and_back(state: FrenetState, name: str) -> None:
    lane = LANES[name]
    back = to_frenet(lane, to_cartesian(lane, state))
    _close(back, state, FIELDS, atol=1e-6)


@given(s=st.floats(50.0, 750.0), d=st.floats(-6.0, 6.0), dyaw=st.floats(-1.2, 1.2),
       v=st.floats(0.5, 40.0), a=st.floats(-8.0, 4.0), kappa=st.floats(-0.05, 0.05),
       name=st.sampled_from(sorted(LANES)))
def test_cartesian_to_frenet_and_back(s: float, d: float, dyaw: float, v: float, a: float,
                                      kappa: float, name: str) -> None:
    lane = LANES[name]
    xy = lane.position(s, d)
    state = CartesianState(xy[0], xy[1], float(lane.heading_at(s)) + dyaw, v, a, kappa)
    back = to_cartesian(lane, to_frenet(lane, state))
    _close(back, state, ("x_m", "y_m", "speed_mps", "accel_mps2", "curvature_1pm"), 1e-6)
    assert math.remainder(float(back.yaw_rad) - state.yaw_rad, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-9)


@pytest.mark.parametrize("lane", [LEFT, RIGHT], ids=["left", "right"])
@pytest.mark.parametrize("speed", [10.0, 25.0, 36.0])
def test_lane_keeping_on_a_circle_reads_v2_over_r(lane: CircularLane, speed: float) -> None:
    """Constant speed on the centre line of a circle of radius R: a_y = v^2 / R (towards the
    centre: to the left in a left bend), no tangential acceleration."""
    s = np.linspace(0.0, 900.0, 46)
    car = to_cartesian(lane, FrenetState(s, speed, 0.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(car.lateral_accel_mps2, speed**2 / lane.radius_m, rtol=1e-12)
    np.testing.assert_allclose(car.speed_mps, speed, rtol=1e-12)
    np.testing.assert_allclose(car.accel_mps2, 0.0, atol=1e-12)
    # one lane to the left (d = 3.5 m) is a circle of radius R - 3.5 in a left bend
    off = to_cartesian(lane, FrenetState(s, speed, 0.0, 3.5, 0.0, 0.0))
    r_off = lane.radius_m - 3.5
    np.testing.assert_allclose(off.curvature_1pm, 1.0 / r_off, rtol=1e-12)
    np.testing.assert_allclose(off.speed_mps, speed * r_off / lane.radius_m, rtol=1e-12)


def test_a_plan_in_s_d_mapped_to_a_circle_and_back_is_the_identity() -> None:
    """A lane change of 3.5 m over 120 m (a quintic in s) at a speed rising 20 -> 24 m/s,
    laid on the circle and read back: every Frenet quantity returns."""
    t = np.linspace(0.0, 5.5, 276)
    s = 100.0 + 20.0 * t + 0.5 * (4.0 / 5.5) * t**2
    s_dot, s_ddot = 20.0 + (4.0 / 5.5) * t, np.full_like(t, 4.0 / 5.5)
    x = (s - 100.0) / (s[-1] - 100.0)
    d = 3.5 * (10 * x**3 - 15 * x**4 + 6 * x**5)
    span = s[-1] - 100.0
    d_prime = 3.5 * (30 * x**2 - 60 * x**3 + 30 * x**4) / span
    d_pprime = 3.5 * (60 * x - 180 * x**2 + 120 * x**3) / span**2
    plan = FrenetState(s, s_dot, s_ddot, d, d_prime, d_pprime)
    for lane in (LEFT, RIGHT, WIGGLY):
        _close(to_frenet(lane, to_cartesian(lane, plan)), plan, FIELDS, atol=1e-8)


def _quintic_plan(width_m: float = 3.5) -> CartesianState:
    """A lane change in the straight planning frame: y from 0 to ``width_m`` over 120 m (a
    quintic in x) at a speed rising 20 -> 24 m/s."""
    t = np.linspace(0.0, 5.5, 276)
    x = 20.0 * t + 0.5 * (4.0 / 5.5) * t**2
    u = x / x[-1]
    y = width_m * (10 * u**3 - 15 * u**4 + 6 * u**5)
    dy = width_m * (30 * u**2 - 60 * u**3 + 30 * u**4) / x[-1]
    ddy = width_m * (60 * u - 180 * u**2 + 120 * u**3) / x[-1] ** 2
    v_x = 20.0 + (4.0 / 5.5) * t
    speed = v_x * np.sqrt(1.0 + dy**2)
    return CartesianState(x, y, np.arctan(dy), speed, np.gradient(speed, t),
                          ddy / (1.0 + dy**2) ** 1.5)


@pytest.mark.parametrize("side", [1, -1], ids=["left", "right"])
@pytest.mark.parametrize("name", sorted(LANES))
def test_a_plan_laid_along_a_lane_and_read_back_is_the_identity_either_side(
        name: str, side: int) -> None:
    """The straight-frame plan laid along a lane (:func:`lay_along`; for ``side`` = -1 the
    mirrored frame of a change to the right) and read back (:func:`read_along`) is the plan;
    laid mirrored, its offset is to the lane's right (d = -y) with d' = -dy/dx."""
    lane = LANES[name]
    plan = _quintic_plan()
    laid = lay_along(lane, plan, 100.0, 0.0, side)
    back = read_along(lane, laid, 100.0, 0.0, side)
    _close(back, plan, ("x_m", "y_m", "yaw_rad", "speed_mps", "accel_mps2", "curvature_1pm"),
           atol=1e-6)
    frenet = to_frenet(lane, laid)
    np.testing.assert_allclose(frenet.s_m, 100.0 + np.asarray(plan.x_m), atol=1e-6)
    np.testing.assert_allclose(frenet.d_m, side * np.asarray(plan.y_m), atol=1e-6)
    np.testing.assert_allclose(frenet.d_prime, side * np.tan(np.asarray(plan.yaw_rad)),
                               atol=1e-9)
    with pytest.raises(ValueError, match="side"):
        lay_along(lane, plan, 100.0, 0.0, 0)


@given(x=st.floats(0.0, 600.0), y=st.floats(-6.0, 6.0), yaw=st.floats(-0.5, 0.5),
       v=st.floats(0.5, 40.0), a=st.floats(-8.0, 4.0), kappa=st.floats(-0.02, 0.02),
       name=st.sampled_from(["left", "right"]))
def test_mirrored_plan_states_on_a_circle_go_there_and_back(x: float, y: float, yaw: float,
                                                            v: float, a: float, kappa: float,
                                                            name: str) -> None:
    """Any plan state of the mirrored frame laid on a circle lies y to the right of the
    centre line (at radius R + y in a left bend, R - y in a right one), with the lane-relative
    heading -yaw, and reads back as itself."""
    lane = LANES[name]
    assert isinstance(lane, CircularLane)
    state = CartesianState(x, y, yaw, v, a, kappa)
    laid = lay_along(lane, state, 100.0, 0.0, side=-1)
    outward = 1.0 if lane.radius_m > 0 else -1.0
    assert float(np.hypot(laid.x_m, laid.y_m)) == pytest.approx(
        abs(lane.radius_m) + outward * y, abs=1e-6)
    heading = float(lane.heading_at(100.0 + x))
    assert math.remainder(float(laid.yaw_rad) - heading, 2 * math.pi) == pytest.approx(
        float(np.arctan(np.tan(-yaw) / (1.0 + y / lane.radius_m))), abs=1e-9)
    back = read_along(lane, laid, 100.0, 0.0, side=-1)
    _close(back, state, ("x_m", "y_m", "yaw_rad", "speed_mps", "accel_mps2", "curvature_1pm"),
           atol=1e-6)


def test_straight_lane_gives_the_road_frames_numbers() -> None:
    """On a straight lane the Frenet state is today's road-frame state: s, d = the frame's
    x, y bit for bit, s_dot = v cos(yaw), d' = tan(yaw), d'' = kappa / cos^3(yaw)."""
    frame = RoadFrame(120.0, -5.25, 0.4)
    lane = StraightLane(frame, 3.5)
    x, y, yaw = np.array([0.0, 12.5, 40.0]), np.array([0.0, 0.7, 3.5]), np.array([0, .05, -.02])
    net = frame.to_network(x, y)
    v, a, kappa = np.array([20.0, 21.0, 22.0]), np.array([0.0, 0.5, -1.0]), np.array(
        [0.0, 0.002, -0.001])
    f = to_frenet(lane, CartesianState(net[:, 0], net[:, 1], frame.yaw_to_network(yaw), v, a,
                                       kappa))
    road = frame.to_road(net[:, 0], net[:, 1])
    np.testing.assert_array_equal(f.s_m, road[:, 0])
    np.testing.assert_array_equal(f.d_m, road[:, 1])
    dyaw = frame.yaw_to_road(frame.yaw_to_network(yaw))
    np.testing.assert_allclose(f.s_dot_mps, v * np.cos(dyaw), rtol=1e-15)
    np.testing.assert_allclose(f.d_prime, np.tan(dyaw), rtol=1e-15)
    np.testing.assert_allclose(f.d_pprime_1pm, kappa / np.cos(dyaw) ** 3, rtol=1e-15,
                               atol=1e-18)


def test_map_between_lays_a_straight_plan_on_a_bend() -> None:
    """A straight-frame state (x along the origin lane, y across) carried to the bend keeps
    its offset and its slope dd/ds and, for lane keeping, takes the bend's curvature."""
    plan_frame = StraightLane(RoadFrame(0.0, 0.0, 0.0), 3.5)
    state = CartesianState(np.array([0.0, 50.0]), np.array([0.0, 1.0]), np.array([0.0, 0.03]),
                           np.array([20.0, 20.0]), np.array([0.0, 0.0]), np.array([0.0, 0.0]))
    mapped = map_between(plan_frame, LEFT, state, s_shift_m=200.0)
    back = to_frenet(LEFT, mapped)
    np.testing.assert_allclose(back.s_m, [200.0, 250.0], atol=1e-9)
    np.testing.assert_allclose(back.d_m, [0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(mapped.curvature_1pm[0], 1.0 / R_M, rtol=1e-12)
    # d' = dd/ds is kept: tan(yaw - lane heading) = d' / (1 - kappa d) on the bend
    expected = np.arctan(np.tan([0.0, 0.03]) / (1.0 - np.array([0.0, 1.0]) / R_M))
    np.testing.assert_allclose(mapped.yaw_rad - LEFT.heading_at(back.s_m), expected,
                               atol=1e-12)


def test_outside_the_domain_is_an_error() -> None:
    xy = LEFT.position(100.0, 0.0)
    backwards = CartesianState(xy[0], xy[1], float(LEFT.heading_at(100.0)) + 2.0, 10.0, 0.0,
                               0.0)
    with pytest.raises(LaneDomainError, match="backwards"):
        to_frenet(LEFT, backwards)
    with pytest.raises(LaneDomainError, match="centre of curvature"):
        to_cartesian(LEFT, FrenetState(100.0, 10.0, 0.0, R_M + 1.0, 0.0, 0.0))
    with pytest.raises(LaneDomainError):
        to_cartesian(LEFT, dataclasses.replace(FrenetState(100.0, 10.0, 0.0, 0.0, 0.0, 0.0),
                                               s_m=1000.0))


def test_lateral_acceleration_splits_into_road_and_manoeuvre() -> None:
    """Lane keeping at any offset on a circle: all of a_y is the road's, v^2 / (R - d); on a
    straight lane all is the manoeuvre's; a lane change laid on the bend: its own part is the
    straight plan's a_y to second order in kappa d."""
    s = np.linspace(0.0, 900.0, 19)
    for d in (0.0, 3.5, -3.5):
        car = to_cartesian(LEFT, FrenetState(s, 25.0, 0.0, d, 0.0, 0.0))
        parts = lateral_accel_parts(LEFT, car)
        np.testing.assert_allclose(parts.road_mps2,
                                   np.asarray(car.speed_mps) ** 2 / (R_M - d), rtol=1e-12)
        np.testing.assert_allclose(parts.manoeuvre_mps2, 0.0, atol=1e-12)
    plan_frame = StraightLane(RoadFrame(0.0, 0.0, 0.0), 3.5)
    x = np.linspace(0.0, 100.0, 101)
    y = 3.5 * (10 * (x / 100) ** 3 - 15 * (x / 100) ** 4 + 6 * (x / 100) ** 5)
    slope = np.gradient(y, x)
    yaw = np.arctan(slope)
    kappa = np.gradient(slope, x) / (1 + slope**2) ** 1.5
    plan = CartesianState(x, y, yaw, np.full_like(x, 20.0), np.zeros_like(x), kappa)
    straight = lateral_accel_parts(plan_frame, plan)
    np.testing.assert_allclose(straight.manoeuvre_mps2, plan.lateral_accel_mps2, rtol=1e-12)
    for lane in (LEFT, RIGHT):  # kappa d <= 3.5 / 400: within 0.5 % of the peak
        on_bend = lateral_accel_parts(lane, map_between(plan_frame, lane, plan, 300.0))
        np.testing.assert_allclose(on_bend.manoeuvre_mps2, plan.lateral_accel_mps2,
                                   atol=0.005 * np.abs(plan.lateral_accel_mps2).max())
