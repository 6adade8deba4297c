"""When to change lane, and how to follow the leader while the target lane is not free.

Pure functions of the step's :class:`~sumo_lc.cosim.perception.Surroundings`.
"""

from __future__ import annotations

import dataclasses
import math

from sumo_lc.controllers.interface import Neighbour, Surroundings


@dataclasses.dataclass(frozen=True)
class GapThresholds:
    """What the target lane must offer: time gaps [s] to its leader and follower, and TTC [s]."""

    min_time_gap_lead_s: float
    min_time_gap_follow_s: float
    min_ttc_s: float


@dataclasses.dataclass(frozen=True)
class GapVerdict:
    """Whether the target lane accepts the ego now, and if not, why (one line)."""

    accepted: bool
    reason: str


def _ttc(gap_m: float, closing_mps: float) -> float:
    return gap_m / closing_mps if closing_mps > 0 else math.inf


def accept_gap(
    surroundings: Surroundings, ego_speed_mps: float, thresholds: GapThresholds,
    horizon_s: float = 0.0,
) -> GapVerdict:
    """Gap acceptance on the target lane (time gaps and TTC to its leader and follower).

    Time gap to the target-lane leader = gap / ego speed; the follower's = gap / its speed;
    TTC only where the gap closes. The time gaps must hold now and still after ``horizon_s``
    (the lane change's expected duration) at today's speeds, so that a fast follower is not
    cut off while the ego is still moving over. A vehicle alongside (negative gap) rejects.
    """
    lead, follow = surroundings.target_leader, surroundings.target_follower
    if lead is not None:
        if lead.gap_m <= 0:
            return GapVerdict(False, f"{lead.veh_id} alongside in the target lane")
        closing = ego_speed_mps - lead.speed_mps
        gap = min(lead.gap_m, lead.gap_m - closing * horizon_s)
        time_gap = gap / max(ego_speed_mps, 0.1)
        if time_gap < thresholds.min_time_gap_lead_s:
            return GapVerdict(False, f"time gap {time_gap:.2f} s to target-lane leader "
                                     f"{lead.veh_id}")
        ttc = _ttc(lead.gap_m, closing)
        if ttc < thresholds.min_ttc_s:
            return GapVerdict(False, f"TTC {ttc:.2f} s to target-lane leader {lead.veh_id}")
    if follow is not None:
        closing = follow.speed_mps - ego_speed_mps
        gap = min(follow.gap_m, follow.gap_m - closing * horizon_s)
        time_gap = gap / max(follow.speed_mps, 0.1)
        if time_gap < thresholds.min_time_gap_follow_s:
            return GapVerdict(False, f"time gap {time_gap:.2f} s of target-lane follower "
                                     f"{follow.veh_id}")
        ttc = _ttc(follow.gap_m, closing)
        if ttc < thresholds.min_ttc_s:
            return GapVerdict(False, f"TTC {ttc:.2f} s of target-lane follower "
                                     f"{follow.veh_id}")
    return GapVerdict(True, "target lane free")


@dataclasses.dataclass(frozen=True)
class FollowingModel:
    """Intelligent Driver Model (Treiber et al. 2000) for keeping the lane behind the leader.

    Attributes: desired speed [m/s], time headway [s], standstill gap [m], maximum
    acceleration and comfortable deceleration [m/s^2].
    """

    desired_speed_mps: float
    time_headway_s: float = 1.5
    standstill_gap_m: float = 2.0
    max_accel_mps2: float = 1.5
    comfortable_decel_mps2: float = 3.0

    def acceleration(self, speed_mps: float, leader: Neighbour | None) -> float:
        """IDM acceleration [m/s^2] behind ``leader`` (free road when ``None``)."""
        free = 1.0 - (speed_mps / max(self.desired_speed_mps, 0.1)) ** 4
        if leader is None:
            return self.max_accel_mps2 * free
        closing = speed_mps - leader.speed_mps
        desired_gap = self.standstill_gap_m + max(
            0.0, speed_mps * self.time_headway_s
            + speed_mps * closing / (2.0 * math.sqrt(self.max_accel_mps2
                                                     * self.comfortable_decel_mps2)))
        gap = max(leader.gap_m, 0.1)
        return self.max_accel_mps2 * (free - (desired_gap / gap) ** 2)
