"""A time-sampled reference trajectory: what the planner hands to the tracking controller.

All arrays share one length and are sampled at ``time_s``; positions are in the ego frame of
METHOD.md (origin at the ego's centre of mass at the trigger, x forward, y towards the target
lane) unless the producer says otherwise.
"""

from __future__ import annotations

import dataclasses
from functools import cached_property

import numpy as np
import pandas as pd

COLUMNS = (
    "time_s",
    "x_m",
    "y_m",
    "heading_rad",
    "curvature_1pm",
    "speed_mps",
    "ax_mps2",
    "ay_mps2",
)


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """Reference states over time.

    Attributes (each a 1-D float array of the same length, ``time_s`` strictly increasing):
        time_s: time since the trigger [s].
        x_m, y_m: CoM position [m].
        heading_rad: path heading, counter-clockwise from +x [rad].
        curvature_1pm: signed path curvature [1/m] (positive turning left).
        speed_mps: speed along the path [m/s].
        ax_mps2: longitudinal (tangential) acceleration [m/s^2].
        ay_mps2: lateral (centripetal) acceleration, curvature * speed^2 [m/s^2].
    """

    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray
    speed_mps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in COLUMNS:
            arr = np.asarray(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
            if arr.ndim != 1:
                raise ValueError(f"Trajectory.{name} must be 1-D, got shape {arr.shape}")
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise ValueError(f"Trajectory.{name} has {arr.size} samples, expected {n}")
        if n == 0:
            raise ValueError("Trajectory needs at least one sample")
        if n > 1 and not np.all(np.diff(self.time_s) > 0):
            raise ValueError("Trajectory.time_s must be strictly increasing")

    def __len__(self) -> int:
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    def at(self, time_s: np.ndarray | float) -> Trajectory:
        """The trajectory linearly interpolated at ``time_s`` (held constant beyond the ends).

        Beyond the last sample the reference keeps the last state's speed and heading and moves
        on in a straight line, so a controller's horizon past the plan's end stays meaningful.
        Called every control period, so all columns are interpolated in one go.
        """
        t = np.atleast_1d(np.asarray(time_s, dtype=float))
        times = self.time_s
        if times.size == 1:
            values = np.repeat(self._table, t.size, axis=1)
        else:
            hi = np.searchsorted(times, t, side="right")
            np.clip(hi, 1, times.size - 1, out=hi)
            lo = hi - 1
            w = (t - times[lo]) / (times[hi] - times[lo])
            np.clip(w, 0.0, 1.0, out=w)
            values = self._table[:, lo] * (1.0 - w) + self._table[:, hi] * w  # exact at ends
        if t.max() > times[-1]:
            beyond = t > times[-1]
            dt = t[beyond] - times[-1]
            v, psi = self.speed_mps[-1], self.heading_rad[-1]
            values[1, beyond] = self.x_m[-1] + v * np.cos(psi) * dt
            values[2, beyond] = self.y_m[-1] + v * np.sin(psi) * dt
            for row in (4, 6, 7):  # curvature, a_x, a_y
                values[row, beyond] = 0.0
        values[0] = t
        return Trajectory.from_rows(values)

    @cached_property
    def _table(self) -> np.ndarray:
        """All columns as rows of one array (heading unwrapped), for :meth:`at`."""
        rows = [getattr(self, name) for name in COLUMNS]
        rows[COLUMNS.index("heading_rad")] = self._continuous_heading
        return np.vstack(rows)

    @classmethod
    def from_rows(cls, values: np.ndarray) -> Trajectory:
        """A trajectory from an (8, n) float array whose rows are :data:`COLUMNS`, in order.

        For per-step code: it skips the checks of ``__init__``, so the caller guarantees them
        (strictly increasing ``time_s``, finite values). The array becomes read-only.
        """
        values.setflags(write=False)  # its rows are views: read-only with it
        obj = object.__new__(cls)
        for name, row in zip(COLUMNS, values, strict=True):
            object.__setattr__(obj, name, row)
        return obj

    @cached_property
    def _continuous_heading(self) -> np.ndarray:
        """Heading without 2 pi jumps, so that interpolation never turns the long way round."""
        return np.unwrap(self.heading_rad)

    def to_frame(self) -> pd.DataFrame:
        """The samples as a table with one column per attribute (SI units in the names)."""
        return pd.DataFrame({name: getattr(self, name) for name in COLUMNS})

    @classmethod
    def from_frame(cls, frame: pd.DataFrame) -> Trajectory:
        """Inverse of :meth:`to_frame`."""
        return cls(**{name: frame[name].to_numpy(dtype=float) for name in COLUMNS})
