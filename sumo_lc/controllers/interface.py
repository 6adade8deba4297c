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

    @property
    def front_x_m(self) -> float:
        """Road x of the front bumper's centre [m]."""
        return self.x_m + self.cg_to_front_m * math.cos(self.yaw_rad)

    @property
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


@dataclasses.dataclass(frozen=True)
class Surroundings:
    """The scenario leader and the target-lane neighbours at one step (``None``: none)."""

    leader: Neighbour | None
    """The scenario's leader while it overlaps the ego laterally (a longitudinal conflict)."""
    target_leader: Neighbour | None
    target_follower: Neighbour | None
    collision_partner: str | None
    """Id of a vehicle whose footprint overlaps the ego's (oriented rectangles), if any."""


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
    """

    scenario: Scenario
    step_s: float
    start_time_s: float
    end_time_s: float
    lane_width_m: float
    speed_limit_mps: float


@dataclasses.dataclass(frozen=True)
class Observation:
    """What the controller sees at one step.

    ``ego`` is where sumo_lc's plant has the ego (a PLANT controller) or where SUMO has it.
    ``surroundings`` is what the ego's sensor (200 m) sees of the leader and the target lane.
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
