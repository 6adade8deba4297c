"""When and how a co-simulation run ends.

After each recorded step the loop asks :class:`RunEnding` whether to stop: on a collision (our
overlap check or SUMO's), the ego's footprint past the road's edge or past the end of its own
lane (an acceleration lane's), a controller giving up, a
failing solver (too many MPC fallbacks in a row), or completion (settled in the target lane,
then recording on until the PET against the target-lane follower is known). A run that stops
for none of these is classified from its recorded motion
(:func:`~sumo_lc.kpi.phases.unfinished_outcome`).
"""

from __future__ import annotations

import dataclasses
import math

import pandas as pd

from sumo_lc.config.sections import SimulationConfig
from sumo_lc.control.tracking import TrackingSample
from sumo_lc.controllers.interface import Action, EgoBody, Surroundings
from sumo_lc.geometry.frames import RoadEdges
from sumo_lc.kpi.outcomes import CollisionCheck, Outcome
from sumo_lc.kpi.phases import (
    LANE_END_TOLERANCE_M,
    crossed,
    lane_end_overrun_m,
    road_departure_m,
    settled,
    unfinished_outcome,
)
from sumo_lc.kpi.run import kinematics_from_positions

MAX_CONSECUTIVE_FALLBACKS = 25
"""Half a second of MPC fallbacks in a row ends the run as ``solver_failure``."""


@dataclasses.dataclass
class SettleWatch:
    """Completion: the ego has stayed in the settle band around the target lane's centre
    (:data:`~sumo_lc.kpi.phases.SETTLE_OFFSET_M`, :data:`~sumo_lc.kpi.phases.
    SETTLE_HEADING_RAD`, :func:`~sumo_lc.kpi.phases.settled`) for ``settle_time_s``."""

    lane_width_m: float
    settle_time_s: float
    since_s: float | None = None

    def done(self, time_s: float, body: EgoBody) -> bool:
        """Whether the ego, in the band or not at ``time_s``, has now held it long enough."""
        if not settled(body.y_m, body.yaw_rad, self.lane_width_m):
            self.since_s = None
            return False
        self.since_s = time_s if self.since_s is None else self.since_s
        return time_s - self.since_s >= self.settle_time_s - 1e-9


@dataclasses.dataclass
class PetWatch:
    """Keeps a completed run recording until the PET against the target-lane follower is
    known: the follower seen when the ego entered the lane (its centre past the lane line)
    has brought its front to where the ego's rear was then, or ``horizon_s`` has passed
    since completion (the KPIs then say the PET was cut off)."""

    horizon_s: float
    conflict_x_m: float | None = None
    follower_id: str = ""
    completed_s: float | None = None

    def entered(self, ego: EgoBody, sur: Surroundings) -> None:
        """The ego has just entered the target lane: watch the follower behind it, if any."""
        if sur.target_follower is not None:
            self.conflict_x_m = ego.rear_x_m
            self.follower_id = sur.target_follower.veh_id

    def observe(self, sur: Surroundings) -> None:
        """One more step: the watched follower may have reached the ego's entry point."""
        f = sur.target_follower
        if (self.conflict_x_m is not None and f is not None and f.veh_id == self.follower_id
                and f.front_x_m >= self.conflict_x_m):
            self.conflict_x_m = None  # reached: PET is in the record

    def completed(self, time_s: float) -> None:
        """The run completed at ``time_s``: the horizon counts from here."""
        self.completed_s = time_s

    def done(self, time_s: float) -> bool:
        """Whether the PET is known or cut off (only after :meth:`completed`)."""
        if self.conflict_x_m is None:
            return True
        return (self.completed_s is not None
                and time_s >= self.completed_s + self.horizon_s - 1e-9)


@dataclasses.dataclass(frozen=True)
class Ending:
    """How a run ended: its outcome, the collision partner and which check found the
    collision (both empty without one), and one line on why (empty when completed)."""

    outcome: Outcome
    collision_partner: str
    collision_check: CollisionCheck
    detail: str


class RunEnding:
    """Watches a run step by step for the reason it ends.

    Until the run stops, :attr:`outcome` is ``TIMEOUT`` (nothing decided yet) or
    ``COMPLETED`` (settled; still recording for the PET). A collision, then leaving the road,
    end even a completed run; a controller's give-up and a failing solver only end one not
    yet completed.
    """

    def __init__(self, lane_width_m: float, simulation: SimulationConfig,
                 edges: RoadEdges, lane_end_x_m: float = math.inf) -> None:
        """``edges``: the road's outer edge lines, road frame; ``lane_end_x_m``: road x where
        the ego's own lane ends (inf: it does not)."""
        self.lane_width_m = lane_width_m
        self.edges = edges
        self.lane_end_x_m = lane_end_x_m
        self.settle_time_s = simulation.settle_time
        self.record_after_s = simulation.record_after
        self.duration_s = simulation.duration
        self.outcome = Outcome.TIMEOUT
        self.partner = ""
        self.check = CollisionCheck.NONE
        self.detail = ""
        self.entered = False
        """Whether the ego's centre (as SUMO has it) has crossed into the target lane."""
        self.fallbacks_in_row = 0
        self.settle = SettleWatch(lane_width_m, simulation.settle_time)
        self.pet = PetWatch(simulation.pet_horizon)

    def stops(self, time_s: float, body: EgoBody, in_sumo: EgoBody, sur: Surroundings,
              sumo_partner: str, action: Action, sample: TrackingSample | None) -> bool:
        """Whether the run ends after the step at ``time_s``: ``body`` is the ego's true pose
        (the plant's, or SUMO's when SUMO drives; never what the sensors report), ``in_sumo``
        where SUMO has it, ``sumo_partner`` whom SUMO reports
        the ego colliding with (empty if no one), ``sample`` the MPC's step (None if it did
        not run)."""
        return (self._collided(time_s, sur.collision_partner or "", sumo_partner)
                or self._left_road(time_s, body)
                or self._off_lane_end(time_s, body)
                or self._gave_up(action)
                or self._solver_failed(time_s, sample)
                or self._completed_and_pet_known(time_s, body, in_sumo, sur))

    def _collided(self, time_s: float, ours: str, sumos: str) -> bool:
        self.partner = ours or sumos
        if not self.partner:
            return False
        self.check = (CollisionCheck.BOTH if ours and sumos
                      else CollisionCheck.OVERLAP if ours else CollisionCheck.SUMO)
        self.outcome = Outcome.COLLISION
        self.detail = f"collision with {self.partner} at t = {time_s:g} s"
        return True

    def _left_road(self, time_s: float, body: EgoBody) -> bool:
        beyond_m = road_departure_m(body.y_m, body.yaw_rad, body.length_m, body.width_m,
                                    body.cg_to_front_m, self.edges)
        if beyond_m <= 0.0:
            return False
        self.outcome = Outcome.OFF_ROAD
        self.detail = (f"left the road at t = {time_s:g} s: the footprint {beyond_m:.2f} m past "
                       f"its edge, at {body.speed_mps:.1f} m/s, heading "
                       f"{math.degrees(body.yaw_rad):+.0f} deg")
        return True

    def _off_lane_end(self, time_s: float, body: EgoBody) -> bool:
        if not math.isfinite(self.lane_end_x_m):
            return False
        beyond_m = lane_end_overrun_m(body.x_m, body.y_m, body.yaw_rad, body.length_m,
                                      body.width_m, body.cg_to_front_m, self.lane_end_x_m,
                                      self.lane_width_m)
        if beyond_m <= LANE_END_TOLERANCE_M:
            return False
        self.outcome = Outcome.OFF_LANE_END
        self.detail = (f"drove off the end of its lane at t = {time_s:g} s: the footprint "
                       f"{beyond_m:.2f} m past it, at {body.speed_mps:.1f} m/s")
        return True

    def _gave_up(self, action: Action) -> bool:
        if action.outcome is None or self.outcome is Outcome.COMPLETED:
            return False
        self.outcome, self.detail = action.outcome, action.note
        return True

    def _solver_failed(self, time_s: float, sample: TrackingSample | None) -> bool:
        self.fallbacks_in_row = (self.fallbacks_in_row + 1
                                 if sample and sample.command.fallback else 0)
        if (self.fallbacks_in_row < MAX_CONSECUTIVE_FALLBACKS
                or self.outcome is Outcome.COMPLETED):
            return False
        self.outcome = Outcome.SOLVER_FAILURE
        status = "none" if sample is None else sample.command.status.value
        self.detail = (f"{MAX_CONSECUTIVE_FALLBACKS} MPC fallbacks in a row up to "
                       f"t = {time_s:g} s (last status {status})")
        return True

    def _completed_and_pet_known(self, time_s: float, body: EgoBody, in_sumo: EgoBody,
                                 sur: Surroundings) -> bool:
        if not self.entered and crossed(in_sumo.y_m, self.lane_width_m):
            self.entered = True
            self.pet.entered(in_sumo, sur)
        self.pet.observe(sur)
        if self.outcome is not Outcome.COMPLETED and self.settle.done(time_s, body):
            self.outcome = Outcome.COMPLETED
            self.pet.completed(time_s)
        completed_s = self.pet.completed_s
        return (self.outcome is Outcome.COMPLETED and completed_s is not None
                and self.pet.done(time_s)
                and time_s >= completed_s + self.record_after_s - 1e-9)

    def final(self, frame: pd.DataFrame, action: Action | None) -> Ending:
        """How the run ended, given its recorded steps ``frame`` and the controller's last
        action; a run that stopped for none of the reasons above is classified from its
        motion (:func:`_unfinished`)."""
        outcome, detail = self.outcome, self.detail
        if outcome is Outcome.TIMEOUT:
            outcome, detail = _unfinished(frame, self.entered, self.lane_width_m,
                                          self.settle_time_s, self.duration_s, action)
        return Ending(outcome, self.partner, self.check, detail)


def _unfinished(frame: pd.DataFrame, entered: bool, lane_width_m: float, settle_time_s: float,
                duration_s: float, action: Action | None) -> tuple[Outcome, str]:
    """The outcome of a run that neither collided nor completed, from its recorded motion
    (:func:`~sumo_lc.kpi.phases.unfinished_outcome`, else ``timeout`` / ``no_gap``)."""
    t = frame["time"].to_numpy(dtype=float)
    x, y = frame["road_x"].to_numpy(dtype=float), frame["road_y"].to_numpy(dtype=float)
    motion = kinematics_from_positions(t, x, y)
    ending = unfinished_outcome(t, y, frame["road_yaw"].to_numpy(dtype=float),
                                motion.speed_mps, motion.ax_mps2, lane_width_m, settle_time_s)
    last = f" (last: {action.note})" if action is not None and action.note else ""
    if ending is Outcome.EMERGENCY_STOP:
        return ending, f"braked to a standstill within {duration_s:g} s{last}"
    if ending is not None:
        how = "after" if ending is Outcome.ABORTED else "before"
        return ending, f"back on the origin lane's centre {how} crossing the lane line{last}"
    if entered:
        return Outcome.TIMEOUT, f"not settled in the target lane within {duration_s:g} s"
    return Outcome.NO_GAP, f"never crossed into the target lane in {duration_s:g} s{last}"
