"""How long and by how much a motion exceeded the planner's limits on |a_x|, |a_y| and speed.

The planner bounds its plan by |a_x| <= ax_max (Eq. 32), |a_y| <= min(mu g, ay_max)
(Eq. 30, 31) and speed <= vmax (Eq. 33). The MPC bounds only its commands, not the motion
they drive, and a reference need not come from the planner (the lane-keeping reference of a
car-following model): these KPIs measure both the driven motion and the reference against
the same limits.

A series sampled at times t_k is held from each sample to the next (zero-order hold, as the
controller's commands are); the last sample for as long as the step before it. The excess of a
sample is max(|value| - limit, 0); the excess time is the summed duration of the samples with
a positive excess, the excess maximum the largest excess (0 when the limit is never exceeded).
NaN samples (no reference at that step) count as within the limit; a series with no finite
sample gives NaN for both.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.planning.config import PlannerConfig


@dataclasses.dataclass(frozen=True)
class MotionLimits:
    """The planner's bounds on the motion (SI units)."""

    ax_mps2: float
    """ax_max of Eq. 32 (braking included)."""
    ay_mps2: float
    """min(mu g, ay_max) of Eq. 30, 31."""
    speed_mps: float
    """vmax of Eq. 33."""

    @classmethod
    def of_planner(cls, planner: PlannerConfig) -> MotionLimits:
        """The limits the ``[planner]`` table imposes on its plan."""
        return cls(planner.ax_max, planner.lateral_accel_limit_mps2, planner.v_max)


@dataclasses.dataclass(frozen=True)
class Excess:
    """How one series exceeded its limit: for how long [s] and by how much at most (the
    series' unit)."""

    time_s: float
    max: float


@dataclasses.dataclass(frozen=True)
class LimitExcess:
    """How one motion (driven or planned) exceeded :class:`MotionLimits`; the names are the
    KPIs' (a prefix such as ``plan_`` aside)."""

    ax_excess_time_s: float
    ax_excess_max_mps2: float
    ay_excess_time_s: float
    ay_excess_max_mps2: float
    speed_excess_time_s: float
    speed_excess_max_mps: float

    def kpi_fields(self, prefix: str = "") -> dict[str, float]:
        """The figures as KPI fields, ``prefix`` before every name."""
        return {f"{prefix}{name}": value for name, value in dataclasses.asdict(self).items()}

    @classmethod
    def of_kpis(cls, kpis: object, prefix: str = "") -> LimitExcess:
        """The figures back from KPIs that hold them under ``prefix`` (:meth:`kpi_fields`)."""
        return cls(**{f.name: getattr(kpis, f"{prefix}{f.name}")
                      for f in dataclasses.fields(cls)})

    def violations(self, limits: MotionLimits) -> list[str]:
        """One line per limit exceeded: what, against which key, for how long, by how much."""
        lines = []
        for name, key, limit, unit, time_s, excess in (
                ("|a_x|", "planner.ax_max", limits.ax_mps2, "m/s^2", self.ax_excess_time_s,
                 self.ax_excess_max_mps2),
                ("|a_y|", "min(mu g, planner.ay_max)", limits.ay_mps2, "m/s^2",
                 self.ay_excess_time_s, self.ay_excess_max_mps2),
                ("speed", "planner.v_max", limits.speed_mps, "m/s", self.speed_excess_time_s,
                 self.speed_excess_max_mps)):
            if time_s > 0.0 or excess > 0.0:
                lines.append(f"{name} above {key} = {limit:.3g} {unit} for {time_s:.2f} s, "
                             f"by up to {excess:.3g} {unit}")
        return lines


NO_LIMITS = LimitExcess(*(math.nan,) * 6)
"""The figures when there are no limits to measure against."""


def step_durations_s(t_s: np.ndarray) -> np.ndarray:
    """How long each sample holds [s]: until the next one; the last as long as the one before
    it (0 for a single sample)."""
    if t_s.size < 2:
        return np.zeros(t_s.size)
    dt = np.diff(t_s)
    return np.append(dt, dt[-1])


def limit_excess(t_s: np.ndarray, values: np.ndarray, limit: float) -> Excess:
    """How long [s] and by how much at most |``values``| exceeded ``limit`` (module docstring:
    zero-order hold, NaN samples within the limit, NaN if no sample is finite)."""
    finite = np.isfinite(values)
    if not finite.any():
        return Excess(math.nan, math.nan)
    excess = np.where(finite, np.abs(np.where(finite, values, 0.0)) - limit, 0.0)
    over = excess > 0.0
    return Excess(float(step_durations_s(t_s)[over].sum()), float(max(excess.max(), 0.0)))


def motion_excess(t_s: np.ndarray, ax_mps2: np.ndarray, ay_mps2: np.ndarray,
                  speed_mps: np.ndarray, limits: MotionLimits) -> LimitExcess:
    """:func:`limit_excess` of a_x, a_y and speed against their :class:`MotionLimits`."""
    ax = limit_excess(t_s, ax_mps2, limits.ax_mps2)
    ay = limit_excess(t_s, ay_mps2, limits.ay_mps2)
    speed = limit_excess(t_s, speed_mps, limits.speed_mps)
    return LimitExcess(ax.time_s, ax.max, ay.time_s, ay.max, speed.time_s, speed.max)

