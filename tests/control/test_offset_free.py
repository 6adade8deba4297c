"""Offset-free tracking: a constant side force on the plant leaves no steady tracking error.

The plant drives straight at 20 m/s against a constant side force at its centre of mass (a
steady crosswind). The closed form (:func:`~sumo_lc.control.disturbance.
steady_side_force_response`): holding its line, the car crabs with vy = F lf v / (L Cr) and
the steering delta = vy / v - F lr / (L Cf); the observer's lateral disturbance is F / m. With
``offset_free`` the MPC finds that steady state (no lateral error); without it, the error
stays.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sumo_lc
from sumo_lc.cli.track import track_on_plant
from sumo_lc.control.config import MpcConfig
from sumo_lc.control.disturbance import DisturbanceObserver, steady_side_force_response
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import advance, initial_state_on, reference_errors
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant

VEHICLE = VehicleParams()
SPEED_MPS = 20.0
SIDE_FORCE_N = 800.0
"""0.5 m/s^2 on the car: a strong crosswind."""
DURATION_S = 8.0


def _straight(duration_s: float = DURATION_S + 2.0) -> Trajectory:
    t = np.arange(0.0, duration_s, 0.01)
    zero = np.zeros_like(t)
    return Trajectory(time_s=t, x_m=SPEED_MPS * t, y_m=zero, heading_rad=zero,
                      curvature_1pm=zero, speed_mps=np.full_like(t, SPEED_MPS), ax_mps2=zero,
                      ay_mps2=zero)


def _drive(offset_free: bool) -> tuple[MpcController, VehiclePlant, list[float]]:
    reference = _straight()
    mpc = MpcController(MpcConfig(offset_free=offset_free), VEHICLE)
    plant = VehiclePlant(VEHICLE, initial_state_on(reference), dt_s=0.02,
                         side_force_n=SIDE_FORCE_N)
    errors = []
    for k in range(round(DURATION_S / 0.02)):
        sample = advance(plant, mpc, reference, 0.02 * k)
        errors.append(reference_errors(sample.next_state, reference.at(0.02 * (k + 1)))[0])
    return mpc, plant, errors


@pytest.fixture(scope="module")
def runs() -> dict[bool, tuple[MpcController, VehiclePlant, list[float]]]:
    return {flag: _drive(flag) for flag in (True, False)}


def test_a_constant_side_force_leaves_no_steady_error(runs) -> None:
    mpc, plant, errors = runs[True]
    assert max(abs(e) for e in errors[-50:]) < 1e-3  # the last second: within a millimetre
    vy, delta = steady_side_force_response(
        VEHICLE.cornering_stiffness_front, VEHICLE.cornering_stiffness_rear,
        VEHICLE.cg_to_front_axle, VEHICLE.cg_to_rear_axle, SIDE_FORCE_N, SPEED_MPS)
    state = plant.state
    # the closed form is the linear tyre; the plant's Fiala tyre is 2-3 % softer at this slip
    assert state.vy_mps == pytest.approx(vy, rel=0.05)
    assert state.steering_rad == pytest.approx(delta, rel=0.05)
    assert state.yaw_rate_radps == pytest.approx(0.0, abs=1e-4)
    d_vy, d_r = mpc.disturbance_estimate
    assert d_vy == pytest.approx(SIDE_FORCE_N / VEHICLE.mass, rel=0.05)
    assert abs(d_r) < 0.05 * abs(d_vy)


def test_without_the_observer_the_error_stays(runs) -> None:
    _, _, with_observer = runs[True]
    mpc, _, errors = runs[False]
    steady = np.mean(errors[-50:])
    assert abs(steady) > 0.01  # more than a centimetre off its line, to the force's side
    assert steady > 0
    assert abs(steady) > 20 * max(abs(e) for e in with_observer[-50:])
    assert mpc.disturbance_estimate == (0.0, 0.0)


@pytest.mark.slow
def test_on_the_nominal_plant_the_observer_learns_nothing() -> None:
    """Plant = model (the nominal vehicle, Fiala tyres): the observer predicts with that
    plant, so d stays 0 while the car swerves back onto its line from 0.5 m off, and the
    offset-free MPC drives it as the plain MPC does (the augmented QP with d = 0)."""
    reference = _straight(3.0)
    paths = {}
    for flag in (True, False):
        mpc = MpcController(MpcConfig(offset_free=flag), VEHICLE)
        start = dataclasses.replace(initial_state_on(reference), y_m=0.5)
        plant = VehiclePlant(VEHICLE, start, dt_s=0.02)
        ys, ds = [], []
        for k in range(100):
            ys.append(advance(plant, mpc, reference, 0.02 * k).next_state.y_m)
            ds.append(max(map(abs, mpc.disturbance_estimate)))
        paths[flag] = np.array(ys)
        assert max(ds) < 1e-9
    assert abs(paths[True][-1]) < 0.05  # it did swerve back
    assert np.max(np.abs(paths[True] - paths[False])) < 1e-5


@pytest.mark.slow
@pytest.mark.parametrize("case", ["case1_72kmh", "case2_36kmh"])
def test_with_the_plant_the_model_the_paper_cases_do_not_move(case: str) -> None:
    """Plant = model (nominal tyres and mass, Fiala tyres): the observer predicts with that
    plant and learns d = 0, so the paper's cases track as with the plain MPC (measured: case
    1 0.145 / 0.325 cm RMS / max in both, case 2 0.039 / 0.160)."""
    scenario = sumo_lc.load_scenario(case)
    on = track_on_plant(scenario)
    off = track_on_plant(scenario.with_overrides(("controller.offset_free=false",)))
    for mode in on:
        k_on, k_off = on[mode].result.kpis, off[mode].result.kpis
        assert abs(k_on.rms_lateral_error_m - k_off.rms_lateral_error_m) < 1e-5
        assert abs(k_on.max_lateral_error_m - k_off.max_lateral_error_m) < 1e-5
        assert k_on.max_lateral_error_m < 0.005


def test_the_observer_of_the_plant_itself_learns_exactly_nothing() -> None:
    """The premise of the loop giving the MPC d = 0 without running its observer
    (``PlantActuation``): when ``reproduces`` holds, the estimate is exactly 0 over a swerve
    and a hard stop on exact measurements; a plant it does not reproduce is told apart."""
    observer = DisturbanceObserver(VEHICLE, 0.1, 0.02)
    plant = VehiclePlant(VEHICLE, VehicleState.straight(20.0), dt_s=0.02)
    assert observer.reproduces(plant)
    previous = None
    for k in range(150):
        command = (0.05 * np.sin(0.1 * k), -8.0 if k > 100 else 1.0)
        assert observer.update(plant.state, previous) == (0.0, 0.0)
        plant.step(*command)
        previous = command
    others = [VehiclePlant(VEHICLE, VehicleState.straight(20.0), dt_s=0.01),
              VehiclePlant(VEHICLE, VehicleState.straight(20.0), dt_s=0.02, substeps=2),
              VehiclePlant(VEHICLE, VehicleState.straight(20.0), dt_s=0.02, abs_brakes=False),
              VehiclePlant(VEHICLE, VehicleState.straight(20.0), dt_s=0.02, side_force_n=50.0),
              VehiclePlant(dataclasses.replace(VEHICLE, mass=VEHICLE.mass * 1.2),
                           VehicleState.straight(20.0), dt_s=0.02)]
    assert not any(observer.reproduces(p) for p in others)
