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
import functools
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

    @functools.cached_property
    def measurement_noise(self) -> np.ndarray:
        """R = diag(sigma_x^2, sigma_v^2) of the longitudinal measurement (read-only)."""
        r = np.diag(np.array([self.position_sigma_m**2, self.speed_sigma_mps**2]))
        r.setflags(write=False)
        return r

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


class _Tracks:
    """Every track's filter state as arrays, one row per vehicle (index ``index[veh_id]``):
    longitudinal (x, v, a) with its 3x3 covariance, lateral (y, v_y) with its 2x2 covariance,
    the time of the state [s] and the gated measurements in a row. The filter's steps work on
    all rows at once (a step's cost hardly grows with the number of vehicles in range)."""

    def __init__(self) -> None:
        self.ids: list[str] = []
        self.index: dict[str, int] = {}
        self.long = np.zeros((0, 3))
        self.long_cov = np.zeros((0, 3, 3))
        self.lat = np.zeros((0, 2))
        self.lat_cov = np.zeros((0, 2, 2))
        self.time_s = np.zeros(0)
        self.gated = np.zeros(0, dtype=int)

    def add(self, veh_ids: list[str]) -> None:
        """Rows for new vehicles (their states are set by :meth:`start`)."""
        k = len(veh_ids)
        for veh_id in veh_ids:
            self.index[veh_id] = len(self.ids)
            self.ids.append(veh_id)
        self.long = np.concatenate([self.long, np.zeros((k, 3))])
        self.long_cov = np.concatenate([self.long_cov, np.zeros((k, 3, 3))])
        self.lat = np.concatenate([self.lat, np.zeros((k, 2))])
        self.lat_cov = np.concatenate([self.lat_cov, np.zeros((k, 2, 2))])
        self.time_s = np.concatenate([self.time_s, np.zeros(k)])
        self.gated = np.concatenate([self.gated, np.zeros(k, dtype=int)])

    def keep(self, rows: np.ndarray) -> None:
        """Only the tracks of ``rows`` (in order): the others are deleted."""
        self.ids = [self.ids[k] for k in rows]
        self.index = {veh_id: k for k, veh_id in enumerate(self.ids)}
        self.long, self.long_cov = self.long[rows], self.long_cov[rows]
        self.lat, self.lat_cov = self.lat[rows], self.lat_cov[rows]
        self.time_s, self.gated = self.time_s[rows], self.gated[rows]

    def start(self, rows: np.ndarray, x_m: np.ndarray, v_mps: np.ndarray, y_m: np.ndarray,
              time_s: float, settings: TrackerSettings) -> None:
        """Tracks ``rows`` (re)started from a measurement: acceleration unknown (3 m/s^2)."""
        sp, sv = settings.position_sigma_m, settings.speed_sigma_mps
        self.long[rows] = np.column_stack([x_m, v_mps, np.zeros(len(rows))])
        self.long_cov[rows] = np.diag([sp * sp, sv * sv, 9.0])
        self.lat[rows] = np.column_stack([np.where(np.isfinite(y_m), y_m, 0.0),
                                          np.zeros(len(rows))])
        self.lat_cov[rows] = np.diag([sp * sp, 1.0])
        self.time_s[rows] = time_s
        self.gated[rows] = 0

    def reported_accel(self, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The acceleration of tracks ``rows``, 0 while its uncertainty exceeds
        :data:`ACCEL_TRUST_SIGMA_MPS2` [m/s^2]."""
        trusted = self.long_cov[rows, 2, 2] <= ACCEL_TRUST_SIGMA_MPS2**2
        return np.where(trusted, self.long[rows, 2], 0.0)


def _predicted(long: np.ndarray, long_cov: np.ndarray, lat: np.ndarray, lat_cov: np.ndarray,
               dt_s: np.ndarray, settings: TrackerSettings
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """States and covariances predicted over ``dt_s`` (one per row): x' = F x,
    P' = F P F' + Q of the module docstring's models."""
    k = len(dt_s)
    f = np.zeros((k, 3, 3))
    f[:, 0, 0] = f[:, 1, 1] = f[:, 2, 2] = 1.0
    f[:, 0, 1] = f[:, 1, 2] = dt_s
    f[:, 0, 2] = 0.5 * dt_s * dt_s
    dt2, dt3 = dt_s**2, dt_s**3
    q = np.empty((k, 3, 3))
    q[:, 0, 0] = dt_s**5 / 20
    q[:, 0, 1] = q[:, 1, 0] = dt_s**4 / 8
    q[:, 0, 2] = q[:, 2, 0] = dt3 / 6
    q[:, 1, 1] = dt3 / 3
    q[:, 1, 2] = q[:, 2, 1] = dt2 / 2
    q[:, 2, 2] = dt_s
    q *= settings.jerk_psd_m2ps5
    long = np.einsum("kij,kj->ki", f, long)
    long_cov = f @ long_cov @ f.transpose(0, 2, 1) + q
    g = np.zeros((k, 2, 2))
    g[:, 0, 0] = g[:, 1, 1] = 1.0
    g[:, 0, 1] = dt_s
    q_lat = np.empty((k, 2, 2))
    q_lat[:, 0, 0] = dt3 / 3
    q_lat[:, 0, 1] = q_lat[:, 1, 0] = dt2 / 2
    q_lat[:, 1, 1] = dt_s
    q_lat *= settings.lateral_accel_psd_m2ps3
    lat = np.einsum("kij,kj->ki", g, lat)
    lat_cov = g @ lat_cov @ g.transpose(0, 2, 1) + q_lat
    return long, long_cov, lat, lat_cov


def _fused(long: np.ndarray, long_cov: np.ndarray, lat: np.ndarray, lat_cov: np.ndarray,
           x_m: np.ndarray, v_mps: np.ndarray, y_m: np.ndarray, settings: TrackerSettings
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The predicted rows updated with the measurements (x, v; y where finite), and which
    measurements were inside the gate (the rows of the others are returned unchanged)."""
    innovation = np.column_stack([x_m, v_mps]) - long[:, :2]
    s = long_cov[:, :2, :2] + settings.measurement_noise
    det = s[:, 0, 0] * s[:, 1, 1] - s[:, 0, 1] * s[:, 1, 0]
    s_inv = np.empty_like(s)
    s_inv[:, 0, 0], s_inv[:, 0, 1] = s[:, 1, 1], -s[:, 0, 1]
    s_inv[:, 1, 0], s_inv[:, 1, 1] = -s[:, 1, 0], s[:, 0, 0]
    s_inv /= det[:, None, None]
    inside = np.einsum("ki,kij,kj->k", innovation, s_inv, innovation) <= GATE_CHI2
    gain = long_cov[:, :, :2] @ s_inv  # P H' S^-1, (k, 3, 2)
    long = np.where(inside[:, None], long + np.einsum("kij,kj->ki", gain, innovation), long)
    long_cov = np.where(inside[:, None, None], long_cov - gain @ long_cov[:, :2, :], long_cov)
    measured = inside & np.isfinite(y_m)
    s_lat = lat_cov[:, 0, 0] + settings.position_sigma_m**2
    k_lat = lat_cov[:, :, 0] / s_lat[:, None]
    lat = np.where(measured[:, None],
                   lat + k_lat * (np.where(measured, y_m, 0.0) - lat[:, 0])[:, None], lat)
    lat_cov = np.where(measured[:, None, None],
                       lat_cov - k_lat[:, :, None] * lat_cov[:, None, 0, :], lat_cov)
    return long, long_cov, lat, lat_cov, inside


def with_fields(n: Neighbour, **changes: float) -> Neighbour:
    """``dataclasses.replace(n, **changes)`` without its per-field work (it is called for
    every vehicle in range every step): a copy of ``n``'s fields with ``changes``. Neighbour
    is a plain frozen dataclass (no ``__post_init__``, no slots), so the copy is the
    dataclass ``replace`` makes (without the cache of :meth:`Neighbour.lanes`)."""
    new = object.__new__(Neighbour)
    fields = new.__dict__
    fields.update(n.__dict__)
    fields.pop("_lanes", None)  # a cache of Neighbour.lanes, not a field
    fields.update(changes)
    return new


class Tracker:
    """The tracks of one run (build one per run; :meth:`update` once per control period,
    in time order)."""

    def __init__(self, settings: TrackerSettings | None = None) -> None:
        self.settings = settings or TrackerSettings()
        self.reset()

    def reset(self) -> None:
        """Forget every vehicle (a new run)."""
        self._tracks = _Tracks()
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
        first: dict[str, Neighbour] = {}
        for n in surroundings.tracked:
            first.setdefault(n.veh_id, n)
        measured = list(first.values())
        self._fuse(measured, time_s)
        tracks = self._tracks
        rows = np.array([tracks.index[n.veh_id] for n in measured], dtype=int)
        self._seen = dict(zip((n.veh_id for n in measured),
                              tracks.reported_accel(rows).tolist(), strict=True))
        stale = (tracks.time_s < time_s - MEMORY_S - 1e-9)
        stale[rows] = False
        if stale.any():
            tracks.keep(np.flatnonzero(~stale))

        accel = tracks.reported_accel().tolist()
        lateral_speed = tracks.lat[:, 1].tolist()

        def estimated(n: Neighbour | None) -> Neighbour | None:
            return None if n is None else self._estimated(n, accel, lateral_speed)

        return dataclasses.replace(
            surroundings, leader=estimated(surroundings.leader),
            target_leader=estimated(surroundings.target_leader),
            target_follower=estimated(surroundings.target_follower),
            vehicles=tuple(self._estimated(n, accel, lateral_speed)
                           for n in surroundings.vehicles))

    def _fuse(self, measured: list[Neighbour], time_s: float) -> None:
        """Start, predict and update the tracks of this period's measurements (first report
        of each id); a track already at ``time_s`` (a late report handed out again) stays."""
        tracks, settings = self._tracks, self.settings
        new = [n.veh_id for n in measured if n.veh_id not in tracks.index]
        if new:
            tracks.add(new)
        rows = np.array([tracks.index[n.veh_id] for n in measured], dtype=int)
        x = np.array([n.front_x_m for n in measured], dtype=float)
        v = np.array([n.speed_mps for n in measured], dtype=float)
        y = np.array([n.y_m for n in measured], dtype=float)
        started = set(new)
        fresh = np.array([n.veh_id in started for n in measured], dtype=bool)
        if fresh.any():
            tracks.start(rows[fresh], x[fresh], v[fresh], y[fresh], time_s, settings)
        due = ~fresh & (tracks.time_s[rows] < time_s)
        if not due.any():
            return
        r = rows[due]
        dt = np.maximum(time_s - tracks.time_s[r], 0.0)
        ahead = _predicted(tracks.long[r], tracks.long_cov[r], tracks.lat[r],
                           tracks.lat_cov[r], dt, settings)
        long, long_cov, lat, lat_cov, inside = _fused(*ahead, x[due], v[due], y[due],
                                                      settings)
        tracks.long[r], tracks.long_cov[r], tracks.lat[r], tracks.lat_cov[r] = (
            long, long_cov, lat, lat_cov)
        tracks.time_s[r] = time_s
        gated = np.where(inside, 0, tracks.gated[r] + 1)
        tracks.gated[r] = gated
        restart = gated >= GATE_RESETS  # a new vehicle under an old id
        if restart.any():
            tracks.start(r[restart], x[due][restart], v[due][restart], y[due][restart],
                         time_s, settings)

    def _estimated(self, n: Neighbour, accel: list[float],
                   lateral_speed: list[float]) -> Neighbour:
        """``n`` with its track's estimates (``accel``, ``lateral_speed``: of every row)."""
        k = self._tracks.index[n.veh_id]
        if self.settings.passthrough:
            return with_fields(n, accel_mps2=accel[k], lateral_speed_mps=lateral_speed[k])
        x, v = self._tracks.long[k, :2].tolist()
        dx = x - n.front_x_m
        sign = 0.0 if n.gap_m <= 0 else 1.0 if n.ahead else -1.0
        return with_fields(n, accel_mps2=accel[k], lateral_speed_mps=lateral_speed[k],
                           front_x_m=x, x_m=n.x_m + dx, gap_m=n.gap_m + sign * dx,
                           speed_mps=max(v, 0.0))

    def estimates(self) -> dict[str, float]:
        """What the last :meth:`update` returned."""
        return self._seen

    def acceleration_mps2(self, veh_id: str) -> float:
        """The latest acceleration estimate of ``veh_id`` [m/s^2] (0 for one not tracked)."""
        k = self._tracks.index.get(veh_id)
        return 0.0 if k is None else float(self._tracks.reported_accel(np.array([k]))[0])

    def predicted(self, veh_id: str, time_s: float) -> tuple[float, float, float] | None:
        """(front x [m], speed [m/s], acceleration [m/s^2]) of ``veh_id``'s track predicted
        to ``time_s`` on a copy (None: not tracked)."""
        tracks = self._tracks
        k = tracks.index.get(veh_id)
        if k is None:
            return None
        rows = np.array([k])
        dt = np.maximum(time_s - tracks.time_s[rows], 0.0)
        long, *_ = _predicted(tracks.long[rows], tracks.long_cov[rows], tracks.lat[rows],
                              tracks.lat_cov[rows], dt, self.settings)
        x, v, a = long[0].tolist()
        return x, v, a
