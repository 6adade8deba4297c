"""The plant: a nonlinear single-track (bicycle) vehicle with Fiala tyres and lagged actuators.

This is the stand-in for the paper's CarSim plant (docs/METHOD.md, "Tracking by MPC"). Its state is
the paper's xi = [vy, vx, psi, r, Y, X] (Eq. 42: lateral and longitudinal velocity in the body
frame, yaw, yaw rate, global position), followed by the two actuator states, the road-wheel
steering angle delta and the longitudinal acceleration a the powertrain / brakes ask of the
tyres:

    m (vx' - vy r) = Fx - Fyf sin(delta),   Fx = Fxf + Fxr = m clip(a, -mu g, mu g)
    m (vy' + vx r) = Fyf cos(delta) + Fyr
    Iz r'          = lf Fyf cos(delta) - lr Fyr
    X' = vx cos(psi) - vy sin(psi),   Y' = vx sin(psi) + vy cos(psi)
    delta' = clip((delta_cmd - delta) / tau_delta, -rate_max, rate_max)
    a'     = (clip(a_cmd, -brake_max, drive_max) - a) / tau_a

Tyres, per axle (Fz the static axle load: no load transfer). The longitudinal force m a, which
a low-level powertrain / brake controller is assumed to deliver against rolling and air
resistance, is split between the axles in proportion to their static loads (Fxf = m a lr / L,
Fxr = m a lf / L) and each axle's share is clipped to +-mu Fz: the road transmits at most
mu g of acceleration or braking whatever the actuator asks (``a`` stays the actuator's output,
as its sensor measures it). The lateral force follows the Fiala brush model (Pacejka 2012,
Sec. 3.2.2), linear with the cornering stiffness at small slip and saturating at the capacity
the longitudinal force leaves on the friction circle, sqrt((mu Fz)^2 - Fx_axle^2): the
"derated" Fiala model of Kritayakirana & Gerdes (Int. J. Vehicle Autonomous Systems 10(4),
2012) and Hindiyeh & Gerdes (J. Dyn. Sys., Meas., Control 136(5), 2014), with the
longitudinal force served first. Each axle's force thus stays within mu Fz; with a = 0 the
model is the pure-slip Fiala tyre.

Brakes: mu is the PEAK of the tyre's mu-slip curve; a locked (fully sliding) tyre transmits
the lower sliding friction, :data:`SLIDING_FRICTION_SHARE` of it (Wong, "Theory of Ground
Vehicles", 4th ed., 2008, Table 1.3, peak / sliding adhesion: dry asphalt 0.8-0.9 / 0.75, wet
asphalt 0.5-0.7 / 0.45-0.6, packed snow 0.2 / 0.15, ice 0.1 / 0.07: sliding at 70-90 % of
peak). Without ABS a braking demand beyond mu g locks the wheels: the tyres slide, transmit
:data:`SLIDING_FRICTION_SHARE` mu g of braking and no lateral force (the car no longer
steers). With ABS (``abs_brakes``, the default) the slip controller keeps the wheels rolling
near the peak of the mu-slip curve: the braking the tyres transmit is held at
:data:`ABS_BRAKE_SHARE` of mu g when more is asked (ABS cycles the slip around the peak; its
mean braking is commonly put at 90-95 % of the peak, the low end taken here), which leaves
sqrt(1 - 0.9^2) = 44 % of each axle's lateral capacity for steering (the reason ABS exists:
steerability while braking, with a shorter stop than locked wheels: Bosch Automotive
Handbook, 10th ed., 2018, "Antilock braking system"; Rajamani 2012, Sec. 6.2, a slip
controller holding the slip at the peak). An optional
constant side force at the CoM and yaw moment (``side_force_n``, ``yaw_moment_nm``: a steady
crosswind, a road's cross slope) act on the body. Fx acts along the body axis (as the
actuator's force, not rotated with the front wheels). Slip angles are taken in each wheel's frame,
``alpha = atan2(-v_lateral, max(v_longitudinal, min_slip_speed))`` (equal to
``delta - atan((vy + lf r) / vx)`` for small angles): finite at standstill, and zero there
whatever the steering angle. Integration is classical RK4 on sub-steps of the control period,
in plain Python floats (faster than numpy for eight scalars), the derivative a closure over
the vehicle's constants (:func:`_derivative`; the plant's cost is in docs/results/cosim.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.params import VehicleParams, VehicleState

ABS_BRAKE_SHARE = 0.9
"""Share of the peak friction limit mu g that the ABS holds the braking at when the driver
(the MPC) asks for more [-]: the slip controller cycles the slip around the peak of the
mu-slip curve (90-95 % of the peak on average; the low end), where the tyre still has
lateral force (44 % of its capacity on the friction circle)."""
SLIDING_FRICTION_SHARE = 0.8
"""Sliding (locked-wheel) friction as a share of the peak friction mu [-] (Wong 2008,
Table 1.3: 0.7-0.9; see the module docstring)."""


def fiala_lateral_force(
    slip_rad: float, cornering_stiffness: float, friction: float, normal_load: float
) -> float:
    """Fiala brush-model lateral force [N] of an axle (Pacejka 2012, Sec. 3.2.2).

    ``Fy = C z - C^2 |z| z / (3 mu Fz) + C^3 z^3 / (27 mu^2 Fz^2)`` with ``z = tan(alpha)``
    below the full-sliding slip ``tan(alpha_sl) = 3 mu Fz / C``, and ``mu Fz sign(alpha)``
    beyond: slope ``C`` at zero slip, smooth saturation at exactly ``mu Fz``.
    """
    return _fiala(slip_rad, cornering_stiffness, friction * normal_load)


def friction_circle_lateral_capacity(
    longitudinal_force: float, friction: float, normal_load: float
) -> float:
    """Lateral force [N] an axle can still transmit while it transmits ``longitudinal_force``.

    ``sqrt((mu Fz)^2 - Fx^2)``, zero once ``|Fx|`` reaches ``mu Fz``: the friction circle
    that derates the Fiala tyre's saturation in the plant (Kritayakirana & Gerdes 2012;
    Hindiyeh & Gerdes 2014).
    """
    limit = friction * normal_load
    return math.sqrt(max(limit * limit - longitudinal_force * longitudinal_force, 0.0))


def linear_bicycle_yaw_rate_gain(params: VehicleParams, speed: float) -> float:
    """Steady-state yaw-rate gain r / delta = v / (L + K v^2) of the linear bicycle [1/s].

    K is :attr:`VehicleParams.understeer_gradient_rad_per_mps2` (Rajamani 2012, Sec. 3.5).
    """
    return speed / (params.wheelbase_m + params.understeer_gradient_rad_per_mps2 * speed**2)


class VehiclePlant:
    """The simulated vehicle: holds its state, advances it by one control period per step.

    ``plant.step(steering_cmd_rad, accel_cmd_mps2)`` integrates ``dt_s`` seconds in
    ``substeps`` RK4 steps with the commands held; ``plant.state`` is the current
    :class:`VehicleState`. The plant is the only mutable object of the closed loop.
    """

    def __init__(
        self,
        params: VehicleParams,
        state: VehicleState,
        dt_s: float = 0.02,
        substeps: int = 4,
        *,
        abs_brakes: bool = True,
        side_force_n: float = 0.0,
        yaw_moment_nm: float = 0.0,
    ) -> None:
        """``abs_brakes``: the brakes have ABS (see the module docstring); ``side_force_n``
        [N, to the left] and ``yaw_moment_nm`` [N m, counter-clockwise]: constant external
        loads on the body."""
        if dt_s <= 0.0 or substeps < 1:
            raise ValueError("dt_s must be > 0 and substeps >= 1")
        self.params = params
        self.abs_brakes = bool(abs_brakes)
        self._side_accel = float(side_force_n) / params.mass
        self._yaw_accel = float(yaw_moment_nm) / params.yaw_inertia
        self.dt_s = float(dt_s)
        self.substeps = int(substeps)
        self._x = list(state.as_tuple())
        p = params
        self._c = (
            p.mass,
            p.yaw_inertia,
            p.cg_to_front_axle,
            p.cg_to_rear_axle,
            p.cornering_stiffness_front,
            p.cornering_stiffness_rear,
            p.friction * p.front_axle_load_n,
            p.friction * p.rear_axle_load_n,
            p.steering_time_constant,
            p.max_steering_angle,
            p.max_steering_rate,
            p.accel_time_constant,
            p.min_slip_speed,
            p.friction * GRAVITY_MPS2,
            1.0 / (p.friction * GRAVITY_MPS2) ** 2,
            (ABS_BRAKE_SHARE if abs_brakes else 1.0) * p.friction * GRAVITY_MPS2,
            SLIDING_FRICTION_SHARE * p.friction * GRAVITY_MPS2,
        )
        self._front_share = p.cg_to_rear_axle / p.wheelbase_m
        self._rhs = _derivative(self._c, self._side_accel, self._yaw_accel)

    @property
    def state(self) -> VehicleState:
        """The current state."""
        return VehicleState(*self._x)

    @property
    def external_accelerations(self) -> tuple[float, float]:
        """The external loads as accelerations: (side force / m [m/s^2], yaw moment / Iz
        [rad/s^2])."""
        return self._side_accel, self._yaw_accel

    def __getstate__(self) -> dict[str, object]:
        state = dict(self.__dict__)
        del state["_rhs"]  # a closure: made again from the constants
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._rhs = _derivative(self._c, self._side_accel, self._yaw_accel)

    def reset(self, state: VehicleState) -> None:
        """Put the vehicle in ``state``."""
        self._x = list(state.as_tuple())

    def derivative(self, steering_cmd_rad: float, accel_cmd_mps2: float) -> np.ndarray:
        """d/dt of [vy, vx, psi, r, Y, X, delta, a] at the current state (for tests, logs)."""
        cmd = self._clip_commands(steering_cmd_rad, accel_cmd_mps2)
        return np.array(self._f(self._x, *cmd))

    def body_accelerations(self) -> tuple[float, float]:
        """(ax, ay): body-frame CoM acceleration, vx' - vy r and vy' + vx r [m/s^2]."""
        vy, vx, _, r, *_ = self._x
        d = self._f(self._x, self._x[6], self._x[7])
        return d[1] - vy * r, d[0] + vx * r

    def lateral_axle_forces(self) -> tuple[float, float]:
        """(Fyf, Fyr): front and rear lateral axle forces at the current state [N]."""
        return self._forces(self._x, self._tyre_accel(self._x[7])[1])

    def longitudinal_axle_forces(self) -> tuple[float, float]:
        """(Fxf, Fxr): front and rear longitudinal axle forces at the current state [N]: the
        actuator's ``m a`` split by static axle load, each within ``mu Fz``."""
        fx = self._c[0] * self._tyre_accel(self._x[7])[0]
        return fx * self._front_share, fx * (1.0 - self._front_share)

    def step(self, steering_cmd_rad: float, accel_cmd_mps2: float) -> VehicleState:
        """Advance one control period with the commands held; return the new state."""
        ds, da = self._clip_commands(steering_cmd_rad, accel_cmd_mps2)
        h = self.dt_s / self.substeps
        rhs = self._rhs
        vy, vx, psi, r, y, x, delta, acc = self._x
        if self._c[8] == 0.0:  # no steering lag: the angle follows the command, rate-limited
            step_max = self._c[10] * self.dt_s
            delta += min(max(ds - delta, -step_max), step_max)
        if self._c[11] == 0.0:  # no acceleration lag
            acc = da
        half, sixth = 0.5 * h, h / 6.0
        # classical RK4 entry by entry: x + h/6 (k1 + 2 k2 + 2 k3 + k4); the derivative does
        # not depend on the position (Y, X), which is only integrated
        for _ in range(self.substeps):
            a0, a1, a2, a3, a4, a5, a6, a7 = rhs(vy, vx, psi, r, delta, acc, ds, da)
            b0, b1, b2, b3, b4, b5, b6, b7 = rhs(vy + half * a0, vx + half * a1,
                                                 psi + half * a2, r + half * a3,
                                                 delta + half * a6, acc + half * a7, ds, da)
            c0, c1, c2, c3, c4, c5, c6, c7 = rhs(vy + half * b0, vx + half * b1,
                                                 psi + half * b2, r + half * b3,
                                                 delta + half * b6, acc + half * b7, ds, da)
            d0, d1, d2, d3, d4, d5, d6, d7 = rhs(vy + h * c0, vx + h * c1, psi + h * c2,
                                                 r + h * c3, delta + h * c6, acc + h * c7,
                                                 ds, da)
            vy += sixth * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            vx += sixth * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            psi += sixth * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
            r += sixth * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            y += sixth * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
            x += sixth * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
            delta += sixth * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
            acc += sixth * (a7 + 2.0 * b7 + 2.0 * c7 + d7)
            if vx < 0.0:  # brakes hold the car; no reversing
                vx = 0.0
        limit = self._c[9]
        delta = min(max(delta, -limit), limit)
        self._x = [vy, vx, psi, r, y, x, delta, acc]
        return VehicleState(vy, vx, psi, r, y, x, delta, acc)

    def _clip_commands(self, steering: float, accel: float) -> tuple[float, float]:
        p = self.params
        s = min(max(float(steering), -p.max_steering_angle), p.max_steering_angle)
        a = min(max(float(accel), -p.max_brake_decel), p.max_drive_accel)
        return s, a

    def _tyre_accel(self, accel: float) -> tuple[float, float]:
        """(the acceleration the tyres transmit of the actuator's ``accel``, the share of the
        axles' friction limit left for lateral force): within mu g, rolling, the share
        sqrt(1 - (a / mu g)^2) of the friction circle (both axles' shares reach mu Fz
        together, the split being by static load); braking beyond mu g locks the wheels
        without ABS (:data:`SLIDING_FRICTION_SHARE` mu g, no lateral force); with ABS braking
        is held at :data:`ABS_BRAKE_SHARE` mu g."""
        grip, inv_grip2, brake, sliding = self._c[13], self._c[14], self._c[15], self._c[16]
        if accel > grip:
            return grip, 0.0
        if accel < -brake:
            if brake >= grip:  # no ABS: the wheels lock and slide
                return -sliding, 0.0
            accel = -brake
        u2 = accel * accel * inv_grip2
        return accel, (math.sqrt(1.0 - u2) if u2 < 1.0 else 0.0)

    def _forces(self, x: list[float], derate: float) -> tuple[float, float]:
        """(Fyf, Fyr) [N] at ``x`` with ``derate`` of each axle's friction limit left."""
        vy, vx, _, r = x[0], x[1], x[2], x[3]
        delta = x[6]
        _, _, lf, lr, cf, cr, muf, mur, *_ = self._c
        floor = self._c[12]
        vyf = vy + lf * r
        cd, sd = math.cos(delta), math.sin(delta)
        # slip in the wheel frame: zero at rest whatever the steering angle
        alpha_f = math.atan2(vx * sd - vyf * cd, max(vx * cd + vyf * sd, floor))
        alpha_r = math.atan2(lr * r - vy, max(vx, floor))
        return _fiala(alpha_f, cf, muf * derate), _fiala(alpha_r, cr, mur * derate)

    def _f(self, x: list[float], steer_cmd: float, accel_cmd: float) -> list[float]:
        """d/dt of the state (the module docstring's equations)."""
        return list(self._rhs(x[0], x[1], x[2], x[3], x[6], x[7], steer_cmd, accel_cmd))

    def set_loads(self, side_force_n: float, yaw_moment_nm: float) -> None:
        """Change the constant external loads on the body (see the constructor)."""
        self._side_accel = float(side_force_n) / self.params.mass
        self._yaw_accel = float(yaw_moment_nm) / self.params.yaw_inertia
        self._rhs = _derivative(self._c, self._side_accel, self._yaw_accel)


def _derivative(c: tuple[float, ...], side_accel: float,
                yaw_accel: float) -> Callable[..., tuple[float, ...]]:
    """d/dt of [vy, vx, psi, r, Y, X, delta, a] as a function of (vy, vx, psi, r, delta, a,
    steering command, acceleration command), the vehicle's constants ``c`` and the external
    loads bound once (the module docstring's equations; :meth:`VehiclePlant._forces`,
    :meth:`VehiclePlant._tyre_accel` and :func:`_fiala` inlined, the same operations in the
    same order)."""
    m, iz, lf, lr, cf, cr, muf, mur, tau_s, _, rate_max, tau_a, floor = c[:13]
    grip, inv_grip2, brake, sliding = c[13], c[14], c[15], c[16]
    locks = brake >= grip  # no ABS: braking beyond the grip locks the wheels
    cf2, cf3, cr2, cr3 = cf * cf, cf**3, cr * cr, cr**3
    cos, sin, atan2, tan, sqrt, copysign = (math.cos, math.sin, math.atan2, math.tan,
                                            math.sqrt, math.copysign)

    def rhs(vy: float, vx: float, psi: float, r: float, delta: float, acc: float,
            steer_cmd: float, accel_cmd: float) -> tuple[float, ...]:
        if acc > grip:
            tyre_accel, derate = grip, 0.0
        elif acc < -brake and locks:
            tyre_accel, derate = -sliding, 0.0
        else:
            tyre_accel = -brake if acc < -brake else acc
            u2 = tyre_accel * tyre_accel * inv_grip2
            derate = sqrt(1.0 - u2) if u2 < 1.0 else 0.0
        vyf = vy + lf * r
        cd, sd = cos(delta), sin(delta)
        z = tan(atan2(vx * sd - vyf * cd, max(vx * cd + vyf * sd, floor)))
        limit = muf * derate
        if abs(z) >= 3.0 * limit / cf:
            fyf = copysign(limit, z)
        else:
            fyf = cf * z - cf2 * abs(z) * z / (3.0 * limit) + cf3 * z**3 / (27.0 * limit * limit)
        z = tan(atan2(lr * r - vy, max(vx, floor)))
        limit = mur * derate
        if abs(z) >= 3.0 * limit / cr:
            fyr = copysign(limit, z)
        else:
            fyr = cr * z - cr2 * abs(z) * z / (3.0 * limit) + cr3 * z**3 / (27.0 * limit * limit)
        dvx = tyre_accel - fyf * sd / m + vy * r
        if vx <= 0.0 and dvx < 0.0:
            dvx = 0.0
        dvy = (fyf * cd + fyr) / m - vx * r + side_accel
        dr = (lf * fyf * cd - lr * fyr) / iz + yaw_accel
        cp, sp = cos(psi), sin(psi)
        ddelta = (steer_cmd - delta) / tau_s if tau_s > 0.0 else 0.0
        ddelta = min(max(ddelta, -rate_max), rate_max)
        dacc = (accel_cmd - acc) / tau_a if tau_a > 0.0 else 0.0
        return dvy, dvx, r, dr, vx * sp + vy * cp, vx * cp - vy * sp, ddelta, dacc

    return rhs


def _fiala(alpha: float, c: float, limit: float) -> float:
    z = math.tan(alpha)
    z_sl = 3.0 * limit / c
    if abs(z) >= z_sl:
        return math.copysign(limit, z)
    return c * z - c * c * abs(z) * z / (3.0 * limit) + c**3 * z**3 / (27.0 * limit * limit)
