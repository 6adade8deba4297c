"""The closed loop of a Bezier lane change: re-plan, monitor, cancel, abort, brake.

With ``planner.replan_period`` > 0 a Bezier controller no longer follows its first plan
blindly. Every control period of the manoeuvre the :class:`ChangeSupervisor`

1. feeds the acceleration estimator and asks the safety monitor
   (:func:`sumo_lc.controllers.monitor.check`, RSS against the predicted leader and
   target-lane vehicles) about the rest of its reference;
2. acts on the verdict: EMERGENCY_BRAKE brakes on the planned path to a stop (the stop
   re-anchored on the ego every period, :func:`~sumo_lc.controllers.references.stop_on_path`);
   REPLAN_SPEED re-times the path, braking down to the speed of the vehicle ahead that is
   too close; CANCEL or ABORT during the change weighs the options
   (:meth:`ChangeSupervisor._least_bad`): a return to the origin lane's centre (the quintic
   of :mod:`sumo_lc.planning.lateral_return`, continuous with the reference) braking firmly
   or hard behind the leader, finishing the change, or braking to a stop on the path. They
   are ranked by what each risks (:class:`Risk`: nobody behind braking beyond its vType's
   ``decel`` with the ego's margin ahead kept, then someone behind braking within its
   ``emergencyDecel``, then the margin ahead lost, then a collision), from the braking each
   asks of the vehicles behind (their Krauss response) and the ego's predicted worst margin
   to the vehicles ahead over the monitor's horizon (:func:`choose_option`); a return into
   an origin lane that ends (a mandatory change) is not taken when the ego could no longer
   stop before its end (a return there brakes to stop before it);
3. otherwise re-plans the change from the current reference state every re-plan period, and
   at once when the situation departs from what the plan assumed (the leader's speed by more
   than :data:`DEPARTURE_SPEED_MPS`, another target-lane leader), keeping the re-plan only if
   the monitor finds it safe.

Every re-plan starts from the reference's state at the switch, so position, heading,
curvature and speed are continuous (:mod:`sumo_lc.planning.replan`). What the supervisor
decided, and why, is the step's phase and note; the counts go into the run's summary.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers import monitor
from sumo_lc.controllers.interface import Neighbour, Observation, Phase, Surroundings
from sumo_lc.controllers.lane_change import lateral_move_end_s
from sumo_lc.controllers.mandatory import LaneEnd
from sumo_lc.controllers.monitor import Decision, MonitorVerdict
from sumo_lc.controllers.references import placed_at, retimed, stop_on_path, towards_speed
from sumo_lc.controllers.tactical import entering
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning.replan import StartState
from sumo_lc.planning.trajectory import Trajectory

DEPARTURE_SPEED_MPS = 1.0
"""A leader whose speed differs this much from what the plan assumed triggers a re-plan."""
SPEED_ADAPTATION_DECEL_MPS2 = 3.0
"""Deceleration of a speed re-plan (REPLAN_SPEED, an abort behind a vehicle ahead) [m/s^2]:
firm but not an emergency (SUMO's default vType decelerates at 4.5)."""


MARGIN_TIE_M = 0.5
"""Options whose predicted worst margins ahead differ by less than this [m] are equally good
(the one preferred is taken), and a margin down to minus this counts as kept
(:class:`Risk`)."""
EXCESS_TOLERANCE_MPS = 1.0
"""A vehicle behind predicted to shed less than this [m/s] beyond its normal braking counts as
within it (:class:`Braking`): the Krauss prediction brakes in 0.1 s steps, and one step at
SUMO's emergencyDecel of 9 m/s^2 sheds 0.45 m/s beyond a decel of 4.5, which SUMO's dawdling
drivers (sigma 0.5) do not reliably show."""


class Mode(enum.Enum):
    """What the supervised manoeuvre is doing."""

    CHANGE = "change"
    CANCEL = "cancel"
    ABORT = "abort"
    EMERGENCY = "emergency"


_TRACKING = {Mode.CHANGE: "tracking the plan", Mode.CANCEL: "returning to the origin lane",
             Mode.ABORT: "finishing the change", Mode.EMERGENCY: "braking to a stop"}
"""The note of a step without a new decision (a decision's note is its own step's)."""


_PHASES = {Mode.CHANGE: Phase.LANE_CHANGE, Mode.CANCEL: Phase.CANCEL, Mode.ABORT: Phase.ABORT,
           Mode.EMERGENCY: Phase.EMERGENCY_BRAKE}


@dataclasses.dataclass(frozen=True)
class Assumptions:
    """What a plan assumed about the others: the leader's speed, the target-lane leader."""

    leader_speed_mps: float
    target_leader_id: str

    @classmethod
    def of(cls, obs: Observation) -> Assumptions:
        sur = obs.surroundings
        return cls(sur.leader.speed_mps if sur.leader else math.nan,
                   sur.target_leader.veh_id if sur.target_leader else "")

    def departed(self, obs: Observation) -> str:
        """Why the situation no longer is what was assumed ('' if it still is)."""
        now = Assumptions.of(obs)
        if (math.isfinite(now.leader_speed_mps) and math.isfinite(self.leader_speed_mps)
                and abs(now.leader_speed_mps - self.leader_speed_mps) > DEPARTURE_SPEED_MPS):
            return (f"leader speed {now.leader_speed_mps:.1f} m/s, planned for "
                    f"{self.leader_speed_mps:.1f}")
        if now.target_leader_id and now.target_leader_id != self.target_leader_id:
            return f"new target-lane leader {now.target_leader_id}"
        return ""


@dataclasses.dataclass(frozen=True)
class ClosedLoopStats:
    """What the supervisor did in one run."""

    replans: int
    replan_times_s: tuple[float, ...]
    decisions: dict[str, int]
    """How often the monitor's verdict switched to each decision (``Decision`` values)."""

    @classmethod
    def merged(cls, parts: list[ClosedLoopStats]) -> ClosedLoopStats:
        """Several manoeuvres of one run (a cancel, then another try) as one."""
        decisions: collections.Counter[str] = collections.Counter()
        for part in parts:
            decisions.update(part.decisions)
        return cls(sum(p.replans for p in parts),
                   tuple(t for p in parts for t in p.replan_times_s), dict(decisions))

    @property
    def replan_time_median_s(self) -> float:
        return float(np.median(self.replan_times_s)) if self.replan_times_s else math.nan

    @property
    def replan_time_p99_s(self) -> float:
        return (float(np.percentile(self.replan_times_s, 99)) if self.replan_times_s
                else math.nan)


class Manoeuvre(Protocol):
    """What the supervisor needs of a plan: samples in its start's frame, and when its
    collision-avoidance curve ends (0 without one)."""

    @property
    def collision_avoidance_time_s(self) -> float: ...

    def sample(self, dt_s: float, tail_s: float = 0.0) -> Trajectory: ...


Replanner = Callable[[StartState, float, "Neighbour | None", "Manoeuvre | None"], Manoeuvre]
"""``(start, target_y_m, leader, previous) -> plan`` in the start's frame: the Bezier
controller's :func:`~sumo_lc.planning.replan.replan` with its settings; ``leader`` is the
leader to avoid (None after the joint and for a cancel), ``previous`` seeds the GA."""


class ChangeSupervisor:
    """Drives one lane change in the closed loop (see the module docstring).

    Built when the first plan is accepted; :meth:`step` answers every period until
    :attr:`finished` (the reference's lateral move is over: in the target lane after a
    change or an abort, in the origin lane after a cancel).
    """

    def __init__(self, reference: Trajectory, plan: Manoeuvre, obs: Observation,
                 replan: Replanner, *, lane_width_m: float, step_s: float,
                 replan_period_s: float, tail_s: float, config: MonitorConfig,
                 max_brake_mps2: float, collision_avoidance_end_s: float,
                 leader_margin_m: float, estimator: monitor.AccelerationEstimator,
                 entry_speed: Callable[[Observation], float] | None = None,
                 accelerate_from_s: float | None = None,
                 ax_max_mps2: float = 2.0, ay_max_mps2: float = 4.0,
                 refuse: Callable[[Trajectory], str] | None = None,
                 origin_lane_end: LaneEnd | None = None) -> None:
        """``entry_speed(obs)``: the speed to enter the target lane at
        (:func:`~sumo_lc.controllers.tactical.entry_speed_mps`; None: the plan's own); from
        ``accelerate_from_s`` on (None: the joint, the end of the collision avoidance) the
        ego accelerates towards it at ``ax_max_mps2``, keeping the path's |kappa| v^2 within
        ``ay_max_mps2``; every re-plan keeps that time. ``refuse(reference)``: why a re-plan
        of the change may not be adopted besides the monitor's conflicts (empty: it may; the
        mandatory change's :meth:`~sumo_lc.controllers.mandatory.LaneEnd.refusal` of a path
        still in the ending lane at its stop point). ``origin_lane_end``: where the origin lane
        ends (a mandatory change): a cancel returns to it only if it can stop before that end
        (:meth:`_return_into_ending_lane`)."""
        self._refuse = refuse
        self._origin_lane_end = origin_lane_end
        self._entry_speed = entry_speed
        self._accelerate_from_s = (collision_avoidance_end_s if accelerate_from_s is None
                                   else min(accelerate_from_s, collision_avoidance_end_s))
        self.ax_max_mps2 = ax_max_mps2
        self.ay_max_mps2 = ay_max_mps2
        self.collision_avoidance_end_s = collision_avoidance_end_s
        reference = self._entering(reference, obs)
        self.reference = reference
        self.plan = plan
        self.origin_x_m = float(reference.x_m[0])
        self.mode = Mode.CHANGE
        self.target_y_m = lane_width_m
        self.lane_width_m = lane_width_m
        self.step_s = step_s
        self.replan_period_s = replan_period_s
        self.tail_s = tail_s
        self.config = config
        self.max_brake_mps2 = max_brake_mps2
        self.leader_margin_m = leader_margin_m
        self._replan = replan
        self.end_s = lateral_move_end_s(reference, self.target_y_m)
        self.assumed = Assumptions.of(obs)
        self.estimator = estimator
        self._next_replan_s = obs.time_s + replan_period_s
        self._last_decision = Decision.CONTINUE
        self._decisions: collections.Counter[str] = collections.Counter()
        self._replan_times: list[float] = []
        self._replans = 0
        self.note = "plan accepted"
        self._now_s = obs.time_s
        self._braking_path = reference

    @property
    def finished(self) -> bool:
        """Whether the lateral move is over (the caller then keeps the lane it ended in)."""
        return self.mode is not Mode.EMERGENCY and self._now_s >= self.end_s

    @property
    def phase(self) -> Phase:
        return _PHASES[self.mode]

    def stats(self) -> ClosedLoopStats:
        return ClosedLoopStats(self._replans, tuple(self._replan_times), dict(self._decisions))

    def step(self, obs: Observation) -> Trajectory:
        """The reference to track from this period on."""
        self._now_s = t = obs.time_s
        accelerations = self.estimator.estimates()
        if self.mode is Mode.EMERGENCY:
            self.reference = stop_on_path(self._braking_path, t, obs.ego.x_m,
                                          obs.ego.speed_mps, self.max_brake_mps2)
            return self.reference
        if t >= self.end_s:
            return self.reference
        self.note = _TRACKING[self.mode]
        verdict = self._check(self.reference, obs, accelerations)
        self._count(verdict.decision)
        if verdict.decision is Decision.EMERGENCY_BRAKE:
            self._braking_path = self.reference
            self.reference = stop_on_path(self.reference, t, obs.ego.x_m, obs.ego.speed_mps,
                                          self.max_brake_mps2)
            self.mode = Mode.EMERGENCY
            self.note = f"emergency brake: {verdict.reason}"
        elif (verdict.decision in (Decision.CANCEL, Decision.ABORT)
              and self.mode is Mode.CHANGE):
            self._least_bad(obs, accelerations, verdict)
        elif verdict.decision in (Decision.REPLAN_SPEED, Decision.ABORT, Decision.CANCEL):
            # CANCEL here: already cancelling or aborting; adapt the speed as for an abort
            escaped = (verdict.decision is Decision.REPLAN_SPEED
                       and verdict.conflict is not None
                       and verdict.conflict.role is monitor.Role.LEADER
                       and self.mode is Mode.CHANGE
                       and self._replan_change(obs, accelerations, verdict.reason))
            if not escaped:
                self._adapt_speed(obs, verdict)
        elif verdict.decision is Decision.CONTINUE:
            why = self.assumed.departed(obs)
            if self.mode is not Mode.CANCEL and (why or t >= self._next_replan_s - 1e-9):
                self._replan_change(obs, accelerations, why or "periodic re-plan")
        return self.reference

    # ------------------------------------------------------------------ decisions
    def _check(self, reference: Trajectory, obs: Observation,
               accelerations: dict[str, float],
               target_y_m: float | None = None) -> MonitorVerdict:
        """The monitor on ``reference`` until its move to ``target_y_m`` (default the
        current target) ends."""
        target = self.target_y_m if target_y_m is None else target_y_m
        seen = (with_origin_leader(obs.surroundings, self.lane_width_m)
                if self.mode is Mode.CANCEL else obs.surroundings)
        return monitor.check(reference, obs.time_s, obs.ego, seen, accelerations,
                             self.lane_width_m, self.config,
                             end_s=lateral_move_end_s(reference, target),
                             leader_margin_m=self.leader_margin_m)

    def _count(self, decision: Decision) -> None:
        if decision is not self._last_decision and decision is not Decision.CONTINUE:
            self._decisions[decision.value] += 1
        self._last_decision = decision

    def _least_bad(self, obs: Observation, accelerations: dict[str, float],
                   verdict: MonitorVerdict) -> None:
        """Cancel (return, braking firmly or hard), abort (finish the change) or brake to a
        stop on the path, by what each risks (:func:`choose_option`): the braking it asks of
        the vehicles behind (:func:`~sumo_lc.controllers.monitor.imposed_braking` against
        their vType's ``decel`` and ``emergencyDecel``) and the ego's own predicted worst
        margin and gap to the vehicles ahead over the monitor's horizon
        (:attr:`~sumo_lc.controllers.monitor.MonitorVerdict.ahead_margin_m`)."""
        options = self._options(obs, accelerations)
        chosen = choose_option(options)
        listing = ", ".join(o.describe() for o in options)
        if chosen.mode is Mode.CANCEL:
            assert chosen.plan is not None  # a cancel carries its return
            self._adopt(chosen.reference, chosen.plan, 0.0, obs)
        elif chosen.mode is Mode.EMERGENCY:
            self._braking_path = self.reference
            self.reference = chosen.reference
        self.mode = chosen.mode
        self.note = (f"{chosen.name} (by imposed braking and margin: {listing}): "
                     f"{verdict.reason}")

    def _options(self, obs: Observation, accelerations: dict[str, float]) -> list[ChangeOption]:
        """The options of :meth:`_least_bad`, each with the braking it imposes behind and the
        ego's margin ahead over the monitor's horizon."""
        options: list[ChangeOption] = []
        candidate = self._planned(obs, 0.0, None, None)
        returning = dataclasses.replace(
            obs, surroundings=with_origin_leader(obs.surroundings, self.lane_width_m))
        leader = returning.surroundings.leader
        if candidate is not None:
            returned, plan = candidate
            for name, decel in (("cancel", SPEED_ADAPTATION_DECEL_MPS2),
                                ("cancel braking hard", self.max_brake_mps2)):
                # the return eases the change's acceleration out: it may speed up past the
                # leader's speed after its start
                cap = (leader.speed_mps if leader is not None
                       and leader.speed_mps < float(returned.speed_mps.max()) else None)
                reference = (retimed(returned, obs.time_s, cap, decel) if cap is not None
                             else returned)
                reference, why_not = self._return_into_ending_lane(reference, obs, decel,
                                                                   cap is not None)
                late_s = obs.time_s + self.config.response_time
                # braking begun late, never speeding up (the reference holds a speed below
                # the cap): towards the lower of the cap and the return's speed then
                judged = (towards_speed(returned, late_s, min(cap, float(returned.columns_at(
                    late_s, ("speed_mps",))[0, 0])), decel) if cap is not None else reference)
                options.append(self._option(name, Mode.CANCEL, reference, plan, returning,
                                            accelerations, math.inf, why_not, judged))
        finishing = self._option("abort", Mode.ABORT, self.reference, self.plan, obs,
                                 accelerations, self.end_s)
        if self._origin_lane_end is not None and self._origin_lane_end.ends:
            options.insert(0, finishing)  # out of a lane that ends: finishing comes first
        else:
            options.append(finishing)
        stop = stop_on_path(self.reference, obs.time_s, obs.ego.x_m, obs.ego.speed_mps,
                            self.max_brake_mps2)
        judged = towards_speed(self.reference, obs.time_s + self.config.response_time, 0.0,
                               self.max_brake_mps2)
        options.append(self._option("emergency brake", Mode.EMERGENCY, stop, None, obs,
                                    accelerations, math.inf, judged=judged))
        return options

    def _option(self, name: str, mode: Mode, reference: Trajectory, plan: Manoeuvre | None,
                obs: Observation, accelerations: dict[str, float], end_s: float,
                why_not: str = "", judged: Trajectory | None = None) -> ChangeOption:
        """One option: the monitor's margin ahead until ``end_s`` and the braking it imposes
        on the vehicles behind (:func:`imposed_behind`). A braking option's margin is that
        of ``judged``, its braking begun ``monitor.response_time`` later: the ego's
        deceleration builds up at the MPC's jerk limit behind the actuator's lag, so a
        reference braking at once is reached about that late (its imposed braking is the
        reference's own, braking at once: the worse case for the vehicles behind)."""
        verdict = monitor.check(reference if judged is None else judged, obs.time_s, obs.ego,
                                obs.surroundings, accelerations, self.lane_width_m,
                                self.config, end_s=end_s, leader_margin_m=self.leader_margin_m)
        return ChangeOption(name, mode, reference, plan, verdict.ahead_margin_m, not why_not,
                            why_not, imposed_behind(reference, obs, self.lane_width_m,
                                                    self.config), verdict.ahead_gap_m)

    def _return_into_ending_lane(self, reference: Trajectory, obs: Observation,
                                 decel_mps2: float, braking: bool) -> tuple[Trajectory, str]:
        """A cancel's ``reference`` (braking at ``decel_mps2`` [m/s^2] if ``braking``) into
        an origin lane that ends: braking to stop its front the lane end's stop margin before
        the end once that takes :attr:`~sumo_lc.controllers.mandatory.LaneEnd.brake_onset_mps2`
        or more (as the keep-lane speed does); and why the return is not allowed (empty: it
        is) when that takes more than ``decel_mps2``: it would drive off the end."""
        end = self._origin_lane_end
        if end is None or not end.ends:
            return reference, ""
        need = end.stopping_decel_mps2(obs.ego.front_x_m, obs.ego.speed_mps)
        if need > decel_mps2:
            remaining = end.remaining_m(obs.ego.front_x_m)
            where = (f"ends {remaining:.1f} m ahead" if remaining > 0.0
                     else "has ended beside the ego")
            return reference, (f"the origin lane {where}: stopping before its end needs "
                               f"{need:.1f} > {decel_mps2:g} m/s^2")
        if need < end.brake_onset_mps2:
            return reference, ""
        return retimed(reference, obs.time_s, 0.0, decel_mps2 if braking else need), ""

    def _adapt_speed(self, obs: Observation, verdict: MonitorVerdict) -> None:
        """Brake on the same path down to the speed of the vehicle ahead that is too close."""
        conflict = verdict.conflict
        ahead = _neighbour(obs, conflict.veh_id) if conflict is not None else None
        if conflict is None or not conflict.role.ahead or ahead is None:
            self.note = f"{self.mode.value}: {verdict.reason}"
            return
        current = float(self.reference.columns_at(obs.time_s, ("speed_mps",))[0, 0])
        if current > ahead.speed_mps + 1e-6:
            self.reference = retimed(self.reference, obs.time_s, ahead.speed_mps,
                                     SPEED_ADAPTATION_DECEL_MPS2)
            self.end_s = lateral_move_end_s(self.reference, self.target_y_m)
            self._next_replan_s = obs.time_s + self.replan_period_s
        self.note = f"speed re-planned: {verdict.reason}"

    def _replan_change(self, obs: Observation, accelerations: dict[str, float],
                       why: str) -> bool:
        """Re-plan the change from the reference's state now; adopt it (True) if the monitor
        finds it free of conflicts."""
        self._next_replan_s = obs.time_s + self.replan_period_s
        before_joint = obs.time_s < self.collision_avoidance_end_s
        candidate = self._planned(obs, self.target_y_m,
                                  obs.surroundings.leader if before_joint else None, self.plan)
        if candidate is None:
            self.assumed = Assumptions.of(obs)  # no re-plan storm: next try at the period
            return False
        reference, plan = candidate
        refusal = self._refuse(reference) if self._refuse is not None else ""
        if refusal:
            self.note = f"re-plan refused: {refusal} ({why})"
            self.assumed = Assumptions.of(obs)
            return False
        if self._check(reference, obs, accelerations).conflict:
            self.note = f"re-plan refused by the monitor ({why})"
            self.assumed = Assumptions.of(obs)
            return False
        self._adopt(reference, plan, self.target_y_m, obs)
        self._replans += 1
        self.note = f"re-planned: {why}"
        return True

    def _planned(self, obs: Observation, target_y_m: float, leader: Neighbour | None,
                 previous: Manoeuvre | None) -> tuple[Trajectory, Manoeuvre] | None:
        start = StartState.on(self.reference, obs.time_s)
        local = dataclasses.replace(start, x_m=start.x_m - self.origin_x_m)
        t0 = time.perf_counter()
        try:
            plan = self._replan(local, target_y_m, leader, previous)
        except InfeasiblePlanError as err:
            self.note = f"no re-plan: {err}"
            return None
        finally:
            self._replan_times.append(time.perf_counter() - t0)
        reference = placed_at(plan.sample(self.step_s, tail_s=self.tail_s), obs.time_s,
                              start.x_m)
        return reference, plan

    def _entering(self, reference: Trajectory, obs: Observation) -> Trajectory:
        """``reference`` accelerating from the joint towards the entry speed
        (:func:`~sumo_lc.controllers.tactical.entering`)."""
        if self._entry_speed is None:
            return reference
        return entering(reference, max(min(self._accelerate_from_s,
                                           self.collision_avoidance_end_s), obs.time_s),
                        self._entry_speed(obs), self.ax_max_mps2, self.ay_max_mps2)

    def _adopt(self, reference: Trajectory, plan: Manoeuvre, target_y_m: float,
               obs: Observation) -> None:
        # the joint never moves later: re-plans that each restart the collision avoidance
        # from where the ego is would keep it before the joint, and the change would recede
        self.collision_avoidance_end_s = min(self.collision_avoidance_end_s,
                                             obs.time_s + plan.collision_avoidance_time_s)
        if target_y_m == self.lane_width_m:
            reference = self._entering(reference, obs)
        self.reference, self.plan = reference, plan
        self.origin_x_m = float(reference.x_m[0])
        self.target_y_m = target_y_m
        self.end_s = lateral_move_end_s(reference, target_y_m)
        self.assumed = Assumptions.of(obs)


class Braking(enum.IntEnum):
    """What an option asks of the vehicles behind the ego, the worst among them (ordered:
    the larger, the worse)."""

    NORMAL = 0
    """Within every one's normal braking (its vType's ``decel``), up to
    :data:`EXCESS_TOLERANCE_MPS` of speed shed beyond it."""
    EMERGENCY = 1
    """More than some one's normal braking, within its ``emergencyDecel``."""
    BEYOND = 2
    """More than some one's ``emergencyDecel``: a collision unless it out-brakes its vType."""

    def describe(self) -> str:
        return _BRAKING_TEXT[self]


_BRAKING_TEXT = {Braking.NORMAL: "within normal braking",
                 Braking.EMERGENCY: "within emergency braking",
                 Braking.BEYOND: "beyond emergency braking"}


class Risk(enum.IntEnum):
    """What an option risks (:attr:`ChangeOption.risk`; ordered: the larger, the worse)."""

    NONE = 0
    """Nobody behind braking beyond its normal braking, the ego's margin ahead kept (to
    within :data:`MARGIN_TIE_M`)."""
    EMERGENCY_BEHIND = 1
    """Someone behind braking beyond its normal braking (within its emergency braking), the
    margin ahead kept."""
    MARGIN_LOST = 2
    """The ego's margin ahead lost (or not known), no collision predicted."""
    COLLISION = 3
    """A collision predicted, behind or ahead."""


@dataclasses.dataclass(frozen=True)
class Imposed:
    """What an option asks of the vehicles behind the ego (:func:`imposed_behind`).

    Attributes:
        braking_mps2: the strongest braking asked of one of them [m/s^2] (inf: a collision).
        veh_id: of which one (``""``: none is asked to brake).
        braking: how that compares with their limits, the worst among them.
        excess_mps: the speed they shed beyond their normal braking, summed [m/s].
    """

    braking_mps2: float = 0.0
    veh_id: str = ""
    braking: Braking = Braking.NORMAL
    excess_mps: float = 0.0


def imposed_behind(reference: Trajectory, obs: Observation, lane_width_m: float,
                   config: MonitorConfig) -> Imposed:
    """:func:`~sumo_lc.controllers.monitor.imposed_braking` of every vehicle seen behind the
    ego (the target-lane follower, the ego's own follower, any other in range), against its
    vType's ``decel`` and ``emergencyDecel`` (``monitor.min_brake`` and ``monitor.max_brake``
    where SUMO did not say): the strongest, the worst class and the excess summed."""
    sur = obs.surroundings
    behind = {n.veh_id: n for n in (*sur.slots, *sur.vehicles) if not n.ahead}
    worst = Imposed()
    excess = 0.0
    for n in behind.values():
        asked = monitor.imposed_braking(reference, obs.time_s, obs.ego, n, lane_width_m,
                                        config)
        need = asked.braking_mps2
        excess += asked.excess_mps
        normal = n.decel_mps2 if math.isfinite(n.decel_mps2) else config.min_brake
        strongest = (n.emergency_decel_mps2 if math.isfinite(n.emergency_decel_mps2)
                     else config.max_brake)
        braking = (Braking.NORMAL if need <= normal + 1e-9
                   or asked.excess_mps < EXCESS_TOLERANCE_MPS
                   else Braking.EMERGENCY if need <= strongest + 1e-9 else Braking.BEYOND)
        if (braking, need) > (worst.braking, worst.braking_mps2):
            worst = Imposed(need, n.veh_id, braking)
    return dataclasses.replace(worst, excess_mps=excess)


@dataclasses.dataclass(frozen=True, eq=False)
class ChangeOption:
    """One answer to a conflict.

    Attributes:
        name: what it is called in the note.
        mode: the mode it puts the supervisor in.
        reference, plan: what the ego then tracks (a cancel carries its return's plan).
        margin_m: the ego's predicted worst margin to the vehicles ahead [m] (inf: none).
        feasible, why_not: whether it is allowed, and why not (a return into an ending lane
            that cannot stop before its end).
        imposed: what it asks of the vehicles behind.
        ahead_gap_m: the smallest predicted gap to a vehicle ahead [m] (negative: the ego
            collides; inf: none).
    """

    name: str
    mode: Mode
    reference: Trajectory
    plan: Manoeuvre | None
    margin_m: float
    feasible: bool = True
    why_not: str = ""
    imposed: Imposed = Imposed()
    ahead_gap_m: float = math.inf

    @property
    def risk(self) -> Risk:
        """What the option risks (:class:`Risk`); a NaN margin counts as lost."""
        if self.ahead_gap_m < 0.0 or self.imposed.braking is Braking.BEYOND:
            return Risk.COLLISION
        if not self.margin_m >= -MARGIN_TIE_M:
            return Risk.MARGIN_LOST
        return Risk(self.imposed.braking)

    def describe(self) -> str:
        text = f"{self.name} {self.margin_m:+.1f} m"
        if self.ahead_gap_m < 0.0:
            text += " (collides ahead)"
        if self.imposed.veh_id:
            text += (f", {self.imposed.veh_id} brakes {self.imposed.braking_mps2:.1f} m/s^2 "
                     f"({self.imposed.braking.describe()}"
                     + (f", {self.imposed.excess_mps:.1f} m/s beyond its decel)"
                        if self.imposed.braking is not Braking.NORMAL else ")"))
        return text if self.feasible else f"{text} ({self.why_not})"


def choose_option(options: list[ChangeOption]) -> ChangeOption:
    """Among the allowed ``options`` (all of them if none is), given in their order of
    preference (:meth:`ChangeSupervisor._options`: cancel, cancel braking hard, abort,
    emergency brake; out of a lane that ends the abort first), those of the least
    :attr:`~ChangeOption.risk`, and of them:

    * :attr:`Risk.NONE`: the first;
    * :attr:`Risk.EMERGENCY_BEHIND`: the one whose vehicles behind shed the least speed
      beyond their normal braking;
    * :attr:`Risk.MARGIN_LOST`: of those asking least of the vehicles behind
      (:class:`Braking`), the first whose margin ahead is within :data:`MARGIN_TIE_M` of
      their best;
    * :attr:`Risk.COLLISION`: the one colliding least ahead (the smallest overlap; one
      predicted to collide behind only counts as none ahead: its follower may still out-brake
      its vType's ``emergencyDecel``), then the least excess behind.
    """
    allowed = [o for o in options if o.feasible] or options
    least = min(o.risk for o in allowed)
    pool = [o for o in allowed if o.risk is least]
    if least is Risk.NONE:
        return pool[0]
    if least is Risk.EMERGENCY_BEHIND:
        return min(pool, key=lambda o: o.imposed.excess_mps)
    if least is Risk.COLLISION:
        return min(pool, key=lambda o: (-min(o.ahead_gap_m, 0.0), o.imposed.excess_mps))
    gentlest = min(o.imposed.braking for o in pool)
    pool = [o for o in pool if o.imposed.braking is gentlest]
    best = max(o.margin_m for o in pool)
    return next(o for o in pool if o.margin_m >= best - MARGIN_TIE_M)


def with_origin_leader(surroundings: Surroundings, lane_width_m: float) -> Surroundings:
    """``surroundings`` with the origin lane's leader in the ``leader`` slot. Perception fills
    that slot only while the ego's footprint overlaps the leader's across the road; a return to
    the origin lane (a cancel) goes back behind the vehicle ahead in that lane, so its speed
    and its checks must see it even from beside it."""
    if surroundings.leader is not None:
        return surroundings
    ahead = surroundings.leader_in(0, lane_width_m)
    return surroundings if ahead is None else dataclasses.replace(surroundings, leader=ahead)


def _neighbour(obs: Observation, veh_id: str) -> Neighbour | None:
    sur = obs.surroundings
    for n in (*sur.slots, *sur.vehicles):
        if n.veh_id == veh_id:
            return n
    return None
