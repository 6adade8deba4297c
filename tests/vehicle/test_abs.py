"""ABS in the plant: braking beyond what the road gives is held at 0.9 mu g, the wheels keep
rolling and the car keeps steering; without ABS the wheels lock, slide at the sliding
friction (0.8 mu g) and it goes straight on."""

from __future__ import annotations

import math

import pytest

from sumo_lc.control.mpc import steady_state_steering_rad
from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.mismatch import PlantConfig, plant_params
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import ABS_BRAKE_SHARE, SLIDING_FRICTION_SHARE, VehiclePlant

NOMINAL = VehicleParams()
SNOW = plant_params(NOMINAL, PlantConfig(friction=0.3))
RADIUS_M = 400.0
"""The curve braked on: at 20 m/s 1.0 m/s^2 of lateral acceleration, within the 44 % of
mu g = 2.94 m/s^2 that ABS braking leaves (1.28 m/s^2)."""


def _brake_on_the_curve(abs_brakes: bool, duration_s: float = 3.0) -> tuple[float, float]:
    """Brake at the actuator's full 8 m/s^2 from 20 m/s on a left curve of
    :data:`RADIUS_M` (entered on it, in steady cornering), steering the curve's
    steady-state angle plus a proportional correction of the distance to the curve and of
    the course error; (largest distance from the curve [m], deceleration [m/s^2])."""
    v0 = 20.0
    plant = VehiclePlant(SNOW, VehicleState(0.0, v0, 0.0, v0 / RADIUS_M, 0.0, 0.0,
                                            NOMINAL.wheelbase_m / RADIUS_M, 0.0),
                         abs_brakes=abs_brakes)
    worst = 0.0
    for _ in range(round(duration_s / plant.dt_s)):
        s = plant.state
        off = math.hypot(s.x_m, s.y_m - RADIUS_M) - RADIUS_M  # > 0: outside the curve
        tangent = math.atan2(s.x_m, RADIUS_M - s.y_m)
        course_error = s.course_rad - tangent
        worst = max(worst, abs(off))
        steering = (steady_state_steering_rad(NOMINAL, 1.0 / RADIUS_M, s.speed_mps)
                    + 0.05 * off - 0.5 * course_error)
        plant.step(steering, -NOMINAL.max_brake_decel)
    return worst, (v0 - plant.state.speed_mps) / duration_s


def test_abs_holds_the_braking_below_the_road_limit_and_leaves_lateral_grip() -> None:
    plant = VehiclePlant(SNOW, VehicleState(0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.02, -8.0))
    fxf, fxr = plant.longitudinal_axle_forces()
    mu = SNOW.friction
    assert fxf + fxr == pytest.approx(-ABS_BRAKE_SHARE * mu * GRAVITY_MPS2 * SNOW.mass)
    # the friction circle's remainder, sqrt(1 - 0.9^2) mu Fz, caps the lateral force
    capacity = math.sqrt(1.0 - ABS_BRAKE_SHARE**2) * mu * SNOW.front_axle_load_n
    fyf, _ = plant.lateral_axle_forces()
    assert 0.0 < fyf <= capacity * (1 + 1e-12)
    locked = VehiclePlant(SNOW, plant.state, abs_brakes=False)
    assert locked.lateral_axle_forces() == (0.0, 0.0)


def test_braking_on_snow_with_abs_keeps_steering_authority() -> None:
    off_abs, decel_abs = _brake_on_the_curve(abs_brakes=True)
    off_locked, decel_locked = _brake_on_the_curve(abs_brakes=False)
    mu_g = SNOW.friction * GRAVITY_MPS2
    assert decel_abs == pytest.approx(ABS_BRAKE_SHARE * mu_g, rel=0.02)
    assert decel_locked == pytest.approx(SLIDING_FRICTION_SHARE * mu_g, rel=0.03)
    assert decel_abs > decel_locked  # ABS also stops shorter: near peak, not sliding
    assert off_abs < 0.05  # follows the curve while braking
    # locked wheels: no lateral force, it slides straight on, s^2 / (2 R) = 1 m after 3 s
    assert off_locked > 0.5
