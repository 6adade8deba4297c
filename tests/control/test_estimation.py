"""The ego's Kalman filter: on a known trajectory its error is the Riccati solution's, below
the raw noise by the factor the steady-state filter predicts.

The truth is the filter's own process (the kinematics of :mod:`sumo_lc.control.estimation`
driven straight on at 20 m/s, with process noise of covariance Q); the reports add the
sweeps' sensor noise (0.1 m, 0.01 rad, 0.2 m/s). The steady-state error covariance of a
consistent Kalman filter is the solution P of the discrete algebraic Riccati equation of that
linear system (F constant on a straight), computed here by iterating the Riccati recursion
independently of the filter; the measured RMS error of each channel must match sqrt(P_ii)
and so lie below the raw noise by sigma_i / sqrt(P_ii).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.estimation import (
    EgoStateFilter,
    measurement_covariance,
    predict_state,
    process_covariance,
    process_jacobian,
)
from sumo_lc.control.tracking import track
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from tests._references import case

DT_S = 0.02
SIGMAS = (0.1, 0.01, 0.2)
"""position [m], heading [rad], speed [m/s]: the noise of the README's noise sweep."""
SPEED_MPS = 20.0


def _riccati(speed_mps: float) -> np.ndarray:
    f = process_jacobian(np.array([0.0, 0.0, 0.0, speed_mps]), 0.0, DT_S)
    q, r = process_covariance(DT_S), measurement_covariance(*SIGMAS)
    p = r.copy()
    for _ in range(5000):
        p_pred = f @ p @ f.T + q
        p = p_pred - p_pred @ np.linalg.solve(p_pred + r, p_pred)
    return p


def test_the_error_is_the_riccati_solutions_below_the_noise_by_its_factor() -> None:
    rng = np.random.default_rng(7)
    q = np.sqrt(np.diag(process_covariance(DT_S)))
    sigma = np.sqrt(np.diag(measurement_covariance(*SIGMAS)))
    kf = EgoStateFilter(DT_S, *SIGMAS)
    z = np.array([0.0, 0.0, 0.0, SPEED_MPS])
    errors, raw = [], []
    for _ in range(20_000):
        z = predict_state(z, 0.0, 0.0, 0.0, DT_S) + q * rng.standard_normal(4)
        meas = z + sigma * rng.standard_normal(4)
        state = VehicleState(0.0, meas[3], meas[2], 0.0, meas[1], meas[0])
        est = kf.update(state)
        errors.append(np.array([est.x_m, est.y_m, est.yaw_rad, est.vx_mps]) - z)
        raw.append(meas - z)
    errors, raw = np.array(errors[500:]), np.array(raw[500:])  # past the initial transient
    rms, raw_rms = np.sqrt((errors**2).mean(axis=0)), np.sqrt((raw**2).mean(axis=0))
    expected = np.sqrt(np.diag(_riccati(SPEED_MPS)))
    assert rms == pytest.approx(expected, rel=0.08)
    assert raw_rms == pytest.approx(sigma, rel=0.03)
    factor = sigma / expected
    assert np.all(factor > 3.0)  # 4.1, 4.2, 4.7, 3.3 with the default Q
    assert raw_rms / rms == pytest.approx(factor, rel=0.1)
    # the filter's own P: the Riccati solution at the state it has drifted to
    assert np.sqrt(np.diag(kf.covariance)) == pytest.approx(expected, rel=0.1)


def test_on_a_lane_change_the_estimate_beats_the_raw_report() -> None:
    """On the plant's own motion (the paper's case 1, 20 independent noise draws) the filter's
    error stays within the Riccati solution (the plant's motion has no process noise, only
    the model's small errors) and below the raw noise by the factors above."""
    truth = track(case("20mps_constant"), VehicleParams(), MpcConfig()).timeseries
    rng = np.random.default_rng(3)
    sigma = np.sqrt(np.diag(measurement_covariance(*SIGMAS)))
    errors = []
    for _ in range(20):
        kf = EgoStateFilter(DT_S, *SIGMAS)
        for k, row in enumerate(truth.itertuples()):
            noise = sigma * rng.standard_normal(4)
            state = VehicleState(row.ego_vy, row.ego_vx + noise[3], row.ego_heading + noise[2],
                                 row.ego_yaw_rate, row.ego_y + noise[1], row.ego_x + noise[0],
                                 row.ego_steering, row.ego_accel)
            est = kf.update(state)
            if k >= 50:  # past the initial transient
                errors.append([est.x_m - row.ego_x, est.y_m - row.ego_y,
                               est.yaw_rad - row.ego_heading, est.vx_mps - row.ego_vx])
    rms = np.sqrt((np.array(errors) ** 2).mean(axis=0))
    assert np.all(rms < np.sqrt(np.diag(_riccati(SPEED_MPS))) * 1.15)
    assert np.all(rms < sigma / 3.0)


def test_a_channel_without_noise_is_passed_through() -> None:
    kf = EgoStateFilter(DT_S, 0.1, 0.0, 0.0)
    state = VehicleState.straight(SPEED_MPS)
    for k in range(20):
        moved = dataclasses.replace(state, x_m=SPEED_MPS * DT_S * k, yaw_rad=0.001 * k,
                                    vx_mps=SPEED_MPS + 0.01 * k)
        est = kf.update(moved)
    assert est.yaw_rad == pytest.approx(moved.yaw_rad, abs=1e-7)
    assert est.vx_mps == pytest.approx(moved.vx_mps, abs=1e-7)
