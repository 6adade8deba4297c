"""The vehicle's parameters and state (SI units), shared by the plant and the MPC's model.

Pure data: no solver, no simulator. :class:`VehicleParams` is the ``[vehicle]`` table of a
scenario file; :class:`VehicleState` the paper's xi (Eq. 42) plus the actuator outputs.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.config.fields import quantity, validate
from sumo_lc.errors import ParameterError
from sumo_lc.units import GRAVITY_MPS2

STATE_SIZE = 6
"""Length of the paper's state xi = [vy, vx, psi, r, Y, X] (Eq. 42)."""
PLANT_STATE_SIZE = 8
"""The paper's state followed by the actuator states [delta, a]."""

YAW_INERTIA_RATIO_RANGE = (0.5, 2.5)
"""Allowed dynamic index Iz / (m lf lr) [-]. It is about 1 for road vehicles (0.8-1.2 for
cars, Rajamani's sedan 1.05; up to about 2 for vehicles with long overhangs); far outside, the
yaw mode is unphysical and the MPC's model is ill-conditioned."""
WHEELBASE_RANGE_M = (1.5, 12.0)
"""Allowed wheelbase lf + lr [m]: a city car (about 2 m) to a rigid truck or bus."""
STIFFNESS_PER_LOAD_RANGE = (3.0, 40.0)
"""Allowed axle cornering stiffness per unit static axle load, C / Fz [1/rad]. Road tyres have
about 5-30 (Rajamani's sedan: 17.6 front, 25.3 rear); outside, a tyre is implausibly soft or
stiff for the load it carries."""


@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """A mid-size passenger car: the ``[vehicle]`` table of a scenario file.

    Sources: mass, yaw inertia, axle distances and cornering stiffnesses are the sedan of
    R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012, Ch. 3 (lateral
    control example: m = 1573 kg, Iz = 2873 kg m^2, lf = 1.1 m, lr = 1.58 m, 80 000 N/rad per
    tyre, i.e. 160 000 N/rad per axle). Friction: dry asphalt, peak mu 0.8-0.9 (J. Y. Wong,
    *Theory of Ground Vehicles*, 4th ed., 2008, Table 1.3). Actuator time constants and limits
    are engineering assumptions for an electric power steering position loop (bandwidth about
    3 Hz, road-wheel rate about 0.8 rad/s, i.e. 700 deg/s at the wheel with a 16:1 ratio) and
    for a powertrain / brake-by-wire acceleration loop.

    Plausibility, checked on construction beyond each field's range: the dynamic index
    Iz / (m lf lr) within :data:`YAW_INERTIA_RATIO_RANGE`, the wheelbase within
    :data:`WHEELBASE_RANGE_M`, and each axle's cornering stiffness per unit static load within
    :data:`STIFFNESS_PER_LOAD_RANGE`: a vehicle outside them is refused with a
    :class:`~sumo_lc.errors.ParameterError` rather than left to fail in the solver.
    """

    mass: float = quantity(
        1573.0, unit="kg", ge=500.0, le=40_000.0,
        doc="Total vehicle mass (a microcar to a loaded articulated truck)."
    )
    yaw_inertia: float = quantity(
        2873.0, unit="kg m^2", ge=50.0, le=2.0e6,
        doc="Yaw moment of inertia about the centre of mass; Iz / (m lf lr) must be in "
        "[0.5, 2.5].",
    )
    cg_to_front_axle: float = quantity(
        1.1, unit="m", ge=0.3, le=8.0,
        doc="Distance from the centre of mass to the front axle (lf); lf + lr in [1.5, 12].",
    )
    cg_to_rear_axle: float = quantity(
        1.58, unit="m", ge=0.3, le=8.0,
        doc="Distance from the centre of mass to the rear axle (lr); lf + lr in [1.5, 12].",
    )
    cornering_stiffness_front: float = quantity(
        160_000.0, unit="N/rad", gt=0.0, le=5.0e6,
        doc="Front-axle cornering stiffness (both tyres); per unit static front-axle load "
        "in [3, 40] 1/rad.",
    )
    cornering_stiffness_rear: float = quantity(
        160_000.0, unit="N/rad", gt=0.0, le=5.0e6,
        doc="Rear-axle cornering stiffness (both tyres); per unit static rear-axle load "
        "in [3, 40] 1/rad.",
    )
    friction: float = quantity(
        0.9, unit="-", gt=0.0, le=1.5, doc="Tyre-road peak friction coefficient mu."
    )
    steering_time_constant: float = quantity(
        0.05, unit="s", ge=0.0, le=1.0, doc="First-order lag of the steering actuator (0 = none)."
    )
    max_steering_angle: float = quantity(
        0.6, unit="rad", gt=0.0, le=1.2, doc="Largest road-wheel steering angle."
    )
    max_steering_rate: float = quantity(
        0.8, unit="rad/s", gt=0.0, le=5.0, doc="Largest road-wheel steering rate of the actuator."
    )
    accel_time_constant: float = quantity(
        0.2, unit="s", ge=0.0, le=2.0,
        doc="First-order lag of the longitudinal-acceleration loop.",
    )
    max_drive_accel: float = quantity(
        3.0, unit="m/s^2", gt=0.0, le=15.0, doc="Largest acceleration the powertrain delivers."
    )
    max_brake_decel: float = quantity(
        8.0, unit="m/s^2", gt=0.0, le=15.0,
        doc="Largest deceleration the brakes deliver (positive).",
    )
    min_slip_speed: float = quantity(
        1.0, unit="m/s", gt=0.0, le=10.0,
        doc="Floor on vx in the slip-angle formula (low-speed safety).",
    )

    def __post_init__(self) -> None:
        validate(self)
        self._check_plausible()

    def _check_plausible(self) -> None:
        """Refuse ratios no road vehicle has (see the class docstring)."""
        lo, hi = WHEELBASE_RANGE_M
        if not lo <= self.wheelbase_m <= hi:
            raise ParameterError(
                "cg_to_rear_axle", self.cg_to_rear_axle,
                f"cg_to_front_axle + cg_to_rear_axle (wheelbase, now {self.wheelbase_m:g} m) "
                f"in [{lo:g}, {hi:g}] m")
        lo, hi = YAW_INERTIA_RATIO_RANGE
        ratio = self.yaw_inertia_ratio
        if not lo <= ratio <= hi:
            m_lf_lr = self.mass * self.cg_to_front_axle * self.cg_to_rear_axle
            raise ParameterError(
                "yaw_inertia", self.yaw_inertia,
                f"yaw_inertia / (mass cg_to_front_axle cg_to_rear_axle) in [{lo:g}, {hi:g}] "
                f"(now {ratio:.3g}), i.e. [{lo * m_lf_lr:.4g}, {hi * m_lf_lr:.4g}] kg m^2 for "
                f"mass = {self.mass:g} kg")
        lo, hi = STIFFNESS_PER_LOAD_RANGE
        for key, stiffness, load in (
            ("cornering_stiffness_front", self.cornering_stiffness_front,
             self.front_axle_load_n),
            ("cornering_stiffness_rear", self.cornering_stiffness_rear, self.rear_axle_load_n),
        ):
            if not lo <= stiffness / load <= hi:
                raise ParameterError(
                    key, stiffness,
                    f"per unit static axle load ({load:.0f} N) in [{lo:g}, {hi:g}] 1/rad "
                    f"(now {stiffness / load:.3g}), i.e. [{lo * load:.4g}, {hi * load:.4g}] N/rad")

    @property
    def yaw_inertia_ratio(self) -> float:
        """The dynamic index Iz / (m lf lr) [-]; about 1 for road vehicles."""
        return self.yaw_inertia / (self.mass * self.cg_to_front_axle * self.cg_to_rear_axle)

    @property
    def wheelbase_m(self) -> float:
        """lf + lr [m]."""
        return self.cg_to_front_axle + self.cg_to_rear_axle

    @property
    def front_axle_load_n(self) -> float:
        """Static normal load on the front axle, m g lr / L [N]."""
        return self.mass * GRAVITY_MPS2 * self.cg_to_rear_axle / self.wheelbase_m

    @property
    def rear_axle_load_n(self) -> float:
        """Static normal load on the rear axle, m g lf / L [N]."""
        return self.mass * GRAVITY_MPS2 * self.cg_to_front_axle / self.wheelbase_m

    @property
    def understeer_gradient_rad_per_mps2(self) -> float:
        """K = m lr / (L Cf) - m lf / (L Cr) [rad / (m/s^2)]; positive means understeer."""
        m, big_l = self.mass, self.wheelbase_m
        return m * self.cg_to_rear_axle / (big_l * self.cornering_stiffness_front) - (
            m * self.cg_to_front_axle / (big_l * self.cornering_stiffness_rear)
        )


@dataclasses.dataclass(frozen=True)
class VehicleState:
    """One plant state: the paper's xi (Eq. 42) plus the actuator outputs.

    Velocities are in the body frame, positions and yaw in the frame of the reference
    (yaw counter-clockwise from +X).
    """

    vy_mps: float
    vx_mps: float
    yaw_rad: float
    yaw_rate_radps: float
    y_m: float
    x_m: float
    steering_rad: float = 0.0
    """Actual road-wheel steering angle (actuator output) [rad]."""
    accel_mps2: float = 0.0
    """Actual longitudinal acceleration delivered by the powertrain / brakes [m/s^2]."""

    @property
    def speed_mps(self) -> float:
        """Magnitude of the CoM velocity [m/s]."""
        return math.hypot(self.vx_mps, self.vy_mps)

    @property
    def course_rad(self) -> float:
        """Direction of the CoM velocity: yaw plus sideslip [rad]."""
        return self.yaw_rad + math.atan2(self.vy_mps, max(self.vx_mps, 1e-6))

    def to_array(self) -> np.ndarray:
        """[vy, vx, psi, r, Y, X, delta, a] (the paper's order, then the actuators)."""
        return np.array(self.as_tuple())

    def as_tuple(self) -> tuple[float, float, float, float, float, float, float, float]:
        """(vy, vx, psi, r, Y, X, delta, a) as Python floats (:meth:`to_array`'s order)."""
        return (float(self.vy_mps), float(self.vx_mps), float(self.yaw_rad),
                float(self.yaw_rate_radps), float(self.y_m), float(self.x_m),
                float(self.steering_rad), float(self.accel_mps2))

    @classmethod
    def from_array(cls, values: np.ndarray) -> VehicleState:
        """Inverse of :meth:`to_array`; a 6-vector (paper's xi) leaves the actuators at 0."""
        v = [float(x) for x in np.asarray(values, dtype=float).ravel()]
        if len(v) not in (STATE_SIZE, PLANT_STATE_SIZE):
            raise ValueError(f"a vehicle state has 6 or 8 entries, got {len(v)}")
        return cls(*v)

    @classmethod
    def straight(
        cls, speed_mps: float, x_m: float = 0.0, y_m: float = 0.0, yaw_rad: float = 0.0
    ) -> VehicleState:
        """Driving straight at ``speed_mps`` along ``yaw_rad``."""
        return cls(0.0, speed_mps, yaw_rad, 0.0, y_m, x_m)
