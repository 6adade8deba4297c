"""The MPC: configuration, the internal model's frames, single steps, fallbacks."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from _references import case

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import (
    ControlOutput,
    MpcController,
    QpStatus,
    SolveStatus,
    model_state_size,
    steady_state_steering_rad,
    symbolic_problem,
)
from sumo_lc.control.tracking import initial_state_on
from sumo_lc.errors import ParameterError
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState

VEHICLE = VehicleParams()
CONFIG = MpcConfig()


@pytest.fixture(scope="module")
def controller() -> MpcController:
    return MpcController(CONFIG, VEHICLE)


def straight(speed: float, y_m: float = 0.0, duration_s: float = 10.0) -> Trajectory:
    t = np.array([0.0, duration_s])
    zeros = np.zeros(2)
    return Trajectory(t, speed * t, np.full(2, y_m), zeros, zeros, np.full(2, speed), zeros, zeros)


def test_config_defaults_are_the_papers_horizons() -> None:
    assert CONFIG.prediction_horizon == 20
    assert CONFIG.control_horizon == 5
    assert CONFIG.sample_time == pytest.approx(0.02)
    assert CONFIG.max_steering_increment_rad == pytest.approx(CONFIG.max_steering_rate * 0.02)


def test_config_validation() -> None:
    with pytest.raises(ParameterError, match="control_horizon"):
        MpcConfig(prediction_horizon=4, control_horizon=5)
    with pytest.raises(ParameterError, match="prediction_horizon"):
        MpcConfig(prediction_horizon=2.5)
    with pytest.raises(ParameterError, match="qp_solver"):
        MpcConfig(qp_solver="cplex")
    assert isinstance(MpcConfig(weight_lateral=10).weight_lateral, float)


def test_internal_model_on_a_consistent_reference_has_zero_errors() -> None:
    """Straight at 20 m/s along a straight 20 m/s reference: every residual is zero."""
    pb = symbolic_problem(CONFIG, VEHICLE)
    f = ca.Function("r", [pb.x0, pb.u_prev, pb.ref, pb.du], [pb.residuals, pb.slips])
    times = CONFIG.sample_time * np.arange(1, CONFIG.prediction_horizon + 1)
    psi = math.radians(30.0)
    ref = np.vstack(
        [
            20 * times * math.cos(psi),
            20 * times * math.sin(psi),
            np.full_like(times, psi),
            np.full_like(times, 20.0),
        ]
    )
    x0 = np.zeros(model_state_size(CONFIG))  # no disturbance (offset_free)
    x0[:8] = VehicleState.straight(20.0, yaw_rad=psi).to_array()
    res, slips = f(x0, np.zeros(2), ref, np.zeros(2 * CONFIG.control_horizon))
    assert np.max(np.abs(np.asarray(res))) < 1e-3
    assert np.max(np.abs(np.asarray(slips))) < 1e-12


def test_step_on_the_reference_is_ok_and_bounded(controller: MpcController) -> None:
    ref = case("20mps_constant")
    controller.reset()
    out = controller.step(initial_state_on(ref), ref, 0.0)
    assert isinstance(out, ControlOutput)
    assert out.status is SolveStatus.OK and not out.fallback and out.fallback_count == 0
    assert abs(out.steering_rad) <= CONFIG.max_steering_increment_rad + 1e-9
    assert abs(out.accel_mps2) <= CONFIG.max_accel_increment_mps2 + 1e-9
    assert out.solve_time_s > 0.0


def test_straight_reference_on_path_gives_no_steering(controller: MpcController) -> None:
    controller.reset()
    ref = straight(15.0)
    for k in range(5):
        out = controller.step(VehicleState.straight(15.0, x_m=15.0 * 0.02 * k), ref, 0.02 * k)
        assert abs(out.steering_rad) < 1e-6 and abs(out.accel_mps2) < 1e-6


@pytest.mark.parametrize("offset", [-1.0, 1.0])
def test_reference_to_the_left_steers_left(controller: MpcController, offset: float) -> None:
    controller.reset()
    out = controller.step(VehicleState.straight(15.0), straight(15.0, y_m=offset), 0.0)
    assert math.copysign(1.0, out.steering_rad) == offset
    controller.reset()
    out = controller.step(VehicleState.straight(15.0 - offset), straight(15.0), 0.0)
    assert math.copysign(1.0, out.accel_mps2) == offset  # slower than the reference: speeds up


def test_same_inputs_same_commands() -> None:
    ref = case("10mps_variable")
    state = dataclasses.replace(initial_state_on(ref), y_m=0.2)
    runs = []
    for _ in range(2):
        ctrl = MpcController(CONFIG, VEHICLE)
        outs = [ctrl.step(state, ref, 0.02 * k) for k in range(5)]
        runs.append([(o.steering_rad, o.accel_mps2, o.status) for o in outs])
    assert runs[0] == runs[1]


def test_solver_failure_falls_back_shifted_then_follows_the_curvature(
        controller: MpcController) -> None:
    ref = case("20mps_constant")
    controller.reset()
    good = dataclasses.replace(initial_state_on(ref), y_m=0.3)
    previous = None
    for k in range(3):
        previous = controller.step(good, ref, 0.02 * k)
    broken = dataclasses.replace(good, vy_mps=float("nan"))  # a measurement glitch
    statuses = []
    for k in range(3, 3 + CONFIG.control_horizon + 60):
        out = controller.step(broken, ref, 0.02 * k)
        statuses.append(out.status)
        assert abs(out.steering_rad - previous.steering_rad) <= (
            CONFIG.max_steering_increment_rad + 1e-9
        )
        assert abs(out.accel_mps2 - previous.accel_mps2) <= CONFIG.max_accel_increment_mps2 + 1e-9
        assert CONFIG.min_accel <= out.accel_mps2 <= CONFIG.max_accel
        previous = out
    n_shift = CONFIG.control_horizon - 1
    assert statuses[:n_shift] == [SolveStatus.SHIFTED] * n_shift
    assert set(statuses[n_shift:]) == {SolveStatus.FOLLOW_CURVATURE}
    assert out.fallback and out.fallback_count == len(statuses)
    assert out.qp_status is QpStatus.NOT_RUN  # a NaN state: no QP is set up
    # mid-lane-change: the steady-state steering of the reference's curvature there (at the
    # reference's speed: the measured one is NaN), not 0
    kappa, speed = ref.columns_at(0.02 * k, ("curvature_1pm", "speed_mps"))[:, 0]
    target = steady_state_steering_rad(VEHICLE, kappa, speed)
    assert abs(target) > 1e-3
    assert out.steering_rad == pytest.approx(target, rel=1e-12)
    assert out.accel_mps2 == pytest.approx(-CONFIG.safe_stop_decel)
    assert controller.qp_status_counts[QpStatus.NOT_RUN] == len(statuses)
    recovered = controller.step(good, ref, 2.0)
    assert recovered.status is SolveStatus.OK and recovered.fallback_count == len(statuses)
    assert recovered.qp_status is QpStatus.SOLVED


def test_standstill_and_zero_state_do_not_crash(controller: MpcController) -> None:
    controller.reset()
    ref = case("10mps_constant")
    out = controller.step(VehicleState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), ref, 0.0)
    assert math.isfinite(out.steering_rad) and math.isfinite(out.accel_mps2)
    assert out.status is SolveStatus.OK
    assert out.accel_mps2 > 0.0  # far behind a 10 m/s reference: accelerate


def test_heading_is_unwrapped_against_the_state(controller: MpcController) -> None:
    """A vehicle at yaw 2 pi on a heading-0 reference is on the reference."""
    controller.reset()
    out = controller.step(VehicleState.straight(15.0, yaw_rad=2 * math.pi), straight(15.0), 0.0)
    assert abs(out.steering_rad) < 1e-6


@pytest.mark.parametrize("solver", ["qpoases", "qrqp"])
def test_other_qp_solvers_agree(controller: MpcController, solver: str) -> None:
    ref = case("20mps_variable")
    state = dataclasses.replace(initial_state_on(ref), y_m=0.2, yaw_rad=0.02)
    other = MpcController(dataclasses.replace(CONFIG, qp_solver=solver), VEHICLE)
    controller.reset()
    a = controller.step(state, ref, 0.5)
    b = other.step(state, ref, 0.5)
    assert b.status is SolveStatus.OK
    assert b.steering_rad == pytest.approx(a.steering_rad, abs=1e-6)
    assert b.accel_mps2 == pytest.approx(a.accel_mps2, abs=1e-6)


def test_the_reference_window_is_the_trajectorys_own_sampling(controller: MpcController) -> None:
    """``columns_at`` (what a step samples) gives the very numbers of ``at``, also past the
    reference's end and before its start."""
    ref = case("20mps_variable")
    names = ("x_m", "y_m", "heading_rad", "speed_mps", "time_s", "ay_mps2")
    for t0 in (-0.5, 0.0, 1.234, float(ref.time_s[-1]) - 0.1, float(ref.time_s[-1]) + 3.0):
        times = t0 + CONFIG.sample_time * np.arange(1, CONFIG.prediction_horizon + 1)
        whole = ref.at(times)
        rows = ref.columns_at(times, names)
        for name, row in zip(names, rows, strict=True):
            assert row.tobytes() == getattr(whole, name).tobytes(), (t0, name)
