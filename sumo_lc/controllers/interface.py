"""The controller interface: how anything that drives the ego plugs into the run loop.

One protocol, :class:`Controller`, serves the built-in controllers (the paper's Bezier planner,
the quintic baseline, SUMO's own models) and a user's own. The run loop (``sumo_lc.cosim.loop``)
calls, for one run::

    controller.reset(setup)                  # once, before the first step
    action = controller.step(observation)    # every control period
    summary = controller.summary()           # once, after the last step

A controller whose :attr:`Controller.ego_model` is :attr:`EgoModel.PLANT` (the default) answers
each step with a reference :class:`~sumo_lc.planning.trajectory.Trajectory` in the road frame;
sumo_lc's MPC tracks it on the vehicle plant and writes the plant's pose into SUMO. A
controller with a SUMO ego model lets SUMO's own car-following and lane-change models drive
the ego and only watches (its actions carry no reference). Either way the same code records
every step and computes every KPI from the recorded motion.

Everything here is in the **road frame**: x along the ego lane's centre line from the start of
the road [m], y to its left [m] (the target lane's centre is at y = W), yaw from +x [rad];
times on the simulation clock [s]. Pure data: no SUMO, no solver.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

from sumo_lc.kpi.outcomes import Outcome

if TYPE_CHECKING:
    from sumo_lc.config.scenario import Scenario
    from sumo_lc.planning.trajectory import Trajectory


GIVE_UP_OUTCOMES = (Outcome.INFEASIBLE_PLAN, Outcome.SOLVER_FAILURE)
"""What a controller may end a run with (:meth:`Action.give_up`); the others (completed,
collision, no_gap, timeout) are decided from the motion, the same way for every controller."""


class EgoModel(enum.Enum):
    """Who moves the ego in SUMO."""

    PLANT = "plant"
    """sumo_lc takes the ego over: the MPC tracks the controller's reference on the vehicle
    plant, whose pose is written into SUMO every step."""
    SUMO_LC2013 = "LC2013"
    """SUMO drives: its car following and the LC2013 lane-change model (no sublane model, a
    continuous lane change of ``--lanechange.duration``)."""
    SUMO_SL2015 = "SL2015"
    """SUMO drives: its car following and the SL2015 sublane lane-change model."""


class Phase(enum.Enum):
    """What the ego is doing, as the controller declares it (the ``phase`` column)."""

    KEEP_LANE = "keep_lane"
    LANE_CHANGE = "lane_change"
    FOLLOW = "follow"
    """After the lane change: driving on in the new lane behind its leader."""
    CANCEL = "cancel"
    """Returning to the origin lane's centre: the change was cancelled before the crossing."""
    ABORT = "abort"
    """Finishing the change with the speed adapted: a conflict after the crossing."""
    EMERGENCY_BRAKE = "emergency_brake"
    """Braking to a stop on the planned path."""
    SUMO = "sumo"
    """SUMO's own models drive; the controller does not know the phase."""


@dataclasses.dataclass(frozen=True)
class EgoBody:
    """The ego in the road frame: CoM position [m], yaw [rad], speed [m/s], dimensions [m]."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    length_m: float
    width_m: float
    cg_to_front_m: float

    @functools.cached_property
    def front_x_m(self) -> float:
        """Road x of the front bumper's centre [m] (computed once: asked many times a step)."""
        return self.x_m + self.cg_to_front_m * math.cos(self.yaw_rad)

    @functools.cached_property
    def rear_x_m(self) -> float:
        """Road x of the rear bumper's centre [m]."""
        return self.x_m - (self.length_m - self.cg_to_front_m) * math.cos(self.yaw_rad)


@dataclasses.dataclass(frozen=True)
class Neighbour:
    """Another vehicle relative to the ego: bumper-to-bumper gap [m] along the road, its speed
    [m/s] and its front bumper's road x [m]."""

    veh_id: str
    gap_m: float
    speed_mps: float
    front_x_m: float
    overlaps_laterally: bool = True
    """Whether its footprint overlaps the ego's across the road: only then is the gap a
    longitudinal conflict (the 1-D TTC, time gap and DRAC are measured only then)."""
    x_m: float = math.nan
    """Road x of its footprint's centre [m]."""
    y_m: float = math.nan
    """Road y of its footprint's centre [m]."""
    yaw_rad: float = math.nan
    length_m: float = math.nan
    width_m: float = math.nan
    ahead: bool = True
    """Whether its footprint's centre is ahead of the ego's CoM along the road: ``gap_m`` is
    then its rear bumper ahead of the ego's front one, else the ego's rear bumper ahead of its
    front one (either way non-positive while the two are alongside)."""
    accel_mps2: float = math.nan
    """Its acceleration along the road as estimated by the tracker [m/s^2] (NaN: not
    estimated; perception does not measure it)."""
    lateral_speed_mps: float = math.nan
    """Its speed across the road, to the left, as estimated by the tracker [m/s] (NaN: not
    estimated)."""
    decel_mps2: float = math.nan
    """Its normal braking [m/s^2]: its SUMO vType's ``decel`` (NaN: not known)."""
    emergency_decel_mps2: float = math.nan
    """Its strongest braking [m/s^2]: its SUMO vType's ``emergencyDecel`` (NaN: not known)."""

    def lanes(self, lane_width_m: float) -> range:
        """The lanes its footprint occupies: lane k (0 the ego's, 1 the target lane) spans
        ((k - 1/2) W, (k + 1/2) W); any part of the footprint in it counts (a car moving in
        counts from its first centimetre over the lane line)."""
        known = self.__dict__.get("_lanes")  # asked every step by perception and decisions
        if known is not None and known[0] == lane_width_m:
            return known[1]
        reach = 0.5 * (self.length_m * abs(math.sin(self.yaw_rad))
                       + self.width_m * abs(math.cos(self.yaw_rad)))
        low, high = self.y_m - reach, self.y_m + reach
        # k > low / W - 1/2 and k < high / W + 1/2 (touching a lane line is not occupying)
        lanes = range(math.floor(low / lane_width_m - 0.5) + 1,
                      math.ceil(high / lane_width_m + 0.5))
        self.__dict__["_lanes"] = (lane_width_m, lanes)  # frozen: its fields never change
        return lanes


@dataclasses.dataclass(frozen=True)
class Surroundings:
    """What the ego's sensor sees at one step: every vehicle in range, and the three
    neighbours the built-in controllers work with (``None``: none).

    :attr:`vehicles` holds every vehicle within the sensor's range, nearest first, whatever
    its lane; :meth:`in_lane`, :meth:`leader_in`, :meth:`follower_in` and
    :meth:`alongside_in` sort them by lane. The three slots are derived from them by
    perception: ``target_leader`` is :meth:`alongside_in` (gap -1, which blocks a change) or
    else :meth:`leader_in` of lane 1, ``target_follower`` :meth:`follower_in` of lane 1.
    A plug-in written against the three slots alone keeps working (``vehicles`` defaults to
    empty when a test builds the slots by hand).
    """

    leader: Neighbour | None
    """The scenario's leader while it overlaps the ego laterally (a longitudinal conflict)."""
    target_leader: Neighbour | None
    target_follower: Neighbour | None
    collision_partner: str | None
    """Id of a vehicle whose footprint overlaps the ego's (oriented rectangles), if any."""
    vehicles: tuple[Neighbour, ...] = ()
    """Every vehicle within the sensor's range (ego lane, target lane, any lane), by
    increasing distance of its front bumper from the ego's CoM along the road."""

    @property
    def slots(self) -> tuple[Neighbour, ...]:
        """The leader and the target-lane neighbours that are present."""
        return tuple(n for n in (self.leader, self.target_leader, self.target_follower)
                     if n is not None)

    @property
    def tracked(self) -> tuple[Neighbour, ...]:
        """Every vehicle seen: :attr:`vehicles`, or the slots when it is empty."""
        return self.vehicles or self.slots

    def in_lane(self, lane: int, lane_width_m: float) -> tuple[Neighbour, ...]:
        """The vehicles whose footprint occupies ``lane`` (:meth:`Neighbour.lanes`)."""
        return tuple(n for n in self.vehicles if lane in n.lanes(lane_width_m))

    def leader_in(self, lane: int, lane_width_m: float) -> Neighbour | None:
        """The nearest vehicle in ``lane`` wholly ahead of the ego (None: none in range)."""
        ahead = [n for n in self.in_lane(lane, lane_width_m) if n.ahead and n.gap_m > 0.0]
        return min(ahead, key=lambda n: n.gap_m) if ahead else None

    def follower_in(self, lane: int, lane_width_m: float) -> Neighbour | None:
        """The nearest vehicle in ``lane`` wholly behind the ego (None: none in range)."""
        behind = [n for n in self.in_lane(lane, lane_width_m)
                  if not n.ahead and n.gap_m > 0.0]
        return min(behind, key=lambda n: n.gap_m) if behind else None

    def alongside_in(self, lane: int, lane_width_m: float) -> tuple[Neighbour, ...]:
        """The vehicles in ``lane`` alongside the ego (their footprints overlap along the
        road: non-positive gap)."""
        return tuple(n for n in self.in_lane(lane, lane_width_m) if n.gap_m <= 0.0)


@dataclasses.dataclass(frozen=True, eq=False)
class RunSetup:
    """What a controller learns once, at :meth:`Controller.reset`.

    Attributes:
        scenario: the run's resolved scenario (every section, defaults filled in).
        step_s: the control period = SUMO's step [s].
        start_time_s: simulation time of the first step [s].
        end_time_s: simulation time after which the run ends as a timeout [s].
        lane_width_m: W, the distance between the two lanes' centre lines [m].
        speed_limit_mps: the road's speed limit [m/s].
        lane_end_x_m: road-frame x where the ego's lane ends (a mandatory change:
            :mod:`sumo_lc.controllers.mandatory`); inf where it does not.
        change_from_x_m: road-frame x from which the target lane runs beside the ego's (an
            on-ramp's acceleration lane begins there): no change starts while the ego's
            centre of mass is before it; -inf where the lanes run side by side from the
            road's start.
    """

    scenario: Scenario
    step_s: float
    start_time_s: float
    end_time_s: float
    lane_width_m: float
    speed_limit_mps: float
    lane_end_x_m: float = math.inf
    change_from_x_m: float = -math.inf


@dataclasses.dataclass(frozen=True)
class Observation:
    """What the controller sees at one step.

    ``ego`` is where sumo_lc's plant has the ego (a PLANT controller) or where SUMO has it.
    ``surroundings`` is what the ego's sensor (200 m) sees: every vehicle in range
    (:attr:`Surroundings.vehicles`, with the tracker's speed and acceleration estimates) and
    the leader and target-lane neighbours derived from them.
    """

    step: int
    time_s: float
    ego: EgoBody
    surroundings: Surroundings


@dataclasses.dataclass(frozen=True, eq=False)
class Action:
    """A controller's answer for one step.

    Build it with :meth:`track`, :meth:`watch` or :meth:`give_up`:

    * ``Action.track(reference, phase, note)``: the MPC tracks ``reference`` (road frame,
      simulation clock; it must cover at least the MPC's horizon from now, and is held
      straight beyond its end) from this step on;
    * ``Action.watch(note)``: SUMO drives (controllers with a SUMO ego model only);
    * ``Action.give_up(outcome, note, reference=None)``: the run ends after this step with
      ``outcome`` (for example :attr:`Outcome.INFEASIBLE_PLAN` when no plan exists); a
      reference given with it is tracked for this last step.
    """

    reference: Trajectory | None
    phase: Phase
    note: str = ""
    outcome: Outcome | None = None
    """Set only by :meth:`give_up`: the outcome that ends the run."""

    @classmethod
    def track(cls, reference: Trajectory, phase: Phase, note: str = "") -> Action:
        return cls(reference, phase, note)

    @classmethod
    def watch(cls, note: str = "") -> Action:
        return cls(None, Phase.SUMO, note)

    @classmethod
    def give_up(cls, outcome: Outcome, note: str, reference: Trajectory | None = None,
                phase: Phase = Phase.KEEP_LANE) -> Action:
        if outcome not in GIVE_UP_OUTCOMES:
            raise ValueError(f"a controller gives up with one of "
                             f"{', '.join(o.value for o in GIVE_UP_OUTCOMES)}, not {outcome}: "
                             "the other outcomes come from the recorded motion")
        return cls(reference, phase, note, outcome)


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerSummary:
    """What a controller reports about its run, beyond the recorded steps.

    Attributes:
        trigger_time_s: when the controller committed to the lane change (NaN: never or
            unknown).
        planned_duration_s: duration of the planned manoeuvre [s] (NaN: no plan).
        plan_time_s: wall time of the planning call whose plan started (or, for a run that
            ends infeasible_plan, of the one that failed) [s] (NaN: none).
        plan: the planner's own plan object, if it has one (the Bezier controllers'
            :class:`~sumo_lc.planning.planner.Plan`, drawn as ``plan.png``).
        replans, replan_time_median_s, replan_time_p99_s, monitor_decisions: what a
            closed-loop controller re-planned and decided (see each).
    """

    trigger_time_s: float = math.nan
    planned_duration_s: float = math.nan
    plan_time_s: float = math.nan
    plan: object | None = None
    replans: int = 0
    """Re-plans adopted during the manoeuvre (closed-loop controllers)."""
    replan_time_median_s: float = math.nan
    replan_time_p99_s: float = math.nan
    """Wall time of the re-planning calls, adopted or not [s] (NaN: none)."""
    monitor_decisions: tuple[tuple[str, int], ...] = ()
    """How often a safety monitor switched to each decision other than 'continue'
    (``(decision, count)`` pairs; ``"veto"``: changes planned but not started)."""
    first_wish_time_s: float = math.nan
    """When the controller first wished to change lane (NaN: never or unknown)."""
    gaps_considered: int = 0
    """Distinct target-lane gaps its gap choice considered."""
    gap_rechoices: int = 0
    """How often its chosen gap changed to another."""
    planning_failures: int = 0
    """Planning attempts that found no plan (a controller that drives on without one keeps
    its lane and tries again; one that gives up ends the run with the first)."""


@runtime_checkable
class Controller(Protocol):
    """Anything that drives the ego in a run.

    Implement ``reset``, ``step`` and ``summary``; set ``ego_model`` to a SUMO model only to
    let SUMO drive. A controller is built once (without arguments) per process and reused:
    ``reset`` must forget the previous run. It must be deterministic: the same observations
    give the same actions.
    """

    ego_model: ClassVar[EgoModel]

    def reset(self, setup: RunSetup) -> None:
        """Prepare for a new run."""
        ...

    def step(self, observation: Observation) -> Action:
        """The action for this control period."""
        ...

    def summary(self) -> ControllerSummary:
        """What to report about the run just driven."""
        ...
