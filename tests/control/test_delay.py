"""Latency compensation (sumo_lc.control.delay): exact on a plant equal to the model, the
identity without latency, invisible to the solver caches, refused where it has no effect, and
a case-1 run in real SUMO that completes at a latency that times out uncompensated.

Measured (``sumo-lc run --no-figures``, perception.latency_steps = N): case1_72kmh times out
uncompensated from N = 4 on (lateral error RMS 2.3 / 4.2 cm at N = 4 / 5) and completes
compensated at every N <= 5 with the RMS of N = 0, 0.16 cm (max 0.33 cm).
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import PerceptionConfig
from sumo_lc.control.config import MpcConfig
from sumo_lc.control.delay import (
    REPLAY_FADE_MPS2,
    DelayCompensator,
    extrapolated,
    replay,
    replay_share,
)
from sumo_lc.control.disturbance import (
    MAX_LATERAL_DISTURBANCE_MPS2,
    MAX_YAW_DISTURBANCE_RADPS2,
    DisturbanceObserver,
)
from sumo_lc.control.mpc import data_key, solver_key
from sumo_lc.controllers.interface import EgoBody, Surroundings
from sumo_lc.controllers.registry import resolve
from sumo_lc.cosim.sensors import Sensors
from sumo_lc.errors import ScenarioError
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant

VEHICLE = VehicleParams()
STEP_S = 0.02
EGO = EgoBody(x_m=0.0, y_m=0.0, yaw_rad=0.0, speed_mps=20.0, length_m=4.8, width_m=1.9,
              cg_to_front_m=1.3)
NOBODY = Surroundings(None, None, None, None)

commands = st.lists(st.tuples(st.floats(-0.08, 0.08), st.floats(-6.0, 2.5)), max_size=20)


@settings(max_examples=40, deadline=None)
@given(latency=st.integers(0, 6), applied=commands, speed=st.floats(3.0, 35.0))
def test_on_the_nominal_plant_the_prediction_is_the_true_state(
        latency: int, applied: list[tuple[float, float]], speed: float) -> None:
    """Exact sensors ``latency`` periods late, the plant the model: replaying the commands
    applied since the measurement on the same model gives the state now, every period."""
    plant = VehiclePlant(VEHICLE, VehicleState(0.05, speed, 0.01, 0.02, 0.3, 10.0, 0.01, 0.4),
                         dt_s=STEP_S)
    sensors = Sensors(PerceptionConfig(latency_steps=latency), 0, STEP_S)
    compensator = DelayCompensator(VEHICLE, STEP_S, latency)
    for k, (steering, accel) in enumerate([*applied, (0.0, 0.0)]):
        measured = sensors.sense(EGO, NOBODY, plant.state, time_s=k * STEP_S).plant
        predicted = compensator.predict(measured)
        assert predicted.to_array() == pytest.approx(plant.state.to_array(), abs=1e-9)
        plant.step(steering, accel)
        compensator.record(steering, accel)


def test_without_latency_the_prediction_is_the_measurement() -> None:
    compensator = DelayCompensator(VEHICLE, STEP_S, 0)
    state = VehicleState.straight(20.0, 5.0)
    for _ in range(3):
        compensator.record(0.05, 1.0)
        assert compensator.predict(state) is state
    assert replay(VEHICLE, STEP_S, state, []) is state
    assert compensator.latency_s == 0.0


def test_reset_forgets_the_commands() -> None:
    compensator = DelayCompensator(VEHICLE, STEP_S, 3)
    state = VehicleState.straight(20.0)
    compensator.record(0.05, 1.0)
    assert compensator.predict(state) != state
    compensator.reset()
    assert compensator.predict(state) is state


def test_the_flag_shares_the_solver_and_the_controller() -> None:
    """Neither QP function reads the flag: one cache entry, one ControllerCache MPC."""
    on, off = MpcConfig(), MpcConfig(latency_compensation=False)
    assert solver_key(on, VEHICLE) == solver_key(off, VEHICLE)
    assert data_key(on, VEHICLE) == data_key(off, VEHICLE)
    assert on == off and hash(on) == hash(off)
    assert dataclasses.replace(on, weight_lateral=101.0) != on


def test_turning_it_off_without_latency_is_refused(load_case) -> None:
    with pytest.raises(ScenarioError, match=r"controller.latency_compensation = false has no "
                       r"effect with perception.latency_steps = 0"):
        resolve(load_case("case1_72kmh", "controller.latency_compensation=false"), None)
    resolve(load_case("case1_72kmh", "controller.latency_compensation=false",
                      "perception.latency_steps=1"), None)
    # a resolved scenario file writes every key: the default, given, stays accepted
    resolve(load_case("case1_72kmh", "controller.latency_compensation=true"), None)


@pytest.mark.slow
def test_case_1_at_five_periods_of_latency_completes_compensated(run_case) -> None:
    run = run_case("case1_72kmh", "perception.latency_steps=5", "simulation.fcd=false")
    k = run.kpis
    assert k.outcome == "completed"
    assert k.rms_lateral_error_m < 0.005 and k.max_lateral_error_m < 0.01


@pytest.mark.slow
def test_case_1_at_five_periods_of_latency_fails_uncompensated(run_case) -> None:
    """0.1 s of latency without compensation: the ego never settles in the target lane; it
    swings until it leaves the road, with or without the disturbance observer."""
    for offset_free in ("false", "true"):
        run = run_case("case1_72kmh", "perception.latency_steps=5",
                       "controller.latency_compensation=false", "simulation.fcd=false",
                       f"controller.offset_free={offset_free}")
        assert run.kpis.outcome == "off_road"


def _observer(vehicle: VehicleParams = VEHICLE) -> DisturbanceObserver:
    return DisturbanceObserver(vehicle, 0.1, STEP_S)


@settings(max_examples=20, deadline=None)
@given(latency=st.integers(1, 6), applied=commands, speed=st.floats(3.0, 35.0))
def test_with_the_observer_on_the_nominal_plant_d_stays_zero_and_the_prediction_exact(
        latency: int, applied: list[tuple[float, float]], speed: float) -> None:
    """The observer on the late reports predicts with the nominal plant: when the plant is
    that vehicle it explains every report exactly, d = 0, and the replay is the true state."""
    plant = VehiclePlant(VEHICLE, VehicleState(0.05, speed, 0.01, 0.02, 0.3, 10.0, 0.01, 0.4),
                         dt_s=STEP_S)
    sensors = Sensors(PerceptionConfig(latency_steps=latency), 0, STEP_S)
    compensator = DelayCompensator(VEHICLE, STEP_S, latency, _observer())
    for k, (steering, accel) in enumerate([*applied, (0.0, 0.0)]):
        measured = sensors.sense(EGO, NOBODY, plant.state, time_s=k * STEP_S).plant
        predicted = compensator.predict(measured)
        assert compensator.disturbance == pytest.approx((0.0, 0.0), abs=1e-9)
        assert predicted.to_array() == pytest.approx(plant.state.to_array(), abs=1e-9)
        plant.step(steering, accel)
        compensator.record(steering, accel)


def test_a_constant_side_force_is_learnt_from_the_late_reports_and_replayed() -> None:
    """Closed form: against a constant side force F on the plant, the observer on the
    reports 5 periods late converges to d_vy = F / m, d_r = 0 (the plant is the nominal
    vehicle plus F), and the replay with that d is the true state now; without the
    observer the prediction misses F's push over the latency (about a millimetre)."""
    force_n, latency = 400.0, 5
    start = VehicleState(0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    plant = VehiclePlant(VEHICLE, start, dt_s=STEP_S, side_force_n=force_n)
    sensors = Sensors(PerceptionConfig(latency_steps=latency), 0, STEP_S)
    with_d = DelayCompensator(VEHICLE, STEP_S, latency, _observer())
    without = DelayCompensator(VEHICLE, STEP_S, latency)
    for k in range(100):  # 2 s, 20 observer time constants
        measured = sensors.sense(EGO, NOBODY, plant.state, time_s=k * STEP_S).plant
        predicted, plain, truth = with_d.predict(measured), without.predict(measured), plant.state
        steering = 0.002 * math.sin(k / 10.0)  # the plant keeps moving
        plant.step(steering, 0.0)
        with_d.record(steering, 0.0)
        without.record(steering, 0.0)
    d_vy, d_r = with_d.disturbance or (math.nan, math.nan)
    assert d_vy == pytest.approx(force_n / VEHICLE.mass, rel=1e-6)
    assert d_r == pytest.approx(0.0, abs=1e-6)
    assert predicted.to_array() == pytest.approx(truth.to_array(), abs=1e-7)
    assert abs(plain.y_m - truth.y_m) > 5e-4


def test_the_replay_share_fades_between_its_bounds() -> None:
    lo, hi = REPLAY_FADE_MPS2
    assert replay_share(0.0) == replay_share(-lo) == 1.0
    assert replay_share(hi) == replay_share(-2 * hi) == 0.0
    assert replay_share(0.5 * (lo + hi)) == pytest.approx(0.5)


def test_a_ramping_side_force_is_seen_now_as_without_latency() -> None:
    """Against a side force that grows at a constant rate F' (a lane change's model error
    ramping up) the observer lags it by its time constant tau_d; on reports N = 5 periods
    late its estimate lags N dt more. Extrapolated with its rate over the latency, the
    disturbance the compensator gives the MPC is, once the observer has settled, the one the
    same observer finds without latency (the latency's share of the lag is gone). The replay
    then misses, per period, F' (tau_d - dt) dt / m of vy instead of F' (tau_d + i dt) dt / m
    (i = 0 .. N-1) with the estimate held: a vy error smaller by the factor
    N (tau_d - dt) / (N tau_d + N (N - 1) dt / 2) = 0.57 (to first order: the tyres' answer
    to the error over 0.1 s is left out)."""
    rate_n_per_s, latency, tau_s = 2000.0, 5, 0.1
    state = VehicleState(0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    sensors = Sensors(PerceptionConfig(latency_steps=latency), 0, STEP_S)
    observer = _observer()
    late = DelayCompensator(VEHICLE, STEP_S, latency, observer)
    now = _observer()  # the same observer on the state now
    for k in range(80):
        measured = sensors.sense(EGO, NOBODY, state, time_s=k * STEP_S).plant
        predicted = late.predict(measured)
        now.update(state, None if k == 0 else (0.0, 0.0))
        if k >= 60:  # the observer settled (0.8^55 of its start left)
            assert late.disturbance == pytest.approx(now.estimate, abs=1e-4)
        force_n = rate_n_per_s * k * STEP_S
        truth = state
        state = VehiclePlant(VEHICLE, state, dt_s=STEP_S, side_force_n=force_n).step(0.0, 0.0)
        late.record(0.0, 0.0)
    held = observer.predict(measured, [(0.0, 0.0)] * latency)  # the estimate held
    d_now = late.disturbance or (math.nan, math.nan)
    ramp_mps3 = rate_n_per_s / VEHICLE.mass
    lag_s = (rate_n_per_s * 79 * STEP_S / VEHICLE.mass - d_now[0]) / ramp_mps3
    assert tau_s - STEP_S < lag_s < tau_s + STEP_S  # tau_d, as without latency
    assert (d_now[0] - observer.estimate[0]) / ramp_mps3 == pytest.approx(latency * STEP_S,
                                                                          rel=1e-3)
    factor = latency * (tau_s - STEP_S) / (latency * tau_s
                                           + latency * (latency - 1) / 2 * STEP_S)
    assert abs(predicted.vy_mps - truth.vy_mps) == pytest.approx(
        factor * abs(held.vy_mps - truth.vy_mps), rel=0.03)
    assert abs(predicted.vy_mps - truth.vy_mps) > 1e-3  # the filter's own lag remains


def test_the_extrapolation_is_linear_and_bounded() -> None:
    assert extrapolated((1.0, -0.2), (0.9, -0.1), 0) == (1.0, -0.2)
    assert extrapolated((1.0, -0.2), (0.9, -0.1), 5) == pytest.approx((1.5, -0.7))
    assert extrapolated((3.9, -3.9), (3.0, -3.0), 5) == (MAX_LATERAL_DISTURBANCE_MPS2,
                                                         -MAX_YAW_DISTURBANCE_RADPS2)


@pytest.mark.slow
def test_the_tightest_paper_case_on_the_worst_wet_plant_tracks_within_the_goal_when_late(
        run_case) -> None:
    """The robustness sweep's hardest wet row: ``case3_gap25`` on the worst plant (tyres
    0.7, mass 1.2) on mu 0.5 with 5 periods of latency tracks within the issue's 3 / 6 cm
    RMS / max (measured 1.7 / 5.1 cm; the max comes at 0.9 s, while the model error ramps
    up, where the extrapolation of the late estimate matters)."""
    run = run_case("case3_gap25", "plant.friction=0.5", "plant.tyre_stiffness_scale=0.7",
                   "plant.mass_scale=1.2", "perception.latency_steps=5", "simulation.fcd=false")
    k = run.kpis
    assert k.outcome == "completed"
    assert k.rms_lateral_error_m < 0.03 and k.max_lateral_error_m < 0.06
