"""Lane-change phases from the ego's motion alone: one definition for every controller.

From the road-frame lateral offset y of the ego's centre of mass (0 on the origin lane's
centre, W on the target lane's) and its heading, sampled every step:

* **crossing**: the first sample at which y > W / 2 (the centre passes the lane line);
* **start**: the first sample of the last stretch before the crossing over which the ego moved
  towards the target lane faster than :data:`START_LATERAL_SPEED_MPS` (lateral speed as the
  forward difference of y from one sample to the next): from there it moved across without
  pausing until its centre passed the line. A drift that settles inside the lane (SUMO's
  sublane model may sit 0.95 m off the centre for seconds before it changes) is not part of
  the change; a change that begins anywhere in the lane starts where it began. The same rule
  for every controller, from the motion alone (a controller's trigger or plan time is
  reported separately, as ``trigger_time_s``);
* **end**: the first sample after the crossing from which |y - W| <= :data:`SETTLE_OFFSET_M`
  and |heading| <= :data:`SETTLE_HEADING_RAD` hold for ``hold_s`` (the run's
  ``simulation.settle_time``: the run is ``completed`` exactly when there is an end).

A run without a crossing made no lane change: its manoeuvre KPIs are NaN. The outcomes of
:class:`~sumo_lc.kpi.outcomes.Outcome` that depend on the motion use the same definitions
(``no_gap``: no crossing; ``timeout``: a crossing but no end; ``off_road``:
:func:`road_departure_m`; ``off_lane_end``: :func:`lane_end_overruns_m`), and so do the
outcomes of a change that did not complete (:func:`unfinished_outcome`:
``emergency_stop``, ``aborted``, ``cancelled``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.geometry.frames import RoadEdges
from sumo_lc.kpi.outcomes import Outcome

START_BAND_M = 0.1
"""Band around the origin lane's centre a cancelled or aborted change ends back in [m]."""
START_LATERAL_SPEED_MPS = 0.05
"""Lateral speed towards the target lane above which the ego is moving across [m/s]: a
twentieth of a lane change's typical peak (about 1 m/s), above what a lane-keeping ego drifts
at."""
SETTLE_OFFSET_M = 0.1
"""Band around the target lane's centre the change ends in [m]."""
SETTLE_HEADING_RAD = math.radians(1.0)
"""Heading band the change ends in [rad]."""
EMERGENCY_DECEL_MPS2 = 5.0
"""Deceleration beyond which braking is an emergency manoeuvre [m/s^2] (UN R157, ALKS, 5.2.5:
an emergency manoeuvre has a deceleration demand above 5 m/s^2)."""
CANCEL_REACH = 0.25
"""A cancelled change went at least this fraction of the lane width towards the target lane
(a wobble around the lane's centre is no change)."""
STANDSTILL_MPS = 0.1
"""Below this speed the ego stands still [m/s]."""


def road_departure_m(y_m: float, yaw_rad: float, length_m: float, width_m: float,
                     cg_to_front_m: float, edges: RoadEdges) -> float:
    """How far the ego's footprint reaches past the road's outer edges [m]: the larger of its
    corners' overshoots beyond the right and the left edge line of ``edges``; positive once
    a corner is off the road (``off_road``), else minus the clearance to the nearer edge.

    The footprint is the oriented rectangle of the body with its centre of mass at road y
    ``y_m`` and heading ``yaw_rad`` (``cg_to_front_m`` behind the front bumper).
    """
    # checked every step of every run: the corners' y in plain floats, not an OrientedBox
    sin, cos = math.sin(yaw_rad), math.cos(yaw_rad)
    front, rear = cg_to_front_m * sin, (cg_to_front_m - length_m) * sin
    half = 0.5 * width_m * abs(cos)
    low, high = y_m + min(front, rear) - half, y_m + max(front, rear) + half
    return max(edges.right_y_m - low, high - edges.left_y_m)


LANE_END_TOLERANCE_M = 0.1
"""How far past its lane's end a footprint corner may be before it is off the end [m]: SUMO
stops a car that cannot leave a lane that ends with its front bumper on the end of the
lane's shape, which the road frame's smoothed centre line (pinned there) reads within a few
centimetres."""


def lane_end_overruns_m(x_m: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray,
                        length_m: float, width_m: float, cg_to_front_m: float,
                        lane_end_x_m: float, lane_width_m: float) -> np.ndarray:
    """How far the ego's footprint reaches past the end of its own lane, at each sample [m]:
    the largest road x beyond ``lane_end_x_m`` of its corners that are still in that lane
    (right of its left line, y < W / 2); positive once such a corner is past the end
    (``off_lane_end``, beyond :data:`LANE_END_TOLERANCE_M`), else minus the remaining
    distance; -inf where the lane does not end or no corner is in it.

    The footprint is the oriented rectangle of the body with its centre of mass at road
    (``x_m``, ``y_m``) and heading ``yaw_rad`` (``cg_to_front_m`` behind the front bumper).
    """
    x, y, yaw = (np.asarray(v, dtype=float) for v in (x_m, y_m, yaw_rad))
    worst = np.full(np.broadcast(x, y, yaw).shape, -np.inf)
    if not math.isfinite(lane_end_x_m):
        return worst
    sin, cos = np.sin(yaw), np.cos(yaw)
    half = 0.5 * width_m
    for along in (cg_to_front_m, cg_to_front_m - length_m):
        for across in (half, -half):
            in_lane = y + along * sin + across * cos < 0.5 * lane_width_m
            past = x + along * cos - across * sin - lane_end_x_m
            worst = np.where(in_lane, np.maximum(worst, past), worst)
    return worst


def lane_end_overrun_m(x_m: float, y_m: float, yaw_rad: float, length_m: float,
                       width_m: float, cg_to_front_m: float, lane_end_x_m: float,
                       lane_width_m: float) -> float:
    """:func:`lane_end_overruns_m` of one pose (the run's ending checks it every step)."""
    return float(lane_end_overruns_m(np.array(x_m), np.array(y_m), np.array(yaw_rad),
                                     length_m, width_m, cg_to_front_m, lane_end_x_m,
                                     lane_width_m))


def crossed(y_m: float, lane_width_m: float) -> bool:
    """Whether a lateral offset is past the lane line (the crossing criterion)."""
    return y_m > 0.5 * lane_width_m


def settled(y_m: float, yaw_rad: float, lane_width_m: float) -> bool:
    """Whether the ego is in the settle band around the target lane's centre."""
    return abs(y_m - lane_width_m) <= SETTLE_OFFSET_M and abs(yaw_rad) <= SETTLE_HEADING_RAD


@dataclasses.dataclass(frozen=True)
class LaneChangePhases:
    """Sample indices of the phases (None: did not happen) and their times [s] (NaN)."""

    start_index: int | None
    crossing_index: int | None
    end_index: int | None
    start_s: float
    crossing_s: float
    end_s: float

    @property
    def made(self) -> bool:
        """Whether the ego crossed into the target lane."""
        return self.crossing_index is not None

    @property
    def duration_s(self) -> float:
        """End minus start [s] (NaN without an end)."""
        return self.end_s - self.start_s


def lane_change_phases(t_s: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray,
                       lane_width_m: float, hold_s: float = 0.0) -> LaneChangePhases:
    """The phases of the first lane change in a record (see the module docstring)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y_m, dtype=float)
    yaw = np.asarray(yaw_rad, dtype=float)
    over = np.flatnonzero(y > 0.5 * lane_width_m)
    if over.size == 0:
        return LaneChangePhases(None, None, None, math.nan, math.nan, math.nan)
    cross = int(over[0])
    if cross > 0:
        lateral_speed = np.diff(y[:cross + 1]) / np.diff(t[:cross + 1])  # sample k to k + 1
        slow = np.flatnonzero(~(lateral_speed > START_LATERAL_SPEED_MPS))
        start = int(slow[-1]) + 1 if slow.size else 0
    else:
        start = 0
    inside = (np.abs(y - lane_width_m) <= SETTLE_OFFSET_M) & (np.abs(yaw) <= SETTLE_HEADING_RAD)
    inside[:cross] = False
    end: int | None = None
    # stretches of settled samples: [first, last] index pairs
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
    for first, stop in zip(edges[::2], edges[1::2], strict=True):
        if t[stop - 1] - t[first] >= hold_s - 1e-9:
            end = int(first)
            break
    return LaneChangePhases(start, cross, end, float(t[start]), float(t[cross]),
                            float(t[end]) if end is not None else math.nan)


def unfinished_outcome(t_s: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray,
                       speed_mps: np.ndarray, ax_mps2: np.ndarray, lane_width_m: float,
                       hold_s: float) -> Outcome | None:
    """How a run that neither collided nor completed ended, from the motion alone (the
    same for every controller), or None when none of these applies (then ``no_gap`` or
    ``timeout``):

    * ``emergency_stop``: the ego braked harder than :data:`EMERGENCY_DECEL_MPS2` at some
      sample and stands still (below :data:`STANDSTILL_MPS`) at the last;
    * ``aborted``: it crossed the lane line and ends settled on the origin lane's centre
      (|y| <= :data:`START_BAND_M` and |heading| <= :data:`SETTLE_HEADING_RAD` held for
      ``hold_s``);
    * ``cancelled``: it moved at least :data:`CANCEL_REACH` of the lane width towards the
      target lane without crossing, and ends settled on the origin lane's centre as above.
    """
    if t_s.size == 0:
        return None
    if (np.nanmin(ax_mps2, initial=np.inf) < -EMERGENCY_DECEL_MPS2
            and speed_mps[-1] < STANDSTILL_MPS):
        return Outcome.EMERGENCY_STOP
    home = (np.abs(y_m) <= START_BAND_M) & (np.abs(yaw_rad) <= SETTLE_HEADING_RAD)
    away = np.flatnonzero(~home)
    if away.size == 0 or away[-1] == t_s.size - 1:
        return None  # never left, or not back
    if t_s[-1] - t_s[away[-1] + 1] < hold_s - 1e-9:
        return None  # back, but not settled for long enough
    if np.any(y_m > 0.5 * lane_width_m):
        return Outcome.ABORTED
    if np.any(y_m > CANCEL_REACH * lane_width_m):
        return Outcome.CANCELLED
    return None
