"""Friction-aware limits of the MPC: braking, driving and slip bounds within what the road gives.

The MPC's command bounds (``controller.min_accel`` / ``max_accel``) and its soft slip-angle
bound (``max_slip_angle``, Eq. 44-45) are written for a dry road. On a slippery one they ask
more than the tyres can give: braking at 6 m/s^2 on mu 0.5 (4.9 m/s^2 at most) spends every
axle's friction circle on braking and leaves no lateral force to steer with. The MPC
therefore bounds its commands by the friction mu of the vehicle it is given:

* acceleration within +-:data:`~sumo_lc.vehicle.plant.ABS_BRAKE_SHARE` mu g, the braking an
  ABS holds near the peak of the mu-slip curve, which leaves 44 % of the lateral capacity for
  steering (:mod:`sumo_lc.vehicle.plant`);
* each axle's slip angle within :data:`SLIP_SHARE` of the angle at which the Fiala tyre slides
  entirely, atan(3 mu Fz / C) (Pacejka 2012, Sec. 3.2.2): where the linear tyre of the MPC's
  model is still close to the real one (at half that slip the Fiala force is 83 % of C alpha).

The friction is the ``[vehicle]``'s (``controller.friction_source = "model"``, what the MPC
believes) or the road's ``plant.friction`` (``"road"``: the study says the controller knows
the road; :func:`controller_vehicle`). On the nominal dry vehicle (mu 0.9) neither bound
moves: 7.9 m/s^2 > 6, and 0.053 rad > 0.04 on the rear axle.
"""

from __future__ import annotations

import dataclasses
import math

from sumo_lc.control.config import MpcConfig
from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.mismatch import NOMINAL, PlantConfig
from sumo_lc.vehicle.params import VehicleParams
from sumo_lc.vehicle.plant import ABS_BRAKE_SHARE

SLIP_SHARE = 0.5
"""Share of the full-sliding slip angle atan(3 mu Fz / C) the soft slip bound allows [-]."""


def friction_slip_limit_rad(vehicle: VehicleParams) -> float:
    """:data:`SLIP_SHARE` of the smaller full-sliding slip angle of the two axles [rad]."""
    return SLIP_SHARE * min(
        math.atan(3.0 * vehicle.friction * vehicle.front_axle_load_n
                  / vehicle.cornering_stiffness_front),
        math.atan(3.0 * vehicle.friction * vehicle.rear_axle_load_n
                  / vehicle.cornering_stiffness_rear))


def friction_limited(config: MpcConfig, vehicle: VehicleParams) -> MpcConfig:
    """``config`` with ``min_accel``, ``max_accel`` and ``max_slip_angle`` within the
    friction of ``vehicle`` (see the module docstring); ``config`` itself when none moves."""
    grip = ABS_BRAKE_SHARE * vehicle.friction * GRAVITY_MPS2
    min_accel = max(config.min_accel, -grip)
    max_accel = min(config.max_accel, grip)
    max_slip = min(config.max_slip_angle, friction_slip_limit_rad(vehicle))
    if (min_accel, max_accel, max_slip) == (config.min_accel, config.max_accel,
                                            config.max_slip_angle):
        return config
    return dataclasses.replace(config, min_accel=min_accel, max_accel=max_accel,
                               max_slip_angle=max_slip)


def controller_vehicle(vehicle: VehicleParams, plant: PlantConfig,
                       config: MpcConfig) -> VehicleParams:
    """The vehicle the MPC is built on: ``vehicle`` (the nominal), with the road's friction
    ``plant.friction`` when ``config.friction_source`` is ``"road"`` and the plant's road is
    not the nominal one."""
    if config.friction_source == "road" and plant.friction != NOMINAL:
        return dataclasses.replace(vehicle, friction=plant.friction)
    return vehicle
