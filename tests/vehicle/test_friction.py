"""The plant respects friction: braking no harder than mu g, each axle's combined force within
its friction circle, and the pure-slip plant unchanged where no longitudinal force is asked."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.mismatch import PlantConfig, plant_params
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import (
    ABS_BRAKE_SHARE,
    SLIDING_FRICTION_SHARE,
    VehiclePlant,
    friction_circle_lateral_capacity,
)

PARAMS = VehicleParams()
DT_S = 0.02

BEFORE_FRICTION_CIRCLE = {
    "steering_no_accel": VehicleState(
        vy_mps=0.04798030851993317, vx_mps=19.949589508411442, yaw_rad=0.004639316702737499,
        yaw_rate_radps=-0.0496778691734885, y_m=2.941374965018567, x_m=79.82668652618833,
        steering_rad=-0.003718671855425066, accel_mps2=0.0),
    "straight_braking": VehicleState(
        vy_mps=0.0, vx_mps=18.19999092001377, yaw_rad=0.0, yaw_rate_radps=0.0, y_m=0.0,
        x_m=38.36000181599727, steering_rad=0.0, accel_mps2=-0.9999546000687283),
    "steering_and_accel": VehicleState(
        vy_mps=0.08111906410363566, vx_mps=21.84249350472385, yaw_rad=0.0029676652953064208,
        yaw_rate_radps=-0.05320230540920496, y_m=3.0995491090101948, x_m=83.43358376257491,
        steering_rad=-0.003718671855425066, accel_mps2=0.49999999896942304),
}
"""Final states of :func:`_gentle` run by the pure-slip plant (no friction circle, commit
85a3574): the same code path, so the same numbers where no longitudinal force is asked."""


def _gentle(name: str) -> VehicleState:
    """4 s from 20 m/s: a +-0.02 rad sine steer (2 s period, |a_y| < 1 m/s^2) with no
    acceleration, 2 s of braking at 1 m/s^2 straight on, or the steer with 0.5 m/s^2."""
    plant = VehiclePlant(PARAMS, VehicleState.straight(20.0))
    if name == "straight_braking":
        for _ in range(100):
            plant.step(0.0, -1.0)
        return plant.state
    accel = 0.5 if name == "steering_and_accel" else 0.0
    for k in range(200):
        plant.step(0.02 * math.sin(2.0 * math.pi * k / 100), accel)
    return plant.state


@pytest.mark.parametrize("name", ["steering_no_accel", "straight_braking"])
def test_without_combined_slip_the_plant_is_the_pure_slip_plant(name: str) -> None:
    got, before = _gentle(name).to_array(), BEFORE_FRICTION_CIRCLE[name].to_array()
    assert got == pytest.approx(before, rel=1e-9, abs=1e-12)


def test_gentle_combined_slip_moves_the_path_by_less_than_a_tenth_of_a_millimetre() -> None:
    got, before = _gentle("steering_and_accel"), BEFORE_FRICTION_CIRCLE["steering_and_accel"]
    # a = 0.5 m/s^2 is 6 % of mu g: the Fiala saturation is derated by 0.2 %
    assert abs(got.y_m - before.y_m) < 1e-4 and abs(got.x_m - before.x_m) < 1e-5
    assert got.y_m != before.y_m


def test_at_low_friction_full_braking_is_no_harder_than_mu_g() -> None:
    params = plant_params(PARAMS, PlantConfig(friction=0.3))
    mu_g = 0.3 * GRAVITY_MPS2
    plant = VehiclePlant(params, VehicleState.straight(25.0), dt_s=DT_S, abs_brakes=False)
    decelerations, body_ax = [], []
    for _ in range(150):  # 3 s at full brake: 25 m/s to about 16 m/s
        before = plant.state.vx_mps
        after = plant.step(0.0, -params.max_brake_decel).vx_mps
        decelerations.append((before - after) / DT_S)
        body_ax.append(plant.body_accelerations()[0])
    assert max(decelerations) <= mu_g + 1e-9
    assert min(body_ax) >= -mu_g - 1e-9
    assert max(decelerations) > 1.05 * SLIDING_FRICTION_SHARE * mu_g  # rolling, above sliding
    # ... then lock the wheels, which slide at the sliding friction
    assert decelerations[-1] == pytest.approx(SLIDING_FRICTION_SHARE * mu_g, rel=1e-9)
    assert plant.state.accel_mps2 < -0.99 * params.max_brake_decel  # they ask for more


def test_locked_wheels_slide_at_the_sliding_friction_and_leave_no_lateral_grip() -> None:
    params = plant_params(PARAMS, PlantConfig(friction=0.3))
    plant = VehiclePlant(params, VehicleState(0.2, 20.0, 0.0, 0.05, 0.0, 0.0, 0.05, -8.0),
                         abs_brakes=False)
    assert plant.lateral_axle_forces() == (0.0, 0.0)
    fxf, fxr = plant.longitudinal_axle_forces()
    assert fxf == pytest.approx(-SLIDING_FRICTION_SHARE * 0.3 * params.front_axle_load_n)
    assert fxr == pytest.approx(-SLIDING_FRICTION_SHARE * 0.3 * params.rear_axle_load_n)


def test_friction_circle_capacity_closed_form() -> None:
    assert friction_circle_lateral_capacity(0.0, 0.9, 4000.0) == pytest.approx(3600.0)
    assert friction_circle_lateral_capacity(-2160.0, 0.9, 4000.0) == pytest.approx(2880.0)
    assert friction_circle_lateral_capacity(5000.0, 0.9, 4000.0) == 0.0


@settings(max_examples=200, deadline=None)
@given(
    friction=st.floats(0.1, 1.5),
    vy=st.floats(-3.0, 3.0), vx=st.floats(0.0, 40.0), r=st.floats(-1.0, 1.0),
    delta=st.floats(-0.6, 0.6), accel=st.floats(-15.0, 15.0),
    steer_cmd=st.floats(-1.0, 1.0), accel_cmd=st.floats(-20.0, 20.0), abs_brakes=st.booleans(),
)
def test_each_axle_force_stays_within_its_friction_circle(
    friction: float, vy: float, vx: float, r: float, delta: float, accel: float,
    steer_cmd: float, accel_cmd: float, abs_brakes: bool,
) -> None:
    params = plant_params(PARAMS, PlantConfig(friction=friction))
    plant = VehiclePlant(params, VehicleState(vy, vx, 0.0, r, 0.0, 0.0, delta, accel),
                         abs_brakes=abs_brakes)
    brake_limit = (ABS_BRAKE_SHARE if abs_brakes else 1.0) * friction * GRAVITY_MPS2
    for _ in range(2):  # the given state, then one step later
        fxf, fxr = plant.longitudinal_axle_forces()
        fyf, fyr = plant.lateral_axle_forces()
        for fx, fy, load in ((fxf, fyf, params.front_axle_load_n),
                             (fxr, fyr, params.rear_axle_load_n)):
            assert math.hypot(fx, fy) <= friction * load * (1.0 + 1e-9)
        tyre_accel = (fxf + fxr) / params.mass
        assert abs(tyre_accel) <= friction * GRAVITY_MPS2 * (1.0 + 1e-12)
        assert tyre_accel >= -brake_limit * (1.0 + 1e-12)
        if -brake_limit <= plant.state.accel_mps2 <= friction * GRAVITY_MPS2:
            assert tyre_accel == pytest.approx(plant.state.accel_mps2, rel=1e-12, abs=1e-12)
        plant.step(steer_cmd, accel_cmd)
