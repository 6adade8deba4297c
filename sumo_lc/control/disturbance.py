"""Offset-free tracking: the MPC's model augmented with a lateral disturbance, and its observer.

The MPC's internal model (the linear-tyre bicycle of :mod:`sumo_lc.control.mpc`) is not the
plant: on a plant with softer tyres or more mass it believes the car turns more than it does,
and nothing in a plain MPC learns the difference, so the tracking error follows the lateral
acceleration. The remedy of offset-free MPC (Muske & Badgwell, J. Process Control 12, 2002;
Pannocchia & Rawlings, AIChE J. 49(2), 2003; Maeder, Borrelli & Morari, Automatica 45(10),
2009) is an augmented model with a disturbance d the observer estimates from the measured
response and the prediction holds constant over the horizon:

    vy' = (model's vy') + d_vy,     r' = (model's r') + d_r,     d' = 0

d = [d_vy (m/s^2), d_r (rad/s^2)] is the plant's lateral and yaw acceleration that the model
does not explain (a side force per unit mass and a yaw moment per unit inertia). Two
disturbances for the two measured lateral states (vy and r, exact: an IMU's) make the
augmented system observable and, at a constant disturbance, the MPC's steady state the
plant's: a constant model error leaves no steady tracking error (Pannocchia & Rawlings,
Prop. 3). The states themselves are measured, so the observer needs no state correction:
each period it predicts the state from the previous measured state, the command applied
since and the current d on the NOMINAL PLANT model F (the vehicle the MPC is built on, with
its Fiala tyres: :class:`~sumo_lc.vehicle.plant.VehiclePlant`), and integrates the
prediction error of vy and r,

    d(k) = d(k-1) + (x_meas(k) - F(x_meas(k-1), u(k-1), d(k-1)))_[vy, r] / tau_d,

a first-order filter of the disturbance that would have explained the last period exactly
(one period of d changes vy by d dt: the observed disturbance is d + error / dt, and
d += (dt / tau_d) (observed - d)). ``tau_d`` (``controller.disturbance_time_constant``) is
the observer's time constant: short enough to follow the disturbance of a lane change (the
lateral acceleration changes sign within about 1-2 s), long enough to average the
measurement noise. The estimate is bounded by :data:`MAX_LATERAL_DISTURBANCE_MPS2` and
:data:`MAX_YAW_DISTURBANCE_RADPS2` (a measurement glitch cannot steer the car off).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import casadi as ca

from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant

DISTURBANCE_SIZE = 2
"""Entries of the disturbance state [d_vy, d_r] appended to the MPC's model state."""
MAX_LATERAL_DISTURBANCE_MPS2 = 4.0
"""Largest |d_vy| the observer reports [m/s^2]: about the lateral acceleration of a lane
change on a dry road, far above what a plausible model error leaves unexplained."""
MAX_YAW_DISTURBANCE_RADPS2 = 4.0
"""Largest |d_r| the observer reports [rad/s^2]."""
_VY, _R = 0, 3
"""Indices of vy and r in the model state [vy, vx, psi, r, Y, X, ...] (Eq. 42)."""


def with_disturbance(rhs: list[ca.SX], disturbance: ca.SX) -> list[ca.SX]:
    """The right-hand side [vy', vx', psi', r', Y', X', ...] of the MPC's model with the
    disturbance [d_vy, d_r] added to vy' and r', and d' = 0 appended."""
    out = list(rhs)
    out[_VY] = out[_VY] + disturbance[0]
    out[_R] = out[_R] + disturbance[1]
    return [*out, 0.0 * disturbance[0], 0.0 * disturbance[1]]


class DisturbanceObserver:
    """Estimates the disturbance d from the measured states, on the nominal plant model.

    The observer predicts each period with :class:`~sumo_lc.vehicle.plant.VehiclePlant` on
    ``vehicle`` (the vehicle the MPC is built on: Fiala tyres, friction circle, lagged
    actuators, ABS), the current d acting as a side force m d_vy and a yaw moment Iz d_r.
    When the plant is that vehicle the prediction is exact and d stays 0: the observer
    learns only what the nominal vehicle does not explain (softer tyres, more mass, a
    slippery road, a crosswind), and the MPC is the plain MPC on the nominal plant. The
    linear tyre of the MPC's own prediction is the same in both. Call :meth:`update` once per
    period with the measured state and the command applied over the previous period;
    :meth:`reset` starts a new run (d = 0).
    """

    def __init__(self, vehicle: VehicleParams, time_constant_s: float, dt_s: float) -> None:
        if time_constant_s < dt_s or dt_s <= 0.0:
            raise ValueError("the time constant must be at least one period dt_s > 0")
        self.vehicle = vehicle
        self.dt_s = float(dt_s)
        self._gain = 1.0 / float(time_constant_s)
        # the nominal plant every prediction runs on (reset to the state predicted from)
        self._model = VehiclePlant(vehicle, VehicleState.straight(0.0), dt_s=self.dt_s)
        self._loads = (0.0, 0.0)
        self.reset()

    def reproduces(self, plant: VehiclePlant) -> bool:
        """Whether this observer's prediction is ``plant``'s own step, bit for bit: the plant
        is the observer's vehicle with its period, sub-steps and brakes, and no external load.
        Then, on exact measurements of that plant, the prediction error is exactly 0 every
        period and the estimate stays exactly 0: running the observer changes nothing."""
        model = self._model
        return (plant.params == model.params and plant.dt_s == model.dt_s
                and plant.substeps == model.substeps and plant.abs_brakes == model.abs_brakes
                and plant.external_accelerations == (0.0, 0.0))

    def reset(self) -> None:
        """Forget the previous measurement; d = 0."""
        self._d = (0.0, 0.0)
        self._previous: VehicleState | None = None

    @property
    def estimate(self) -> tuple[float, float]:
        """The current estimate (d_vy [m/s^2], d_r [rad/s^2])."""
        return self._d

    def predict(self, state: VehicleState, commands: Iterable[tuple[float, float]],
                disturbance: tuple[float, float] | None = None) -> VehicleState:
        """``state`` advanced one period per command (steering [rad], acceleration [m/s^2];
        oldest first) on the nominal plant with ``disturbance`` (default the estimate) acting;
        ``state`` itself when there is none."""
        d_vy, d_r = self._d if disturbance is None else disturbance
        model, moved = self._model, False
        for steering_rad, accel_mps2 in commands:
            if not moved:
                model.reset(state)
                loads = (d_vy * self.vehicle.mass, d_r * self.vehicle.yaw_inertia)
                if loads != self._loads:
                    model.set_loads(*loads)
                    self._loads = loads
                moved = True
            model.step(steering_rad, accel_mps2)
        return model.state if moved else state

    def update(self, state: VehicleState,
               applied: tuple[float, float] | None) -> tuple[float, float]:
        """The estimate after the measurement ``state`` taken one period after the previous
        one, ``applied`` (steering [rad], acceleration [m/s^2]) the command held in between
        (None: none was, e.g. the first step). A non-finite state keeps the estimate and is
        not remembered."""
        if not all(map(math.isfinite, state.as_tuple())):
            return self._d
        if self._previous is not None and applied is not None:
            predicted = self.predict(self._previous, (applied,))
            error_vy = state.vy_mps - predicted.vy_mps
            error_r = state.yaw_rate_radps - predicted.yaw_rate_radps
            if math.isfinite(error_vy) and math.isfinite(error_r):
                gain = self._gain
                self._d = (
                    float(min(max(self._d[0] + gain * error_vy,
                                  -MAX_LATERAL_DISTURBANCE_MPS2),
                              MAX_LATERAL_DISTURBANCE_MPS2)),
                    float(min(max(self._d[1] + gain * error_r, -MAX_YAW_DISTURBANCE_RADPS2),
                              MAX_YAW_DISTURBANCE_RADPS2)))
        self._previous = state
        return self._d


def steady_side_force_response(cornering_stiffness_front: float,
                               cornering_stiffness_rear: float, cg_to_front_m: float,
                               cg_to_rear_m: float, side_force_n: float,
                               speed_mps: float) -> tuple[float, float]:
    """(vy [m/s], front steering [rad]) of the linear bicycle driving straight (r = 0) at
    ``speed_mps`` against a constant side force at the CoM (positive to the left): the axle
    forces cancel the force and its moment, Fyf = -F lr / L, Fyr = -F lf / L, with
    Fyr = Cr (-vy / vx) and Fyf = Cf (delta - vy / vx) (small angles). The car crabs: it holds
    its line with a sideslip and a steering angle, the steady state offset-free tracking must
    find (Rajamani 2012, Sec. 3.5, with the force as an input)."""
    wheelbase = cg_to_front_m + cg_to_rear_m
    vy = side_force_n * cg_to_front_m * speed_mps / (wheelbase * cornering_stiffness_rear)
    delta = math.atan(vy / speed_mps) - side_force_n * cg_to_rear_m / (
        wheelbase * cornering_stiffness_front)
    return vy, delta
