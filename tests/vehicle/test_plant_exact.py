"""The plant's unrolled RK4 step gives the same floats, bit for bit, as the textbook form of
the module docstring's equations (the per-entry loops over the state, written out here as the
oracle)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import SLIDING_FRICTION_SHARE, VehiclePlant, fiala_lateral_force

PARAMS = VehicleParams()


def _derivative(plant: VehiclePlant, x: list[float], steer: float, accel: float) -> list[float]:
    """The module docstring's right-hand side, term by term through the public tyre model."""
    p = plant.params
    vy, vx, psi, r, _, _, delta, acc = x
    grip, brake = p.friction * GRAVITY_MPS2, plant._c[15]
    locks = brake >= grip  # without ABS
    if acc > grip:
        tyre, derate = grip, 0.0
    elif acc < -brake and locks:  # locked wheels slide: no lateral force
        tyre, derate = -SLIDING_FRICTION_SHARE * p.friction * GRAVITY_MPS2, 0.0
    else:
        tyre = max(acc, -brake)
        u2 = tyre * tyre * plant._c[14]
        derate = math.sqrt(1.0 - u2) if u2 < 1.0 else 0.0
    floor = p.min_slip_speed
    vyf = vy + p.cg_to_front_axle * r
    cd, sd = math.cos(delta), math.sin(delta)
    alpha_f = math.atan2(vx * sd - vyf * cd, max(vx * cd + vyf * sd, floor))
    alpha_r = math.atan2(p.cg_to_rear_axle * r - vy, max(vx, floor))
    fyf = fiala_lateral_force(alpha_f, p.cornering_stiffness_front, 1.0,
                              plant._c[6] * derate)
    fyr = fiala_lateral_force(alpha_r, p.cornering_stiffness_rear, 1.0, plant._c[7] * derate)
    m, iz = p.mass, p.yaw_inertia
    dvx = tyre - fyf * sd / m + vy * r
    if vx <= 0.0 and dvx < 0.0:
        dvx = 0.0
    dvy = (fyf * cd + fyr) / m - vx * r + plant._side_accel
    dr = (p.cg_to_front_axle * fyf * cd - p.cg_to_rear_axle * fyr) / iz + plant._yaw_accel
    tau_s, tau_a, rate = p.steering_time_constant, p.accel_time_constant, p.max_steering_rate
    ddelta = (steer - delta) / tau_s if tau_s > 0.0 else 0.0
    ddelta = min(max(ddelta, -rate), rate)
    dacc = (accel - acc) / tau_a if tau_a > 0.0 else 0.0
    return [dvy, dvx, r, dr, vx * math.sin(psi) + vy * math.cos(psi),
            vx * math.cos(psi) - vy * math.sin(psi), ddelta, dacc]


def _step(plant: VehiclePlant, x: list[float], steer: float, accel: float) -> list[float]:
    """Classical RK4 over the plant's sub-steps, the per-entry loops written out."""
    p = plant.params
    ds = min(max(steer, -p.max_steering_angle), p.max_steering_angle)
    da = min(max(accel, -p.max_brake_decel), p.max_drive_accel)
    h = plant.dt_s / plant.substeps
    for _ in range(plant.substeps):
        k1 = _derivative(plant, x, ds, da)
        k2 = _derivative(plant, [xi + 0.5 * h * ki for xi, ki in zip(x, k1, strict=True)], ds, da)
        k3 = _derivative(plant, [xi + 0.5 * h * ki for xi, ki in zip(x, k2, strict=True)], ds, da)
        k4 = _derivative(plant, [xi + h * ki for xi, ki in zip(x, k3, strict=True)], ds, da)
        x = [xi + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
             for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)]
        if x[1] < 0.0:
            x[1] = 0.0
    x[6] = min(max(x[6], -p.max_steering_angle), p.max_steering_angle)
    return x


@settings(max_examples=40)
@given(speed=st.floats(0.0, 40.0), vy=st.floats(-2.0, 2.0), r=st.floats(-0.6, 0.6),
       delta=st.floats(-0.3, 0.3), acc=st.floats(-12.0, 4.0),
       steer=st.floats(-0.6, 0.6), accel=st.floats(-15.0, 6.0), abs_brakes=st.booleans())
def test_the_step_is_the_textbook_rk4_bit_for_bit(speed: float, vy: float, r: float,
                                                   delta: float, acc: float, steer: float,
                                                   accel: float, abs_brakes: bool) -> None:
    state = VehicleState(vy, speed, 0.3, r, 1.0, 5.0, delta, acc)
    plant = VehiclePlant(PARAMS, state, abs_brakes=abs_brakes, side_force_n=150.0)
    x = [float(v) for v in state.to_array()]
    for _ in range(3):
        x = _step(plant, x, steer, accel)
        assert list(plant.step(steer, accel).to_array()) == x
