"""The ego's own state estimated: a Kalman filter on the vehicle's kinematics.

With ``[perception]`` noise the sensors report the plant state with Gaussian noise on the
position (x, y: ``position_noise``), the yaw (``heading_noise``) and the body-frame speed vx
(``speed_noise``); the lateral velocity vy, the yaw rate r and the actuator outputs stay exact
(an IMU and encoders, :mod:`sumo_lc.cosim.sensors`). An MPC acting on the raw report feeds the
noise straight into its commands. :class:`EgoStateFilter` is an extended Kalman filter
(Simon, "Optimal State Estimation", Wiley 2006, Ch. 13) on the state z = [x, y, psi, vx] with
the exact measurements as known inputs, one step per control period dt:

    x+  = x + (vx cos psi - vy sin psi) dt,      y+ = y + (vx sin psi + vy cos psi) dt,
    psi+ = psi + r dt,                            vx+ = vx + (a + vy r) dt,

(the kinematics of the plant, :mod:`sumo_lc.vehicle.plant`, Euler over one period; a is the
actuator's acceleration), with process noise Q = diag(q_pos^2, q_pos^2, q_psi^2, q_vx^2) per
period (:data:`PROCESS_NOISE`: what the model's one-period step gets wrong: the Euler step, the
tyres' share of vx', a tyre transmitting less than a on a slippery road) and measurement noise
R = diag(position_noise^2, position_noise^2, heading_noise^2, speed_noise^2), the
``[perception]`` sigmas, H = I. Each report is filtered in the order it arrives (late reports
are a delayed sequence; latency compensation, :mod:`sumo_lc.control.delay`, then predicts the
estimate forward to now). A channel without noise is passed through (its gain is 1 to
within 1e-5).

At constant speed on a straight the filter settles to the steady-state (DARE) gain: with the
default Q, the noise of the sweeps (0.1 m, 0.01 rad, 0.2 m/s) and 20 ms, the estimate's error
(one sigma) is 4.1x smaller than the raw noise in x, 4.2-4.4x in y, 4.6x in psi and 3.3x in vx
at 10-20 m/s (``tests/control/test_estimation.py`` checks the factors against the Riccati
solution).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.vehicle.params import VehicleState

PROCESS_NOISE = (0.005, 0.0005, 0.02)
"""(q_pos [m], q_psi [rad], q_vx [m/s]): one sigma of the model's error over one period."""
_PASS_THROUGH_VARIANCE = 1e-12
"""Measurement variance of a channel without noise: its gain is 1 to within 1e-5."""


def process_jacobian(z: np.ndarray, vy_mps: float, dt_s: float) -> np.ndarray:
    """d z+ / d z of :func:`predict_state` at ``z`` = [x, y, psi, vx]."""
    _, _, psi, vx = z
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[1.0, 0.0, -(vx * s + vy_mps * c) * dt_s, c * dt_s],
                     [0.0, 1.0, (vx * c - vy_mps * s) * dt_s, s * dt_s],
                     [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


def predict_state(z: np.ndarray, vy_mps: float, yaw_rate_radps: float, accel_mps2: float,
                  dt_s: float) -> np.ndarray:
    """One period of the filter's model (module docstring) from ``z`` = [x, y, psi, vx]."""
    x, y, psi, vx = z
    c, s = math.cos(psi), math.sin(psi)
    return np.array([x + (vx * c - vy_mps * s) * dt_s, y + (vx * s + vy_mps * c) * dt_s,
                     psi + yaw_rate_radps * dt_s, vx + (accel_mps2 + vy_mps * yaw_rate_radps)
                     * dt_s])


def process_covariance(dt_s: float, process_noise: tuple[float, float, float] = PROCESS_NOISE
                       ) -> np.ndarray:
    """Q per period of ``dt_s`` [s]: :data:`PROCESS_NOISE` is per 0.02 s and scales with
    sqrt(dt / 0.02) (a random walk)."""
    q_pos, q_psi, q_vx = process_noise
    scale = dt_s / 0.02
    return np.diag([q_pos**2, q_pos**2, q_psi**2, q_vx**2]) * scale


def measurement_covariance(position_noise_m: float, heading_noise_rad: float,
                           speed_noise_mps: float) -> np.ndarray:
    """R from the ``[perception]`` sigmas (a channel without noise: passed through)."""
    sigma2 = np.array([position_noise_m, position_noise_m, heading_noise_rad,
                       speed_noise_mps]) ** 2
    return np.diag(np.maximum(sigma2, _PASS_THROUGH_VARIANCE))


class EgoStateFilter:
    """The ego's Kalman filter for one run: :meth:`update` with each report, in order.

    The first report initialises the estimate (covariance R); :meth:`reset` starts a new
    run.
    """

    def __init__(self, dt_s: float, position_noise_m: float, heading_noise_rad: float,
                 speed_noise_mps: float,
                 process_noise: tuple[float, float, float] = PROCESS_NOISE) -> None:
        if dt_s <= 0.0:
            raise ValueError("dt_s must be > 0")
        self.dt_s = float(dt_s)
        self._q = process_covariance(self.dt_s, process_noise)
        self._r = measurement_covariance(position_noise_m, heading_noise_rad, speed_noise_mps)
        self.reset()

    def reset(self) -> None:
        """Forget the estimate (the next report initialises it)."""
        self._z: np.ndarray | None = None
        self._p = self._r.copy()
        self._inputs: tuple[float, float, float] | None = None

    @property
    def covariance(self) -> np.ndarray:
        """The estimate's error covariance P (x, y, psi, vx) [SI units squared]."""
        return self._p.copy()

    def update(self, measured: VehicleState) -> VehicleState:
        """The estimate after the report ``measured`` (one period after the previous one):
        ``measured`` with x, y, yaw and vx replaced by the filtered values. A report with a
        non-finite entry is returned as is and leaves the filter unchanged."""
        meas = np.array([measured.x_m, measured.y_m, measured.yaw_rad, measured.vx_mps])
        inputs = (measured.vy_mps, measured.yaw_rate_radps, measured.accel_mps2)
        if not (np.all(np.isfinite(meas)) and all(map(math.isfinite, inputs))):
            return measured
        if self._z is None or self._inputs is None:
            self._z = meas
        else:
            vy, r, a = self._inputs  # the inputs over the period since the last report
            f = process_jacobian(self._z, vy, self.dt_s)
            z_pred = predict_state(self._z, vy, r, a, self.dt_s)
            p_pred = f @ self._p @ f.T + self._q
            innovation = meas - z_pred
            innovation[2] = math.remainder(innovation[2], 2.0 * math.pi)
            gain = p_pred @ np.linalg.inv(p_pred + self._r)
            self._z = z_pred + gain @ innovation
            identity_minus = np.eye(4) - gain
            # Joseph form: symmetric and positive for any gain
            self._p = identity_minus @ p_pred @ identity_minus.T + gain @ self._r @ gain.T
        self._inputs = inputs
        x, y, psi, vx = self._z.tolist()
        return dataclasses.replace(measured, x_m=x, y_m=y, yaw_rad=psi, vx_mps=vx)
