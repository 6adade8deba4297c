"""The ego Kalman filter's gain over the raw sensor noise: Riccati prediction and measurement.

For the noise of the README's noise sweep (0.1 m, 0.01 rad, 0.2 m/s) and the default process
noise (:data:`sumo_lc.control.estimation.PROCESS_NOISE`), writes
``docs/results/ego_filter.md``: per channel (x, y, yaw, vx), the raw noise, the steady-state
error sigma the Riccati equation predicts on a straight at 10 and 20 m/s, and the RMS error
measured on the paper's case 1 lane change (the plant's motion, 20 noise draws).

Run: ``python benchmarks/ego_filter_factor.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.estimation import (
    EgoStateFilter,
    measurement_covariance,
    process_covariance,
    process_jacobian,
)
from sumo_lc.control.tracking import track
from sumo_lc.planning.quintic import quintic_lane_change
from sumo_lc.vehicle.params import VehicleParams, VehicleState

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import write_table

DT_S = 0.02
SIGMAS = (0.1, 0.01, 0.2)


def riccati_sigma(speed_mps: float) -> np.ndarray:
    """sqrt(diag(P)) of the steady-state filter on a straight at ``speed_mps``."""
    f = process_jacobian(np.array([0.0, 0.0, 0.0, speed_mps]), 0.0, DT_S)
    q, r = process_covariance(DT_S), measurement_covariance(*SIGMAS)
    p = r.copy()
    for _ in range(5000):
        p_pred = f @ p @ f.T + q
        p = p_pred - p_pred @ np.linalg.solve(p_pred + r, p_pred)
    return np.sqrt(np.diag(p))


def measured_rms() -> np.ndarray:
    truth = track(quintic_lane_change(20.0, 4.0), VehicleParams(), MpcConfig()).timeseries
    sigma = np.sqrt(np.diag(measurement_covariance(*SIGMAS)))
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(20):
        kf = EgoStateFilter(DT_S, *SIGMAS)
        for k, row in enumerate(truth.itertuples()):
            n = sigma * rng.standard_normal(4)
            est = kf.update(VehicleState(row.ego_vy, row.ego_vx + n[3], row.ego_heading + n[2],
                                         row.ego_yaw_rate, row.ego_y + n[1], row.ego_x + n[0],
                                         row.ego_steering, row.ego_accel))
            if k >= 50:
                errors.append([est.x_m - row.ego_x, est.y_m - row.ego_y,
                               est.yaw_rad - row.ego_heading, est.vx_mps - row.ego_vx])
    return np.sqrt((np.array(errors) ** 2).mean(axis=0))


def main() -> None:
    sigma = np.sqrt(np.diag(measurement_covariance(*SIGMAS)))
    p10, p20, rms = riccati_sigma(10.0), riccati_sigma(20.0), measured_rms()
    rows = []
    for k, (name, unit) in enumerate((("x", "m"), ("y", "m"), ("yaw", "rad"), ("vx", "m/s"))):
        rows.append([f"{name} [{unit}]", f"{sigma[k]:.3g}",
                     f"{p10[k]:.3g} ({sigma[k] / p10[k]:.1f}x)",
                     f"{p20[k]:.3g} ({sigma[k] / p20[k]:.1f}x)",
                     f"{rms[k]:.3g} ({sigma[k] / rms[k]:.1f}x)"])
    write_table("ego_filter", ["channel", "raw noise (1 sigma)", "Riccati, 10 m/s",
                               "Riccati, 20 m/s", "measured, case 1 lane change"], rows,
                notes="In brackets: the raw noise over the error, the filter's gain in "
                      "accuracy.")


if __name__ == "__main__":
    main()
