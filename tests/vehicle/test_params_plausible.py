"""Physically implausible vehicles are refused by validation, with documented ranges and
ratios (issue 13: ``vehicle.mass=1``, ``vehicle.yaw_inertia=0.01`` used to reach the QP)."""

from __future__ import annotations

import dataclasses

import pytest

from sumo_lc.config.scenario import available_scenarios, load_scenario
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.vehicle.params import (
    STIFFNESS_PER_LOAD_RANGE,
    WHEELBASE_RANGE_M,
    YAW_INERTIA_RATIO_RANGE,
    VehicleParams,
)

DEFAULT = VehicleParams()


def test_the_default_sedan_is_well_inside_every_range() -> None:
    assert DEFAULT.yaw_inertia_ratio == pytest.approx(1.051, abs=1e-3)  # Rajamani's sedan
    assert DEFAULT.cornering_stiffness_front / DEFAULT.front_axle_load_n == pytest.approx(
        17.6, abs=0.1)
    assert DEFAULT.cornering_stiffness_rear / DEFAULT.rear_axle_load_n == pytest.approx(
        25.3, abs=0.1)
    assert WHEELBASE_RANGE_M[0] < DEFAULT.wheelbase_m < WHEELBASE_RANGE_M[1]


@pytest.mark.parametrize(("changes", "key", "allowed"), [
    ({"mass": 1.0}, "mass", "[500, 40000] kg"),
    ({"mass": 1.0, "yaw_inertia": 0.01}, "mass", "[500, 40000] kg"),
    ({"mass": 50_000.0}, "mass", "[500, 40000] kg"),
    ({"yaw_inertia": 0.01}, "yaw_inertia", "[50, 2e+06] kg m^2"),
    ({"yaw_inertia": 300.0}, "yaw_inertia", "in [0.5, 2.5] (now 0.11)"),
    ({"yaw_inertia": 9000.0}, "yaw_inertia", "in [0.5, 2.5] (now 3.29)"),
    ({"cg_to_front_axle": 0.1}, "cg_to_front_axle", "[0.3, 8] m"),
    ({"cg_to_front_axle": 0.6, "cg_to_rear_axle": 0.6}, "cg_to_rear_axle",
     "(wheelbase, now 1.2 m) in [1.5, 12] m"),
    ({"cornering_stiffness_front": 10_000.0}, "cornering_stiffness_front",
     "per unit static axle load (9094 N) in [3, 40] 1/rad (now 1.1)"),
    ({"cornering_stiffness_rear": 400_000.0}, "cornering_stiffness_rear", "(now 63.2)"),
    ({"steering_time_constant": 5.0}, "steering_time_constant", "[0, 1] s"),
    ({"max_brake_decel": 30.0}, "max_brake_decel", "(0, 15] m/s^2"),
])
def test_implausible_vehicles_are_refused_naming_the_key_and_the_range(
    changes: dict[str, float], key: str, allowed: str
) -> None:
    with pytest.raises(ParameterError) as caught:
        dataclasses.replace(DEFAULT, **changes)
    assert caught.value.key == key
    assert allowed in caught.value.allowed, caught.value.allowed


def test_the_ratio_ranges_are_what_the_class_documents() -> None:
    assert YAW_INERTIA_RATIO_RANGE == (0.5, 2.5)
    assert WHEELBASE_RANGE_M == (1.5, 12.0)
    assert STIFFNESS_PER_LOAD_RANGE == (3.0, 40.0)
    doc = VehicleParams.__doc__ or ""
    for name in ("YAW_INERTIA_RATIO_RANGE", "WHEELBASE_RANGE_M", "STIFFNESS_PER_LOAD_RANGE"):
        assert name in doc


def test_a_plausible_heavy_vehicle_is_accepted() -> None:
    """A 2-axle rigid truck: 12 t, lf 2.4 m, lr 2.6 m, Iz about m lf lr."""
    truck = VehicleParams(mass=12_000.0, yaw_inertia=75_000.0, cg_to_front_axle=2.4,
                          cg_to_rear_axle=2.6, cornering_stiffness_front=600_000.0,
                          cornering_stiffness_rear=900_000.0)
    assert 0.9 < truck.yaw_inertia_ratio < 1.1


def test_the_scenario_loader_names_the_key(tmp_path) -> None:
    with pytest.raises(ScenarioError, match=r"vehicle\.mass = 1: expected a number in "
                                            r"\[500, 40000\] kg"):
        load_scenario("case1_72kmh", ["vehicle.mass=1", "vehicle.yaw_inertia=0.01"])


def test_every_shipped_scenario_has_a_plausible_vehicle() -> None:
    for name in available_scenarios():
        load_scenario(name)  # raises if not
