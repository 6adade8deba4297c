"""Tracking what the sensors see: one Kalman filter per other vehicle, keyed by its id.

The sensors (:mod:`sumo_lc.cosim.sensors`) report each vehicle's road-frame position and speed
with the Gaussian noise of ``[perception]``, and no acceleration. A controller that
differentiated those speeds would see phantom braking: 0.2 m/s of speed noise through a
finite difference over one 20 ms step is 14 m/s^2 of "acceleration". :class:`Tracker` keeps,
for every vehicle in range,

* along the road a **constant-acceleration** Kalman filter, state (x, v, a) of its front
  bumper, measuring x and v; the process noise is white jerk of spectral density
  ``q = JERK_PSD_M2PS5`` (Bar-Shalom, Li, Kirubarajan 2001, Sec. 6.3.3, the discretised
  Wiener-process acceleration model: Q = q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3,
  dt^2/2], [dt^3/6, dt^2/2, dt]]);
* across the road a **constant-velocity** filter, state (y, v_y), measuring y (a car that
  starts moving sideways shows as lateral speed before it crosses a lane line), process
  noise white lateral acceleration of density ``LATERAL_ACCEL_PSD_M2PS3``;

with the measurement noise taken from ``[perception]`` (``position_noise``,
``speed_noise``; floored at :data:`MIN_POSITION_SIGMA_M` and :data:`MIN_SPEED_SIGMA_MPS` so
that perfect sensors give a well-posed filter that follows them closely). A measurement
whose innovation is beyond the gate (:data:`GATE_CHI2`, chi-square with 2 degrees of freedom
at 1 - 1e-4) is not fused; after :data:`GATE_RESETS` such measurements in a row the track
starts again from the measurement (a new vehicle under an old id). A track not updated for
:data:`MEMORY_S` is deleted. :meth:`Tracker.predicted` predicts a copy of a track to a later
time without touching the track.

The filtered speed, acceleration and lateral speed go into the observation
(:attr:`~sumo_lc.controllers.interface.Neighbour.accel_mps2`, ``lateral_speed_mps``); with
noisy sensors the filtered x and speed replace the measured ones (the gap moves with x), with
perfect sensors the measurements are handed on unchanged. The tracker has the interface of
:class:`~sumo_lc.controllers.monitor.AccelerationEstimator` (``update``, ``estimates``,
``acceleration_mps2``), so the safety monitor reads either. Pure numpy; no SUMO.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.config.sections import PerceptionConfig
from sumo_lc.controllers.interface import Neighbour, Surroundings

JERK_PSD_M2PS5 = 2.0
"""Spectral density q of the white jerk driving the longitudinal model [m^2/s^5]. With 0.2 m/s
and 0.1 m sensor noise at a 20 ms step the acceleration estimate of a car at constant speed
has a standard deviation of about 0.27 m/s^2 (0.54 for the 0.3 s least-squares slope it
replaces), and it reaches two thirds of a car's sudden braking (3 or 9 m/s^2) within about
0.26 s; with perfect sensors within 0.1 s (``tests/cosim/test_tracking.py`` measures
both)."""
LATERAL_ACCEL_PSD_M2PS3 = 0.2
"""Spectral density of the white lateral acceleration of the lateral model [m^2/s^3]: with
0.1 m position noise the lateral speed of a car keeping its lane reads 0.11 m/s (1 sigma,
0.35 at most over 40 s), while a 3 s minimum-jerk move of one lane width shows 0.6 m/s when the
car has moved 0.3 m (the monitor's cut-in threshold,
:data:`~sumo_lc.controllers.monitor.CUT_IN_LATERAL_SPEED_MPS`)."""
MIN_POSITION_SIGMA_M = 0.01
MIN_SPEED_SIGMA_MPS = 0.01
"""Floors of the measurement noise: with perfect sensors the filter follows them closely."""
GATE_CHI2 = 18.42
"""Innovation gate: chi-square quantile of 2 degrees of freedom at 1 - 1e-4."""
GATE_RESETS = 3
"""Measurements out of the gate in a row after which a track restarts from the measurement."""
MEMORY_S = 0.5
"""A track not updated for this long is deleted [s]."""
ACCEL_TRUST_SIGMA_MPS2 = 0.65
"""A track reports its acceleration only once the estimate's standard deviation is below this
[m/s^2] (0 before: about 0.35 s after a car is first seen with 0.2 m/s speed noise, two
periods with perfect sensors); a young track's few noisy speeds would otherwise read as
braking and make a phantom emergency brake at the start of a run."""


@dataclasses.dataclass(frozen=True)
class TrackerSettings:
    """The tracker's noise: measurement sigmas [m, m/s] and process densities."""

    position_sigma_m: float = MIN_POSITION_SIGMA_M
    speed_sigma_mps: float = MIN_SPEED_SIGMA_MPS
    jerk_psd_m2ps5: float = JERK_PSD_M2PS5
    lateral_accel_psd_m2ps3: float = LATERAL_ACCEL_PSD_M2PS3
    passthrough: bool = True
    """Hand the measured x, speed and y on unchanged (perfect sensors)."""

    @classmethod
    def of(cls, perception: PerceptionConfig) -> TrackerSettings:
        """The settings for the sensors of ``[perception]``."""
        noisy = perception.position_noise > 0.0 or perception.speed_noise > 0.0
        return cls(max(perception.position_noise, MIN_POSITION_SIGMA_M),
                   max(perception.speed_noise, MIN_SPEED_SIGMA_MPS), passthrough=not noisy)


def transition(dt_s: float) -> np.ndarray:
    """F of the constant-acceleration model over ``dt_s`` [s]."""
    return np.array([[1.0, dt_s, 0.5 * dt_s * dt_s], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])


def process_noise(dt_s: float, jerk_psd: float) -> np.ndarray:
    """Q of the white-jerk model over ``dt_s`` [s] (the module docstring's matrix)."""
    t = dt_s
    return jerk_psd * np.array([[t**5 / 20, t**4 / 8, t**3 / 6],
                                [t**4 / 8, t**3 / 3, t**2 / 2],
                                [t**3 / 6, t**2 / 2, t]])


@dataclasses.dataclass
class _Track:
    """One vehicle's filter state: longitudinal (x, v, a) and lateral (y, v_y), covariances,
    last update time, and gated measurements in a row."""

    long: np.ndarray
    long_cov: np.ndarray
    lat: np.ndarray
    lat_cov: np.ndarray
    time_s: float
    gated: int = 0

    def predicted(self, time_s: float, settings: TrackerSettings) -> _Track:
        """A copy predicted to ``time_s`` (the track itself untouched)."""
        dt = max(time_s - self.time_s, 0.0)
        f = transition(dt)
        long = f @ self.long
        long_cov = f @ self.long_cov @ f.T + process_noise(dt, settings.jerk_psd_m2ps5)
        g = np.array([[1.0, dt], [0.0, 1.0]])
        q = settings.lateral_accel_psd_m2ps3 * np.array([[dt**3 / 3, dt**2 / 2],
                                                         [dt**2 / 2, dt]])
        return _Track(long, long_cov, g @ self.lat, g @ self.lat_cov @ g.T + q, time_s,
                      self.gated)


def _start(n: Neighbour, time_s: float, settings: TrackerSettings) -> _Track:
    sp, sv = settings.position_sigma_m, settings.speed_sigma_mps
    y = n.y_m if math.isfinite(n.y_m) else 0.0
    return _Track(np.array([n.front_x_m, n.speed_mps, 0.0]),
                  np.diag([sp * sp, sv * sv, 9.0]),  # acceleration unknown: 3 m/s^2
                  np.array([y, 0.0]), np.diag([sp * sp, 1.0]), time_s)


def _fused(track: _Track, n: Neighbour, settings: TrackerSettings) -> _Track | None:
    """``track`` (predicted to the measurement's time) updated with ``n``; None when the
    measurement is out of the gate."""
    h = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    r = np.diag([settings.position_sigma_m**2, settings.speed_sigma_mps**2])
    innovation = np.array([n.front_x_m, n.speed_mps]) - h @ track.long
    s = h @ track.long_cov @ h.T + r
    if float(innovation @ np.linalg.solve(s, innovation)) > GATE_CHI2:
        return None
    gain = track.long_cov @ h.T @ np.linalg.inv(s)
    long = track.long + gain @ innovation
    long_cov = (np.eye(3) - gain @ h) @ track.long_cov
    lat, lat_cov = track.lat, track.lat_cov
    if math.isfinite(n.y_m):
        s_lat = lat_cov[0, 0] + settings.position_sigma_m**2
        k = lat_cov[:, 0] / s_lat
        lat = lat + k * (n.y_m - lat[0])
        lat_cov = lat_cov - np.outer(k, lat_cov[0, :])
    return _Track(long, long_cov, lat, lat_cov, track.time_s, 0)


def _reported_accel(track: _Track) -> float:
    """The track's acceleration, 0 while its uncertainty exceeds
    :data:`ACCEL_TRUST_SIGMA_MPS2`."""
    trusted = track.long_cov[2, 2] <= ACCEL_TRUST_SIGMA_MPS2**2
    return float(track.long[2]) if trusted else 0.0


class Tracker:
    """The tracks of one run (build one per run; :meth:`update` once per control period,
    in time order)."""

    def __init__(self, settings: TrackerSettings | None = None) -> None:
        self.settings = settings or TrackerSettings()
        self.reset()

    def reset(self) -> None:
        """Forget every vehicle (a new run)."""
        self._tracks: dict[str, _Track] = {}
        self._seen: dict[str, float] = {}
        self._time_s = -math.inf

    def update(self, surroundings: Surroundings, time_s: float) -> dict[str, float]:
        """Fuse this period's measurements; the accelerations of the vehicles seen now
        [m/s^2] (the :class:`~sumo_lc.controllers.monitor.AccelerationEstimator` interface)."""
        self.tracked(surroundings, time_s)
        return self._seen

    def tracked(self, surroundings: Surroundings, time_s: float) -> Surroundings:
        """Fuse this period's measurements; ``surroundings`` with the tracks' estimates."""
        if time_s < self._time_s:
            raise ValueError(f"time went back from {self._time_s} s to {time_s} s: reset() "
                             "before a new run")
        self._time_s = time_s
        settings = self.settings
        seen: dict[str, float] = {}
        for n in surroundings.tracked:
            if n.veh_id in seen:
                continue
            old = self._tracks.get(n.veh_id)
            if old is None:
                track = _start(n, time_s, settings)
            elif old.time_s >= time_s:
                track = old  # a late report handed out again: nothing new
            else:
                ahead = old.predicted(time_s, settings)
                fused = _fused(ahead, n, settings)
                if fused is not None:
                    track = fused
                elif ahead.gated + 1 >= GATE_RESETS:
                    track = _start(n, time_s, settings)
                else:
                    track = dataclasses.replace(ahead, gated=ahead.gated + 1)
            self._tracks[n.veh_id] = track
            seen[n.veh_id] = _reported_accel(track)
        for veh_id in [v for v, t in self._tracks.items()
                       if v not in seen and t.time_s < time_s - MEMORY_S - 1e-9]:
            del self._tracks[veh_id]
        self._seen = seen

        def estimated(n: Neighbour | None) -> Neighbour | None:
            return None if n is None else self._estimated(n)

        return dataclasses.replace(
            surroundings, leader=estimated(surroundings.leader),
            target_leader=estimated(surroundings.target_leader),
            target_follower=estimated(surroundings.target_follower),
            vehicles=tuple(self._estimated(n) for n in surroundings.vehicles))

    def _estimated(self, n: Neighbour) -> Neighbour:
        track = self._tracks[n.veh_id]
        x, v, _ = track.long.tolist()
        out = dataclasses.replace(n, accel_mps2=_reported_accel(track),
                                  lateral_speed_mps=float(track.lat[1]))
        if self.settings.passthrough:
            return out
        dx = x - n.front_x_m
        sign = 0.0 if n.gap_m <= 0 else 1.0 if n.ahead else -1.0
        return dataclasses.replace(out, front_x_m=x, x_m=n.x_m + dx,
                                   gap_m=n.gap_m + sign * dx, speed_mps=max(v, 0.0))

    def estimates(self) -> dict[str, float]:
        """What the last :meth:`update` returned."""
        return self._seen

    def acceleration_mps2(self, veh_id: str) -> float:
        """The latest acceleration estimate of ``veh_id`` [m/s^2] (0 for one not tracked)."""
        track = self._tracks.get(veh_id)
        return _reported_accel(track) if track is not None else 0.0

    def predicted(self, veh_id: str, time_s: float) -> tuple[float, float, float] | None:
        """(front x [m], speed [m/s], acceleration [m/s^2]) of ``veh_id``'s track predicted
        to ``time_s`` on a copy (None: not tracked)."""
        track = self._tracks.get(veh_id)
        if track is None:
            return None
        x, v, a = track.predicted(time_s, self.settings).long.tolist()
        return x, v, a
