"""The plant's departures from the nominal vehicle: the ``[plant]`` table of a scenario file.

The MPC's prediction model is built on the nominal vehicle (``[vehicle]``); the simulated
plant is that vehicle changed by these factors and settings, so that a robustness study can
make the model wrong on purpose (tyres softer than the model believes, a heavier car, a slower
steering actuator, a slippery road). Every default is the nominal vehicle: the plant then
differs from the model only by its nonlinear (Fiala, friction-limited) tyres and its ABS.
Pure data.
"""

from __future__ import annotations

import dataclasses

from sumo_lc.config.fields import flag, quantity, validate
from sumo_lc.errors import ParameterError
from sumo_lc.vehicle.params import VehicleParams

NOMINAL = -1.0
"""The value of :attr:`PlantConfig.steering_lag` and :attr:`PlantConfig.friction` that means
"the nominal vehicle's" (``vehicle.steering_time_constant``, ``vehicle.friction``)."""


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """How the simulated plant differs from the MPC's nominal vehicle: ``[plant]``."""

    tyre_stiffness_scale: float = quantity(
        1.0, unit="-", gt=0.0, le=3.0,
        doc="Factor on both axles' cornering stiffness of the plant (the MPC keeps the "
            "nominal); 0.7 = tyres 30 % softer than the model believes.")
    mass_scale: float = quantity(
        1.0, unit="-", gt=0.0, le=3.0,
        doc="Factor on the plant's mass (load): axle loads and the force a given "
            "acceleration needs scale with it.")
    yaw_inertia_scale: float = quantity(
        1.0, unit="-", gt=0.0, le=3.0, doc="Factor on the plant's yaw moment of inertia.")
    steering_lag: float = quantity(
        NOMINAL, unit="s", ge=-1.0, le=1.0,
        doc="First-order time constant of the plant's steering actuator; -1: the nominal "
            "vehicle.steering_time_constant.")
    friction: float = quantity(
        NOMINAL, unit="-", ge=-1.0, le=1.5,
        doc="Tyre-road peak friction of the plant (the road: 0.3 wet ice to snow, 0.5 wet, "
            "0.85 dry); -1: the nominal vehicle.friction.")
    abs_brakes: bool = flag(
        True, doc="The plant's brakes have ABS: braking beyond 0.9 mu g is held there, the "
                  "wheels keep rolling and 44 % of the lateral grip is left for steering; "
                  "false: beyond mu g the wheels lock, slide at 0.8 mu g and the car does not "
                  "steer while they do.")

    def __post_init__(self) -> None:
        validate(self)
        for key in ("steering_lag", "friction"):
            value = getattr(self, key)
            if value != NOMINAL and value <= 0.0 and not (key == "steering_lag" and value == 0):
                raise ParameterError(
                    key, value, "-1 (nominal) or a positive number" if key == "friction"
                    else "-1 (nominal), 0 (no lag) or a positive number of seconds")

    @property
    def is_nominal(self) -> bool:
        """True when the plant is the nominal vehicle."""
        return self == PlantConfig()


def plant_params(vehicle: VehicleParams, plant: PlantConfig) -> VehicleParams:
    """The plant's parameters: the nominal ``vehicle`` changed by ``plant``.

    A combination that makes an implausible vehicle (see :class:`VehicleParams`) is refused
    with a :class:`~sumo_lc.errors.ParameterError` whose key is the dotted ``[plant]`` key that
    moved the offending quantity (``plant.tyre_stiffness_scale`` for a cornering stiffness per
    unit load, ``plant.yaw_inertia_scale`` for the dynamic index, else ``plant.mass_scale``):
    the check spans two sections, so no loader adds the section to the key.
    """
    if plant.is_nominal:
        return vehicle
    changes = {
        "mass": vehicle.mass * plant.mass_scale,
        "yaw_inertia": vehicle.yaw_inertia * plant.yaw_inertia_scale,
        "cornering_stiffness_front":
            vehicle.cornering_stiffness_front * plant.tyre_stiffness_scale,
        "cornering_stiffness_rear":
            vehicle.cornering_stiffness_rear * plant.tyre_stiffness_scale,
    }
    if plant.steering_lag != NOMINAL:
        changes["steering_time_constant"] = plant.steering_lag
    if plant.friction != NOMINAL:
        changes["friction"] = plant.friction
    try:
        return dataclasses.replace(vehicle, **changes)
    except ParameterError as err:
        key = _culprit(plant, err.key)
        raise ParameterError(
            f"plant.{key}", getattr(plant, key),
            f"scales that leave the plant a plausible vehicle (with mass_scale = "
            f"{plant.mass_scale:g}, tyre_stiffness_scale = {plant.tyre_stiffness_scale:g}, "
            f"yaw_inertia_scale = {plant.yaw_inertia_scale:g} the plant's {err.key} = "
            f"{err.value:.4g} is outside: {err.allowed})") from None


def _culprit(plant: PlantConfig, vehicle_key: str) -> str:
    """The ``[plant]`` scale to blame for the plant's implausible ``vehicle_key``."""
    if vehicle_key.startswith("cornering_stiffness") and plant.tyre_stiffness_scale != 1.0:
        return "tyre_stiffness_scale"
    if vehicle_key == "yaw_inertia" and plant.yaw_inertia_scale != 1.0:
        return "yaw_inertia_scale"
    return "mass_scale"
