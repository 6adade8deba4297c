"""The closed sets of a run's record: how a run ended, and whether a sweep job ran at all.

Both are string enums (``enum.StrEnum``), so their values are what the CSV files hold.
"""

from __future__ import annotations

import enum


class Outcome(enum.StrEnum):
    """How a run ended; the same meaning whichever controller drove the ego."""

    COMPLETED = "completed"
    """The ego settled on the target lane's centre (offset and heading in the settle band)
    for ``simulation.settle_time``."""
    COLLISION = "collision"
    """The ego's footprint overlapped another vehicle's (our oriented-rectangle check or
    SUMO's own)."""
    OFF_ROAD = "off_road"
    """A part of the ego's footprint went past the road's outer edge
    (:func:`~sumo_lc.kpi.phases.road_departure_m` > 0): control was lost, e.g. on a plant
    far from the MPC's model; the run ends there."""
    OFF_LANE_END = "off_lane_end"
    """A part of the ego's footprint still in its own lane went past that lane's end (an
    acceleration lane's; :func:`~sumo_lc.kpi.phases.lane_end_overrun_m` > 0): the ego drove
    off the end of a lane it had to leave; the run ends there."""
    NO_GAP = "no_gap"
    """The ego never left its lane before the end of the run."""
    TIMEOUT = "timeout"
    """The ego left its lane but did not settle on the target lane before the end."""
    CANCELLED = "cancelled"
    """The ego left its lane's centre band towards the target lane, never crossed the lane
    line, and ended settled back on its lane's centre (:func:`~sumo_lc.kpi.phases.
    unfinished_outcome`)."""
    ABORTED = "aborted"
    """The ego crossed into the target lane, then came back and ended settled on the origin
    lane's centre: the change was undone after the crossing."""
    EMERGENCY_STOP = "emergency_stop"
    """The ego braked harder than :data:`~sumo_lc.kpi.phases.EMERGENCY_DECEL_MPS2` and came
    to a standstill, without a collision and without completing the change."""
    INFEASIBLE_PLAN = "infeasible_plan"
    """The controller found no plan at the trigger and gave up."""
    SOLVER_FAILURE = "solver_failure"
    """Half a second of MPC fallbacks in a row."""


class CollisionCheck(enum.StrEnum):
    """Which check found a run's collision: sumo_lc's oriented rectangles (the stricter),
    SUMO's own collision detection, or both; empty without a collision."""

    NONE = ""
    OVERLAP = "overlap"
    SUMO = "sumo"
    BOTH = "both"


class RowStatus(enum.StrEnum):
    """Whether a sweep job produced a run (``ok``, whatever its outcome) or raised."""

    OK = "ok"
    FAILED = "failed"


class World(enum.StrEnum):
    """The traffic world of a run: what SUMO's background drivers run with.

    SUMO refuses LC2013 under the sublane model, so SUMO's LC2013 ego cannot share the world
    of the others: its background traffic runs LC2013 without the sublane model. Every other
    controller's run (sumo_lc's plant, SL2015) has the same background: SL2015 under the
    sublane model, with the same vehicles, departures and speeds on a seed.
    """

    SUBLANE = "sublane-sl2015"
    LC2013 = "lc2013-no-sublane"
