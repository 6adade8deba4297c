"""The one control loop of a co-simulation run, whatever controller drives the ego.

Each SUMO step: read the vehicles around the ego, perceive (leader, target lane, overlaps),
ask the controller for an :class:`~sumo_lc.controllers.interface.Action`, move the ego (the MPC
tracks the action's reference on the plant, whose pose is written into SUMO; or SUMO's own
models move it), record the step, and stop on a collision, a controller giving up, a failing
solver, or completion. How the ego moves is an :class:`EgoActuation`: :class:`PlantActuation`
or :class:`SumoActuation`; the rest of the loop is the same for every controller.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Protocol

import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.control.delay import DelayCompensator
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import LoopTimings, TrackingSample, advance
from sumo_lc.controllers.interface import (
    Action,
    Controller,
    ControllerSummary,
    EgoBody,
    Observation,
    Phase,
    RunSetup,
    Surroundings,
)
from sumo_lc.cosim.cut_in import CutInMotion, cut_in_start
from sumo_lc.cosim.perception import perceive
from sumo_lc.cosim.records import StepRecorder, ego_body_from_sumo, plant_body, tracking_columns
from sumo_lc.cosim.sensors import Sensors
from sumo_lc.cosim.sumo.facade import SumoSession, SumoVehicle
from sumo_lc.cosim.sumo.network import RoadGeometry, ego_frame_at
from sumo_lc.cosim.sumo.routes import CUT_IN_ID, EGO_ID, LEADER_ID
from sumo_lc.errors import ScenarioError
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.kpi.phases import crossed, settled, unfinished_outcome
from sumo_lc.kpi.run import kinematics_from_positions
from sumo_lc.vehicle.mismatch import plant_params
from sumo_lc.vehicle.params import VehicleState as PlantState
from sumo_lc.vehicle.plant import VehiclePlant

SENSOR_RANGE_M = 200.0
"""Vehicles farther than this from the ego are not perceived (a long-range radar's reach)."""
MAX_CONSECUTIVE_FALLBACKS = 25
"""Half a second of MPC fallbacks in a row ends the run as ``solver_failure``."""


@dataclasses.dataclass(frozen=True, eq=False)
class LoopResult:
    """What the loop hands back: the per-step table, how the run ended, the controller's own
    summary and where the wall time went."""

    timeseries: pd.DataFrame
    outcome: Outcome
    collision_partner: str
    collision_check: str
    """Which check found the collision: ``overlap`` (our oriented rectangles, the stricter),
    ``sumo`` (SUMO's own), ``both``; empty without a collision."""
    detail: str
    """One line on why the run ended so (empty when completed)."""
    summary: ControllerSummary
    timings: LoopTimings
    loop_wall_time_s: float


@dataclasses.dataclass
class SettleWatch:
    """Completion: the ego has stayed in the settle band around the target lane's centre
    (:data:`~sumo_lc.kpi.phases.SETTLE_OFFSET_M`, :data:`~sumo_lc.kpi.phases.
    SETTLE_HEADING_RAD`, :func:`~sumo_lc.kpi.phases.settled`) for ``settle_time_s``."""

    lane_width_m: float
    settle_time_s: float
    since_s: float | None = None

    def done(self, time_s: float, body: EgoBody) -> bool:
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
        if sur.target_follower is not None:
            self.conflict_x_m = ego.rear_x_m
            self.follower_id = sur.target_follower.veh_id

    def observe(self, sur: Surroundings) -> None:
        f = sur.target_follower
        if (self.conflict_x_m is not None and f is not None and f.veh_id == self.follower_id
                and f.front_x_m >= self.conflict_x_m):
            self.conflict_x_m = None  # reached: PET is in the record

    def completed(self, time_s: float) -> None:
        self.completed_s = time_s

    def done(self, time_s: float) -> bool:
        return self.conflict_x_m is None or time_s >= self.completed_s + self.horizon_s - 1e-9


class EgoActuation(Protocol):
    """How the ego moves: sees the ego, applies the controller's action, writes it back."""

    def ego(self, states: tuple[SumoVehicle, ...]) -> tuple[EgoBody, EgoBody, SumoVehicle] | None:
        """(the ego as the controller sees it, where SUMO has it, SUMO's record); None when
        the ego has left the simulation."""
        ...

    def apply(self, action: Action, time_s: float, timings: LoopTimings) -> TrackingSample | None:
        """Move the ego for one period from ``time_s``; the tracking sample, if the MPC ran."""
        ...

    def write_back(self, sumo: SumoSession) -> None:
        """Tell SUMO where the ego is at the next step (nothing when SUMO drives)."""
        ...


class PlantActuation:
    """sumo_lc drives: the MPC tracks the reference on the plant, whose pose goes into SUMO."""

    def __init__(self, scenario: Scenario, road: RoadFrame, mpc: MpcController,
                 start: EgoBody) -> None:
        self.scenario = scenario
        self.road = road
        self.mpc = mpc
        self.plant = VehiclePlant(plant_params(scenario.vehicle, scenario.plant),
                                  PlantState.straight(scenario.ego.speed, start.x_m, 0.0),
                                  dt_s=scenario.simulation.step_length)
        latency = scenario.perception.latency_steps
        # on the nominal vehicle: what the MPC believes, not the [plant] it drives
        self.compensator = (DelayCompensator(scenario.vehicle, scenario.simulation.step_length,
                                             latency)
                            if latency > 0 and scenario.controller.latency_compensation
                            else None)
        self._sample: TrackingSample | None = None

    def ego(self, states: tuple[SumoVehicle, ...]) -> tuple[EgoBody, EgoBody, SumoVehicle]:
        state = find(states, EGO_ID)
        if state is None:
            raise ScenarioError(f"vehicle '{EGO_ID}' left the simulation unexpectedly")
        in_sumo = ego_body_from_sumo(state, self.road, self.scenario.ego.cg_to_front)
        return plant_body(self.plant.state, self.scenario.ego), in_sumo, state

    def apply(self, action: Action, time_s: float, timings: LoopTimings,
              measured: PlantState | None = None) -> TrackingSample:
        """As :meth:`EgoActuation.apply`; the MPC acts on ``measured`` (what the sensors
        report of the plant, default its true state), predicted forward to now by
        :attr:`compensator` when the sensors are late and ``controller.latency_compensation``
        is on (:mod:`sumo_lc.control.delay`)."""
        if action.reference is None:
            raise ScenarioError(f"the controller gave no reference at t = {time_s:g} s: "
                                "a controller with ego_model = EgoModel.PLANT must answer "
                                "every step with Action.track(reference, ...)")
        compensator = self.compensator
        if compensator is not None and measured is not None:
            t0 = time.perf_counter()
            measured = compensator.predict(measured)
            timings.mpc_s += time.perf_counter() - t0
        self._sample = advance(self.plant, self.mpc, action.reference, time_s, timings,
                               measured)
        if compensator is not None:
            command = self._sample.command
            compensator.record(command.steering_rad, command.accel_mps2)
        return self._sample

    def write_back(self, sumo: SumoSession) -> None:
        nxt = self._sample.next_state
        x, y, yaw = self.road.pose_to_network(nxt.x_m, nxt.y_m, nxt.yaw_rad)
        sumo.set_pose(EGO_ID, x, y, yaw, nxt.speed_mps)


class SumoActuation:
    """SUMO's own models drive the ego; the loop only watches."""

    def __init__(self, scenario: Scenario, road: RoadFrame) -> None:
        self.cg_to_front_m = scenario.ego.cg_to_front
        self.road = road

    def ego(self, states: tuple[SumoVehicle, ...]) -> tuple[EgoBody, EgoBody, SumoVehicle] | None:
        state = find(states, EGO_ID)
        if state is None:
            return None  # SUMO took the ego off the road (end of its route)
        body = ego_body_from_sumo(state, self.road, self.cg_to_front_m)
        return body, body, state

    def apply(self, action: Action, time_s: float, timings: LoopTimings) -> None:
        return None

    def write_back(self, sumo: SumoSession) -> None:
        pass


def find(states: tuple[SumoVehicle, ...], veh_id: str) -> SumoVehicle | None:
    """The state of ``veh_id`` among ``states`` (None if absent)."""
    for s in states:
        if s.veh_id == veh_id:
            return s
    return None


def _sumo_collision(sumo: SumoSession) -> str:
    for c in sumo.collisions():
        if EGO_ID in (c.collider, c.victim):
            return c.victim if c.collider == EGO_ID else c.collider
    return ""


def _drive_leader(sumo: SumoSession, scenario: Scenario, time_s: float) -> None:
    """The leader's speed for the step to ``time_s``: constant, or braking once it brakes."""
    leader = scenario.leader
    if leader.brake_time < 0 or time_s < leader.brake_time:
        return  # hold_constant_speed at the start keeps it
    speed = max(0.0, leader.speed - leader.brake_decel * (time_s - leader.brake_time))
    sumo.hold_constant_speed(LEADER_ID, speed)


def _drive_cut_in(sumo: SumoSession, motion: CutInMotion | None, road: RoadFrame,
                  time_s: float) -> None:
    """The cut-in car's pose for the step to ``time_s``: SUMO holds its speed in the ego's
    lane until ``cut_in.time``, then it follows its scripted move (:mod:`sumo_lc.cosim.
    cut_in`)."""
    if motion is None or not motion.moving(time_s):
        return
    x, y, yaw = road.pose_to_network(*motion.front_pose_at(time_s))
    sumo.move_front_to(CUT_IN_ID, x, y, yaw, motion.config.speed)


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


def run_loop(sumo: SumoSession, scenario: Scenario, road: RoadGeometry,
             controller: Controller, mpc: MpcController | None) -> LoopResult:
    """Drive one run from SUMO's current time to completion or ``simulation.duration``.

    ``mpc`` is the (reset) tracking controller for a controller with a PLANT ego model, None
    when SUMO drives. Ego, leader and the cut-in car (if any) must be in the simulation
    (verified insertion).
    """
    sim, ego = scenario.simulation, scenario.ego
    frame_road = ego_frame_at(road, 0.0)
    lane_width = road.lane_centre_spacing_m
    dt = sim.step_length
    actuation: EgoActuation
    on_plant: PlantActuation | None = None
    if mpc is not None:
        sumo.take_over(EGO_ID, cg_to_front_m=ego.cg_to_front)
        sumo.hold_constant_speed(LEADER_ID, scenario.leader.speed)
        start = ego_body_from_sumo(find(sumo.vehicle_states(), EGO_ID), frame_road,
                                   ego.cg_to_front)
        actuation = on_plant = PlantActuation(scenario, frame_road, mpc, start)
    else:
        sumo.hold_constant_speed(LEADER_ID, scenario.leader.speed)
        actuation = SumoActuation(scenario, frame_road)
    cut_in = cut_in_start(scenario)
    motion = None
    if cut_in is not None:
        sumo.hold_constant_speed(CUT_IN_ID, cut_in.speed_mps)
        motion = CutInMotion(scenario.cut_in, lane_width, cut_in.front_pos_m, sumo.time_s)
    t_end = sumo.time_s + sim.duration
    controller.reset(RunSetup(scenario=scenario, step_s=dt, start_time_s=sumo.time_s,
                              end_time_s=t_end, lane_width_m=lane_width,
                              speed_limit_mps=road.speed_limit_mps))
    sensors = Sensors(scenario.perception, sim.seed, dt)
    recorder = StepRecorder(frame_road, lane_width)
    settle = SettleWatch(lane_width, sim.settle_time)
    outcome, partner, detail, check = Outcome.TIMEOUT, "", "", ""
    entered = False
    pet = PetWatch(sim.pet_horizon)
    fallbacks_in_row = 0
    step = 0
    drawn = None
    action: Action | None = None
    sumo.watch_around(EGO_ID, SENSOR_RANGE_M)
    timings = LoopTimings()
    clock = time.perf_counter
    loop_start = clock()
    while sumo.time_s < t_end - 1e-9:
        t0 = clock()
        now = sumo.time_s
        states = sumo.states_around(EGO_ID)
        seen = actuation.ego(states)
        if seen is None:
            break
        body, in_sumo, ego_state = seen
        sur = perceive(body, states, frame_road, lane_width, LEADER_ID, EGO_ID)
        sensed = sensors.sense(body, sur, on_plant.plant.state if on_plant else None,
                               time_s=now)
        t1 = clock()
        # the observation carries the time its (possibly late) measurement was taken, so a
        # controller places what it plans from there where the ego was then
        action = controller.step(Observation(step, sensed.time_s, sensed.ego,
                                             sensed.surroundings))
        if (sumo.gui and action.phase is Phase.LANE_CHANGE and action.reference is not None
                and action.reference is not drawn):
            drawn = action.reference
            pts = frame_road.to_network(drawn.x_m[::10], drawn.y_m[::10])
            sumo.draw_polygon("plan", [tuple(p) for p in pts], color=(0, 200, 0, 255))
        timings.perception_s += t1 - t0
        timings.decision_s += clock() - t1
        giving_up = action.outcome is not None and action.reference is None
        if giving_up:
            sample = None
        elif on_plant is not None:
            sample = on_plant.apply(action, now, timings, sensed.plant)
        else:
            sample = actuation.apply(action, now, timings)
        t2 = clock()
        recorder.record(now, action.phase.value, in_sumo, ego_state, sur,
                        find(states, LEADER_ID),
                        tracking_columns(sample, frame_road) if sample else None,
                        body if sample else None,
                        tuple(s for s in states if s.veh_id not in (EGO_ID, LEADER_ID)),
                        action.note)
        timings.logging_s += clock() - t2
        timings.steps += 1
        ours, sumos = sur.collision_partner or "", _sumo_collision(sumo)
        partner = ours or sumos
        if partner:
            check = "both" if ours and sumos else ("overlap" if ours else "sumo")
            outcome = Outcome.COLLISION
            detail = f"collision with {partner} at t = {now:g} s"
            break
        if action.outcome is not None and outcome is not Outcome.COMPLETED:
            outcome, detail = action.outcome, action.note
            break
        fallbacks_in_row = fallbacks_in_row + 1 if sample and sample.command.fallback else 0
        if fallbacks_in_row >= MAX_CONSECUTIVE_FALLBACKS and outcome is not Outcome.COMPLETED:
            outcome = Outcome.SOLVER_FAILURE
            detail = (f"{MAX_CONSECUTIVE_FALLBACKS} MPC fallbacks in a row up to t = {now:g} s "
                      f"(last status {sample.command.status.value})")
            break
        if not entered and crossed(in_sumo.y_m, lane_width):
            entered = True
            pet.entered(in_sumo, sur)
        pet.observe(sur)
        if outcome is not Outcome.COMPLETED and settle.done(now, body):
            outcome = Outcome.COMPLETED
            pet.completed(now)
        if outcome is Outcome.COMPLETED and pet.done(now):
            break
        t3 = clock()
        actuation.write_back(sumo)
        _drive_leader(sumo, scenario, now + dt)
        _drive_cut_in(sumo, motion, frame_road, now + dt)
        sumo.step()
        timings.sumo_s += clock() - t3
        step += 1
    frame = recorder.frame()
    if outcome is Outcome.TIMEOUT:
        outcome, detail = _unfinished(frame, entered, lane_width, sim.settle_time,
                                      sim.duration, action)
    return LoopResult(timeseries=frame, outcome=outcome, collision_partner=partner,
                      collision_check=check, detail=detail,
                      summary=controller.summary(), timings=timings,
                      loop_wall_time_s=clock() - loop_start)
