"""The keys of robust tracking: each takes effect or is refused, and the solver cache keys
follow the QP's structure (offset_free changes it; the observer's time constant, the Kalman
filter and the friction's source do not, the friction itself does through the bounds)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.friction import (
    SLIP_SHARE,
    controller_vehicle,
    friction_limited,
    friction_slip_limit_rad,
)
from sumo_lc.control.mpc import data_key, model_state_size, solver_key
from sumo_lc.controllers.registry import resolve
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.mismatch import PlantConfig
from sumo_lc.vehicle.params import VehicleParams
from sumo_lc.vehicle.plant import ABS_BRAKE_SHARE

VEHICLE = VehicleParams()


def test_offset_free_is_another_qp_and_the_observer_settings_are_not() -> None:
    on, off = MpcConfig(), MpcConfig(offset_free=False)
    assert model_state_size(on) == model_state_size(off) + 2
    assert solver_key(on, VEHICLE) != solver_key(off, VEHICLE)
    assert data_key(on, VEHICLE) != data_key(off, VEHICLE)
    for same in (MpcConfig(disturbance_time_constant=0.3), MpcConfig(state_filter=False),
                 MpcConfig(friction_source="road")):
        assert solver_key(same, VEHICLE) == solver_key(on, VEHICLE)
    assert MpcConfig(state_filter=False) == on  # one ControllerCache MPC


def test_on_the_dry_nominal_vehicle_no_bound_moves() -> None:
    config = MpcConfig()
    assert friction_limited(config, VEHICLE) is config


def test_on_snow_the_bounds_follow_the_friction() -> None:
    snow = dataclasses.replace(VEHICLE, friction=0.3)
    limited = friction_limited(MpcConfig(), snow)
    assert limited.min_accel == pytest.approx(-ABS_BRAKE_SHARE * 0.3 * GRAVITY_MPS2)
    assert limited.max_accel == pytest.approx(min(2.5, ABS_BRAKE_SHARE * 0.3 * GRAVITY_MPS2))
    # the rear axle (C / Fz larger) slides first: atan(3 mu Fz / C) at half
    rear = math.atan(3 * 0.3 * snow.rear_axle_load_n / snow.cornering_stiffness_rear)
    assert limited.max_slip_angle == pytest.approx(SLIP_SHARE * rear)
    assert friction_slip_limit_rad(snow) < MpcConfig().max_slip_angle
    assert solver_key(limited, snow) != solver_key(MpcConfig(), VEHICLE)


def test_the_road_friction_reaches_the_mpc_only_when_the_study_says_so() -> None:
    wet = PlantConfig(friction=0.5)
    assert controller_vehicle(VEHICLE, wet, MpcConfig()) == VEHICLE
    road = controller_vehicle(VEHICLE, wet, MpcConfig(friction_source="road"))
    assert road == dataclasses.replace(VEHICLE, friction=0.5)


def test_the_time_constant_is_at_least_one_period() -> None:
    with pytest.raises(ParameterError, match="disturbance_time_constant"):
        MpcConfig(disturbance_time_constant=0.02, sample_time=0.05)


@pytest.mark.parametrize(("overrides", "message"), [
    (("controller.state_filter=false",),
     r"controller.state_filter = false has no effect without sensor noise"),
    (("controller.friction_source=road",),
     r"controller.friction_source = 'road' has no effect with plant.friction = -1"),
    (("controller.offset_free=false", "controller.disturbance_time_constant=0.2"),
     r"controller.disturbance_time_constant has no effect with controller.offset_free = "
     r"false"),
])
def test_keys_without_effect_are_refused(load_case, overrides: tuple[str, ...],
                                         message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        resolve(load_case("case1_72kmh", *overrides), None)


def test_the_same_keys_with_effect_are_accepted(load_case) -> None:
    resolve(load_case("case1_72kmh", "controller.state_filter=false",
                      "perception.position_noise=0.1"), None)
    resolve(load_case("case1_72kmh", "controller.friction_source=road",
                      "plant.friction=0.5"), None)
    resolve(load_case("case1_72kmh", "controller.disturbance_time_constant=0.2"), None)
    resolve(load_case("case1_72kmh", "plant.abs_brakes=false"), None)
