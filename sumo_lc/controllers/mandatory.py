"""A mandatory lane change: the ego's lane ends ahead (an acceleration lane, a lane drop).

Pure functions of where the lane ends (road-frame x of its end, :class:`LaneEnd`), the ego's
front bumper and speed. Three decisions:

* **Urgency** (:meth:`LaneEnd.urgency`), in [0, 1]: 0 while the remaining distance leaves
  more than :attr:`LaneEnd.horizon_m` beyond what the change still needs, rising linearly to 1
  where only that is left. What the change needs at speed v is its lateral move at that speed
  (v times :attr:`LaneEnd.change_s`) plus a comfortable stop (v^2 / (2 b)) plus the stop margin:
  from there on, a change not yet started could not be finished before the end without
  braking first.
* **Gap acceptance relaxed with urgency** (:meth:`LaneEnd.thresholds`): the time gaps and the
  TTC asked of the target lane shrink linearly with urgency to :attr:`LaneEnd.relaxed_share`
  of their nominal values (a merging driver takes a shorter gap the nearer the end is; never
  below that share: the safety monitor still vets every plan).
* **Stop before the end** (:meth:`LaneEnd.keep_lane_accel_mps2`): the keep-lane acceleration
  is capped by the constant deceleration that stops the front bumper
  :attr:`LaneEnd.stop_margin_m` before the end, once that deceleration reaches
  :attr:`LaneEnd.brake_onset_mps2`; at most the ego's braking limit. Braking at the constant
  deceleration v^2 / (2 (d - margin)) stops exactly at the margin (a closed form the tests
  integrate), so the ego never drives off its lane.
  :meth:`LaneEnd.too_late` says when a change can no longer start: its lateral move (at the
  ego's speed) would end past the stop point, and :meth:`LaneEnd.refusal` refuses a planned
  change whose footprint is still in the ending lane at the stop point (a planner that plans
  past the end as past a stopped obstacle may lay its move beyond it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.controllers.decision import GapThresholds


@dataclasses.dataclass(frozen=True)
class LaneEnd:
    """Where the ego's lane ends and how the ego treats that end.

    Attributes:
        end_x_m: road-frame x of the lane's end [m] (inf: the lane does not end).
        change_s: the duration of a lane change, for how far it needs [s].
        comfort_decel_mps2: b of the comfortable stop the urgency counts on [m/s^2].
        horizon_m: how far before the last point for a change urgency starts rising [m].
        stop_margin_m: how far before the end the ego's front stops [m].
        brake_onset_mps2: the stopping deceleration from which the ego brakes for the end
            [m/s^2].
        max_decel_mps2: the most the ego brakes for it [m/s^2].
        relaxed_share: the share of the nominal gap thresholds asked at urgency 1 [-].
    """

    end_x_m: float
    change_s: float = 4.0
    comfort_decel_mps2: float = 3.0
    horizon_m: float = 200.0
    stop_margin_m: float = 5.0
    brake_onset_mps2: float = 1.0
    max_decel_mps2: float = 6.0
    relaxed_share: float = 0.5

    @property
    def ends(self) -> bool:
        return math.isfinite(self.end_x_m)

    def remaining_m(self, front_x_m: float) -> float:
        """Distance from the ego's front bumper to the lane's end [m]."""
        return self.end_x_m - front_x_m

    def needed_m(self, speed_mps: float) -> float:
        """What a change started now still needs before the end at ``speed_mps``: its lateral
        move, a comfortable stop and the margin [m]."""
        return (speed_mps * self.change_s + speed_mps ** 2 / (2.0 * self.comfort_decel_mps2)
                + self.stop_margin_m)

    def urgency(self, front_x_m: float, speed_mps: float) -> float:
        """How urgent the change is, 0 to 1 (module docstring); 0 where the lane does not
        end."""
        if not self.ends:
            return 0.0
        spare = self.remaining_m(front_x_m) - self.needed_m(speed_mps)
        return min(max(1.0 - spare / self.horizon_m, 0.0), 1.0)

    def thresholds(self, nominal: GapThresholds, urgency: float) -> GapThresholds:
        """``nominal`` gap acceptance scaled down linearly with ``urgency`` to
        :attr:`relaxed_share` of it."""
        scale = 1.0 - (1.0 - self.relaxed_share) * min(max(urgency, 0.0), 1.0)
        return GapThresholds(nominal.min_time_gap_lead_s * scale,
                             nominal.min_time_gap_follow_s * scale, nominal.min_ttc_s * scale)

    def stopping_decel_mps2(self, front_x_m: float, speed_mps: float) -> float:
        """The constant deceleration that stops the front :attr:`stop_margin_m` before the
        end [m/s^2, positive] (inf once past that point while moving)."""
        room = self.remaining_m(front_x_m) - self.stop_margin_m
        if speed_mps <= 0.0:
            return 0.0
        return math.inf if room <= 0.0 else speed_mps ** 2 / (2.0 * room)

    def keep_lane_accel_mps2(self, front_x_m: float, speed_mps: float,
                             accel_mps2: float) -> float:
        """The keep-lane acceleration ``accel_mps2`` capped so that the ego stops before the
        end (module docstring)."""
        if not self.ends:
            return accel_mps2
        need = self.stopping_decel_mps2(front_x_m, speed_mps)
        if need < self.brake_onset_mps2:
            return accel_mps2
        return min(accel_mps2, -min(need, self.max_decel_mps2))

    def too_late(self, front_x_m: float, speed_mps: float) -> bool:
        """Whether a change started now would still be moving sideways past the stop point."""
        return self.ends and (speed_mps * self.change_s
                              > self.remaining_m(front_x_m) - self.stop_margin_m)

    def refusal(self, x_m: np.ndarray, y_m: np.ndarray, lane_width_m: float,
                ego_width_m: float, cg_to_front_m: float) -> str:
        """Why a planned change (CoM path ``x_m``, ``y_m`` in the road frame) is refused
        (empty: it is not): its footprint has not left the ending lane (y - width / 2 past the
        lane line at W / 2, heading aside) by the time its front reaches the stop point."""
        if not self.ends:
            return ""
        stop_x = self.end_x_m - self.stop_margin_m - cg_to_front_m
        past = np.flatnonzero(np.asarray(x_m) >= stop_x)
        if past.size == 0:
            return ""
        y_there = float(np.asarray(y_m)[past[0]])
        if y_there - 0.5 * ego_width_m >= 0.5 * lane_width_m:
            return ""
        return (f"the plan is still in the ending lane at its stop point (y = {y_there:.2f} m "
                f"{self.stop_margin_m:g} m before the end): planning again")
