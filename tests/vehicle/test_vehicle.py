"""The plant: straight coasting, steady cornering against the linear bicycle, tyre saturation,
actuators, low-speed safety and units."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sumo_lc.errors import ParameterError
from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant, fiala_lateral_force, linear_bicycle_yaw_rate_gain

PARAMS = VehicleParams()


def test_defaults_are_a_plausible_mid_size_car() -> None:
    p = PARAMS
    assert 1200.0 < p.mass < 2000.0
    assert 2.4 < p.wheelbase_m < 3.0
    assert p.front_axle_load_n + p.rear_axle_load_n == pytest.approx(p.mass * GRAVITY_MPS2)
    assert p.understeer_gradient_rad_per_mps2 > 0.0  # the sedan understeers
    assert 0.5 < p.yaw_inertia / (p.mass * p.cg_to_front_axle * p.cg_to_rear_axle) < 1.5


def test_params_validate_and_accept_integers() -> None:
    assert isinstance(VehicleParams(mass=1500).mass, float)
    with pytest.raises(ParameterError, match="mass"):
        VehicleParams(mass=-1.0)
    with pytest.raises(ParameterError, match="friction"):
        VehicleParams(friction=0.0)


def test_state_round_trips_through_arrays() -> None:
    s = VehicleState(0.1, 20.0, 0.2, 0.03, 1.5, 10.0, 0.01, -0.5)
    assert VehicleState.from_array(s.to_array()) == s
    six = VehicleState.from_array(s.to_array()[:6])
    assert six.steering_rad == 0.0 and six.x_m == 10.0
    assert s.speed_mps == pytest.approx(math.hypot(20.0, 0.1))
    with pytest.raises(ValueError):
        VehicleState.from_array(np.zeros(5))


def test_straight_coasting_stays_straight() -> None:
    plant = VehiclePlant(PARAMS, VehicleState.straight(20.0))
    for _ in range(500):  # 10 s
        state = plant.step(0.0, 0.0)
    assert state.x_m == pytest.approx(200.0, rel=1e-9)
    assert state.vx_mps == pytest.approx(20.0, abs=1e-12)
    assert abs(state.y_m) < 1e-12 and abs(state.yaw_rad) < 1e-12 and abs(state.vy_mps) < 1e-12


def test_coasting_along_a_yawed_heading_moves_along_it() -> None:
    yaw = math.radians(30.0)
    plant = VehiclePlant(PARAMS, VehicleState.straight(10.0, yaw_rad=yaw))
    for _ in range(100):
        state = plant.step(0.0, 0.0)
    assert state.x_m == pytest.approx(20.0 * math.cos(yaw), rel=1e-9)
    assert state.y_m == pytest.approx(20.0 * math.sin(yaw), rel=1e-9)


@pytest.mark.parametrize("speed", [10.0, 20.0, 30.0])
def test_steady_cornering_matches_the_linear_bicycle_yaw_rate_gain(speed: float) -> None:
    ay_target = 0.1  # [m/s^2]: small slip, well inside the linear range of the tyres
    delta = ay_target / (speed * linear_bicycle_yaw_rate_gain(PARAMS, speed))
    plant = VehiclePlant(PARAMS, VehicleState.straight(speed))
    for _ in range(400):  # 8 s, a speed-holding loop compensates the cornering drag
        state = plant.state
        plant.step(delta, 3.0 * (speed - state.vx_mps))
    state = plant.state
    gain = state.yaw_rate_radps / state.steering_rad
    assert state.steering_rad == pytest.approx(delta, rel=1e-6)
    assert gain == pytest.approx(linear_bicycle_yaw_rate_gain(PARAMS, state.vx_mps), rel=0.01)
    _, ay = plant.body_accelerations()
    assert ay == pytest.approx(state.vx_mps * state.yaw_rate_radps, rel=0.01)


def test_linear_gain_closed_form() -> None:
    p = PARAMS
    assert linear_bicycle_yaw_rate_gain(p, 0.0) == 0.0
    # at low speed the kinematic gain v / L
    assert linear_bicycle_yaw_rate_gain(p, 1.0) == pytest.approx(1.0 / p.wheelbase_m, rel=1e-3)
    neutral = dataclasses.replace(
        p,
        cornering_stiffness_front=p.cornering_stiffness_rear
        * p.cg_to_rear_axle
        / p.cg_to_front_axle,
    )
    assert neutral.understeer_gradient_rad_per_mps2 == pytest.approx(0.0, abs=1e-12)
    assert linear_bicycle_yaw_rate_gain(neutral, 25.0) == pytest.approx(25.0 / p.wheelbase_m)


def test_fiala_tyre_is_linear_at_small_slip_and_saturates_at_mu_fz() -> None:
    c, mu, fz = 80_000.0, 0.9, 4000.0
    assert fiala_lateral_force(1e-5, c, mu, fz) == pytest.approx(c * 1e-5, rel=1e-3)
    assert fiala_lateral_force(0.5, c, mu, fz) == pytest.approx(mu * fz)
    assert fiala_lateral_force(-0.5, c, mu, fz) == pytest.approx(-mu * fz)
    slips = np.linspace(-0.6, 0.6, 2001)
    forces = np.array([fiala_lateral_force(a, c, mu, fz) for a in slips])
    assert np.max(np.abs(forces)) <= mu * fz * (1 + 1e-12)
    assert np.all(np.diff(forces) >= -1e-9)  # monotone: no force drop past the peak


def test_total_lateral_force_saturates_at_mu_m_g() -> None:
    p = PARAMS
    limit = p.friction * p.mass * GRAVITY_MPS2
    plant = VehiclePlant(p, VehicleState.straight(25.0))
    total = []
    for _ in range(150):  # full steering at 25 m/s: both axles slide
        plant.step(p.max_steering_angle, 0.0)
        total.append(sum(plant.lateral_axle_forces()))
    assert max(abs(f) for f in total) <= limit * (1 + 1e-9)
    assert max(abs(f) for f in total) > 0.97 * limit


def test_steering_actuator_lag_and_rate_limit() -> None:
    p = PARAMS
    plant = VehiclePlant(p, VehicleState.straight(20.0))
    plant.step(0.5, 0.0)
    assert plant.state.steering_rad == pytest.approx(p.max_steering_rate * 0.02, rel=1e-6)
    plant = VehiclePlant(p, VehicleState.straight(20.0))
    n = round(p.steering_time_constant / 0.02 * 4)  # four time constants
    for _ in range(n):
        plant.step(0.005, 0.0)  # small: rate limit inactive, pure first-order lag
    assert plant.state.steering_rad == pytest.approx(0.005 * (1 - math.exp(-4)), rel=1e-3)
    for _ in range(200):
        plant.step(5.0, 0.0)  # beyond the mechanical limit
    assert plant.state.steering_rad == pytest.approx(p.max_steering_angle)


def test_acceleration_lag_and_limits() -> None:
    p = PARAMS
    plant = VehiclePlant(p, VehicleState.straight(15.0))
    n = round(p.accel_time_constant / 0.02)
    for _ in range(n):
        plant.step(0.0, 1.0)
    assert plant.state.accel_mps2 == pytest.approx(1.0 - math.exp(-1), rel=1e-3)
    for _ in range(100):
        plant.step(0.0, 50.0)
    assert plant.state.accel_mps2 == pytest.approx(p.max_drive_accel, rel=1e-3)


def test_braking_to_standstill_never_reverses_and_stays_finite() -> None:
    plant = VehiclePlant(PARAMS, VehicleState.straight(5.0))
    for _ in range(300):
        state = plant.step(0.3, -8.0)
        assert state.vx_mps >= 0.0
    assert np.all(np.isfinite(state.to_array()))
    assert state.vx_mps == 0.0
    x_stop = state.x_m
    for _ in range(50):
        state = plant.step(0.3, -8.0)
    assert state.x_m == pytest.approx(x_stop, abs=1e-3)


def test_starting_from_rest_with_steering_is_finite() -> None:
    plant = VehiclePlant(PARAMS, VehicleState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert np.all(plant.derivative(0.0, 0.0) == 0.0)
    for _ in range(200):
        state = plant.step(0.2, 1.0)
    assert np.all(np.isfinite(state.to_array()))
    assert state.vx_mps > 2.0 and state.yaw_rad > 0.0  # drives off turning left


def test_plant_rejects_bad_timing() -> None:
    with pytest.raises(ValueError):
        VehiclePlant(PARAMS, VehicleState.straight(1.0), dt_s=0.0)
