"""The scripted cut-in car of ``[cut_in]``: where it enters, and its pose at any time.

The car enters with leader and ego in the ego's lane, its rear bumper ``cut_in.gap`` ahead
of the ego's front bumper (ahead of the leader), and holds ``cut_in.speed`` along the road:
SUMO keeps it there as it keeps the leader (speed mode 0, no lane changes of its own). From
``cut_in.time`` on, the loop places it every step where :meth:`CutInMotion.front_pose_at`
says (:meth:`~sumo_lc.cosim.sumo.facade.SumoSession.move_front_to`): its front bumper moves
one lane width W to the left over ``cut_in.duration`` T along the minimum-jerk profile
y = W s(u), s(u) = 10 u^3 - 15 u^4 + 6 u^5, u = (t - cut_in.time) / T (zero lateral speed
and acceleration at both ends; peak lateral speed 15 W / (8 T)), heading atan2(dy/dt,
speed), and then drives on along the target lane's centre. Its centre crosses the lane line,
and perception starts counting it in the target lane, about half-way through. It reacts to
no one: a cut-in the ego has to deal with.

Everything is in the road frame of :func:`~sumo_lc.cosim.sumo.network.ego_frame_at` (x along
the ego lane from its start, y to its left) on the simulation clock. Pure: no SUMO calls.
"""

from __future__ import annotations

import dataclasses
import math

from sumo_lc.config.scenario import Scenario
from sumo_lc.config.sections import CutInConfig
from sumo_lc.cosim.sumo.routes import VehicleStart
from sumo_lc.errors import ScenarioError


def lateral_fraction(u: float) -> tuple[float, float]:
    """The minimum-jerk profile s(u) = 10 u^3 - 15 u^4 + 6 u^5 and ds/du at ``u``, clipped to
    [0, 1] (before the move: 0, after it: 1, both with zero slope)."""
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2), 30.0 * u**2 * (1.0 - u) ** 2


def cut_in_start(scenario: Scenario) -> VehicleStart | None:
    """Where the cut-in car enters (the ego's lane ``road.ego_lane``, front bumper lane
    position [m]); None without one (``cut_in.time`` = -1)."""
    cut = scenario.cut_in
    if not cut.enabled:
        return None
    return VehicleStart(front_pos_m=scenario.simulation.ego_start + cut.gap + cut.length,
                        speed_mps=cut.speed, length_m=cut.length, width_m=cut.width,
                        lane_index=scenario.road.ego_lane)


def check_cut_in(scenario: Scenario, road_length_m: float) -> None:
    """Refuse a cut-in the scenario cannot hold, with one line naming the keys: a car that
    does not start ahead of the leader, a move before it enters, a leader that would run into
    it before it has left the ego's lane, a road too short for it."""
    cut, leader, sim = scenario.cut_in, scenario.leader, scenario.simulation
    if not cut.enabled:
        return
    leader_end = leader.gap + leader.length
    ahead = cut.gap - leader_end
    where = scenario.name
    if ahead <= 0.0:
        raise ScenarioError(
            f"{where}: cut_in.gap = {cut.gap!r} m: expected more than leader.gap + "
            f"leader.length = {leader_end:g} m (the cut-in car starts ahead of the leader)")
    if cut.time < sim.warmup:
        raise ScenarioError(
            f"{where}: cut_in.time = {cut.time!r} s is before the cut-in car enters at "
            f"simulation.warmup = {sim.warmup!r} s: expected at least {sim.warmup!r} s")
    left_s = cut.time + cut.duration
    if leader.speed > cut.speed and sim.warmup + ahead / (leader.speed - cut.speed) < left_s:
        meet = sim.warmup + ahead / (leader.speed - cut.speed)
        raise ScenarioError(
            f"{where}: the leader (leader.speed = {leader.speed!r} m/s) reaches the cut-in car "
            f"(cut_in.speed = {cut.speed!r} m/s, {ahead:g} m ahead) at t = {meet:.2f} s, "
            f"before it has left the ego's lane at cut_in.time + cut_in.duration = "
            f"{left_s:g} s: expected a faster or farther cut-in car, or an earlier cut-in")
    end_m = sim.ego_start + cut.gap + cut.length + cut.speed * sim.duration
    if end_m > road_length_m:
        raise ScenarioError(
            f"{where}: the road ({road_length_m:g} m) is too short for the cut-in car: at "
            f"cut_in.speed = {cut.speed:g} m/s from {cut.gap:g} m ahead of the ego it reaches "
            f"{end_m:g} m within simulation.duration = {sim.duration:g} s")


@dataclasses.dataclass(frozen=True)
class CutInMotion:
    """The cut-in car's scripted motion (see the module docstring).

    Attributes:
        config: the scenario's ``[cut_in]``.
        lane_width_m: W, from the ego lane's centre to the target lane's [m].
        start_front_x_m: its front bumper's x at ``start_time_s`` [m].
        start_time_s: when it was there [s].
    """

    config: CutInConfig
    lane_width_m: float
    start_front_x_m: float
    start_time_s: float

    def moving(self, time_s: float) -> bool:
        """Whether the loop places the car at ``time_s`` (from ``cut_in.time`` on)."""
        return time_s >= self.config.time - 1e-9

    def front_pose_at(self, time_s: float) -> tuple[float, float, float]:
        """Its front bumper (x [m], y [m]) and heading [rad] in the road frame at ``time_s``."""
        c = self.config
        x = self.start_front_x_m + c.speed * (time_s - self.start_time_s)
        share, slope = lateral_fraction((time_s - c.time) / c.duration)
        return (x, self.lane_width_m * share,
                math.atan2(self.lane_width_m * slope / c.duration, c.speed))
