"""A time-sampled reference trajectory: what the planner hands to the tracking controller.

All arrays share one length and are sampled at ``time_s``; positions are in the ego frame of
docs/METHOD.md (origin at the ego's centre of mass at the trigger, x forward, y towards the target
lane) unless the producer says otherwise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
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
_ROW = {name: row for row, name in enumerate(COLUMNS)}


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
        n: int | None = None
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
        if not n:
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
        if type(time_s) is float and self.time_s.size > 1 and time_s <= self.time_s[-1]:
            return Trajectory.from_rows(self._interpolate_once(time_s))
        t = np.atleast_1d(np.asarray(time_s, dtype=float))
        values = self._interpolate(t, None)
        values[0] = t
        return Trajectory.from_rows(values)

    def _interpolate_once(self, t: float) -> np.ndarray:
        """:meth:`at` one time within the samples, as an (8, 1) array: the same operations
        as :meth:`_interpolate` on the one sample, without its array bookkeeping (called
        every control period)."""
        times = self.time_s
        hi = min(max(int(times.searchsorted(t, side="right")), 1), times.size - 1)
        lo = hi - 1
        w = (t - times[lo]) / (times[hi] - times[lo])
        w = max(min(w, 1.0), 0.0)
        table = self._table
        values = (table[:, lo] * (1.0 - w) + table[:, hi] * w)[:, np.newaxis]
        values[0] = t
        return values

    def columns_at(self, time_s: np.ndarray | float, columns: Sequence[str]) -> np.ndarray:
        """The rows ``columns`` (names of :data:`COLUMNS`) of ``at(time_s)``, as one
        ``(len(columns), n)`` float array [SI units of each column], without building a
        :class:`Trajectory`: the same numbers, for per-step code that needs only a few."""
        t = np.atleast_1d(np.asarray(time_s, dtype=float))
        rows = [_ROW[name] for name in columns]
        values = self._interpolate(t, rows)
        for k, row in enumerate(rows):
            if row == 0:
                values[k] = t
        return values

    def _interpolate(self, t: np.ndarray, rows: list[int] | None) -> np.ndarray:
        """Rows ``rows`` (default all) of the table interpolated at the 1-D times ``t``, with
        the straight-line extension past the end (the time row is left to the caller)."""
        times = self.time_s
        table = self._table
        if times.size == 1:
            values = np.repeat(table if rows is None else table[rows], t.size, axis=1)
        else:
            hi = np.searchsorted(times, t, side="right")
            np.minimum(hi, times.size - 1, out=hi)  # = np.clip(hi, 1, n - 1), without its
            np.maximum(hi, 1, out=hi)  # Python overhead
            lo = hi - 1
            w = (t - times[lo]) / (times[hi] - times[lo])
            np.minimum(w, 1.0, out=w)
            np.maximum(w, 0.0, out=w)
            if rows is None:
                values = table[:, lo] * (1.0 - w) + table[:, hi] * w  # exact at ends
            else:
                index = np.asarray(rows)[:, np.newaxis]
                values = table[index, lo] * (1.0 - w) + table[index, hi] * w
        if t.max() > times[-1]:
            beyond = t > times[-1]
            dt = t[beyond] - times[-1]
            v, psi = self.speed_mps[-1], self.heading_rad[-1]
            for k, row in enumerate(range(len(COLUMNS)) if rows is None else rows):
                if row == 1:  # x
                    values[k, beyond] = self.x_m[-1] + v * np.cos(psi) * dt
                elif row == 2:  # y
                    values[k, beyond] = self.y_m[-1] + v * np.sin(psi) * dt
                elif row in (4, 6, 7):  # curvature, a_x, a_y
                    values[k, beyond] = 0.0
        return values

    @cached_property
    def _table(self) -> np.ndarray:
        """All columns as rows of one array (heading unwrapped), for :meth:`at`."""
        rows = [getattr(self, name) for name in COLUMNS]
        rows[COLUMNS.index("heading_rad")] = self._continuous_heading
        return np.vstack(rows)

    @classmethod
    def from_rows(cls, values: np.ndarray, *, level: bool = False) -> Trajectory:
        """A trajectory from an (8, n) float array whose rows are :data:`COLUMNS`, in order.

        For per-step code: it skips the checks of ``__init__``, so the caller guarantees them
        (strictly increasing ``time_s``, finite values). The array becomes read-only.
        ``level``: the caller also guarantees a heading of 0 throughout (a straight reference
        along the road), which needs no unwrapping: ``values`` is then the interpolation's
        table itself (the table :attr:`_table` would build from it, the same floats).
        """
        values.setflags(write=False)  # its rows are views: read-only with it
        obj = object.__new__(cls)
        for name, row in zip(COLUMNS, values, strict=True):
            object.__setattr__(obj, name, row)
        if level:
            obj.__dict__["_table"] = values  # what the cached property would hold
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
