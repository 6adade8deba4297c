"""plant_params: the [plant] factors applied to the nominal vehicle, the nominal plant is the
vehicle itself, and an implausible plant is refused naming the [plant] key to blame."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.errors import ParameterError
from sumo_lc.vehicle.mismatch import PlantConfig, plant_params
from sumo_lc.vehicle.params import VehicleParams

VEHICLE = VehicleParams()
SCALED = ("mass", "yaw_inertia", "cornering_stiffness_front", "cornering_stiffness_rear")


def test_the_nominal_plant_is_the_vehicle() -> None:
    assert plant_params(VEHICLE, PlantConfig()) is VEHICLE
    other = VehicleParams(mass=1400.0)
    assert plant_params(other, PlantConfig()) is other


def test_every_factor_and_setting_reaches_the_plant() -> None:
    plant = plant_params(VEHICLE, PlantConfig(tyre_stiffness_scale=0.7, mass_scale=1.2,
                                              yaw_inertia_scale=1.1, steering_lag=0.15,
                                              friction=0.3))
    assert plant.mass == pytest.approx(1.2 * VEHICLE.mass)
    assert plant.yaw_inertia == pytest.approx(1.1 * VEHICLE.yaw_inertia)
    assert plant.cornering_stiffness_front == pytest.approx(
        0.7 * VEHICLE.cornering_stiffness_front)
    assert plant.cornering_stiffness_rear == pytest.approx(0.7 * VEHICLE.cornering_stiffness_rear)
    assert plant.steering_time_constant == 0.15 and plant.friction == 0.3
    untouched = {f.name for f in dataclasses.fields(VehicleParams)} - {
        *SCALED, "steering_time_constant", "friction"}
    assert all(getattr(plant, k) == getattr(VEHICLE, k) for k in untouched)


def test_minus_one_keeps_the_nominal_lag_and_friction_and_zero_lag_is_allowed() -> None:
    plant = plant_params(VEHICLE, PlantConfig(mass_scale=1.1))
    assert plant.steering_time_constant == VEHICLE.steering_time_constant
    assert plant.friction == VEHICLE.friction
    assert plant_params(VEHICLE, PlantConfig(steering_lag=0.0)).steering_time_constant == 0.0


@pytest.mark.parametrize(("plant", "key", "allowed"), [
    (PlantConfig(tyre_stiffness_scale=0.1), "plant.tyre_stiffness_scale",
     "cornering_stiffness_front = 1.6e+04 is outside: per unit static axle load"),
    (PlantConfig(yaw_inertia_scale=3.0), "plant.yaw_inertia_scale",
     "yaw_inertia / (mass cg_to_front_axle cg_to_rear_axle) in [0.5, 2.5] (now 3.15)"),
    (PlantConfig(mass_scale=0.3), "plant.mass_scale", "mass = 471.9 is outside"),
    (PlantConfig(mass_scale=2.9), "plant.mass_scale", "yaw_inertia = 2873 is outside"),
    (PlantConfig(mass_scale=0.35, tyre_stiffness_scale=0.5), "plant.mass_scale",
     "yaw_inertia = 2873 is outside"),
])
def test_an_implausible_plant_names_the_plant_key(
    plant: PlantConfig, key: str, allowed: str
) -> None:
    with pytest.raises(ParameterError) as caught:
        plant_params(VEHICLE, plant)
    assert caught.value.key == key
    assert caught.value.value == getattr(plant, key.removeprefix("plant."))
    assert allowed in str(caught.value)
    assert "\n" not in str(caught.value)


@settings(max_examples=100, deadline=None)
@given(tyre=st.floats(0.05, 3.0), mass=st.floats(0.05, 3.0), yaw=st.floats(0.05, 3.0))
def test_any_scales_give_the_scaled_vehicle_or_a_plant_key(
    tyre: float, mass: float, yaw: float
) -> None:
    config = PlantConfig(tyre_stiffness_scale=tyre, mass_scale=mass, yaw_inertia_scale=yaw)
    try:
        plant = plant_params(VEHICLE, config)
    except ParameterError as err:
        assert err.key in ("plant.tyre_stiffness_scale", "plant.mass_scale",
                           "plant.yaw_inertia_scale")
        return
    for name, factor in zip(SCALED, (mass, yaw, tyre, tyre), strict=True):
        assert getattr(plant, name) == pytest.approx(factor * getattr(VEHICLE, name))
