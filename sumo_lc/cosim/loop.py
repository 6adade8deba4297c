"""The one control loop of a co-simulation run, whatever controller drives the ego.

Each SUMO step: read the vehicles around the ego, perceive (every vehicle in range, leader,
target lane, overlaps), sense (noise, latency), track (a Kalman filter per vehicle:
:mod:`sumo_lc.cosim.tracking`), ask the controller for an
:class:`~sumo_lc.controllers.interface.Action`, move the ego (the MPC tracks the action's
reference on the plant, whose pose is written into SUMO; or SUMO's own models move it), record
the step, and stop on a collision, the ego off the road, a controller giving up, a failing
solver, or completion (:mod:`sumo_lc.cosim.ending`). How the ego moves is an
:class:`EgoActuation`: :class:`PlantActuation` or :class:`SumoActuation`; the rest of the loop
is the same for every controller.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Protocol

import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.control.delay import DelayCompensator
from sumo_lc.control.disturbance import DisturbanceObserver
from sumo_lc.control.estimation import EgoStateFilter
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
)
from sumo_lc.controllers.lane_choice import (
    LaneChoice,
    choose_target_lane,
    fixed_choice,
    lanes_ahead,
)
from sumo_lc.cosim.cut_in import CutInMotion, cut_in_start
from sumo_lc.cosim.ego_road import (
    EgoRoad,
    ego_lane_of,
    road_along_route,
    steady_cornering,
    straight_road,
)
from sumo_lc.cosim.ending import RunEnding
from sumo_lc.cosim.perception import perceive
from sumo_lc.cosim.records import StepRecorder, ego_body_from_sumo, plant_body, tracking_columns
from sumo_lc.cosim.sensors import Sensors
from sumo_lc.cosim.sumo.facade import BrakingLimits, SumoSession, SumoVehicle
from sumo_lc.cosim.sumo.network import EgoLaneAlongRoute, RoadGeometry
from sumo_lc.cosim.sumo.routes import CUT_IN_ID, EGO_ID, LEADER_ID
from sumo_lc.cosim.tracking import Tracker, TrackerSettings
from sumo_lc.errors import ScenarioError
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.kpi.outcomes import CollisionCheck, Outcome
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.mismatch import plant_params
from sumo_lc.vehicle.params import VehicleParams
from sumo_lc.vehicle.params import VehicleState as PlantState
from sumo_lc.vehicle.plant import VehiclePlant

SENSOR_RANGE_M = 200.0
"""Vehicles farther than this from the ego are not perceived (a long-range radar's reach)."""


@dataclasses.dataclass(frozen=True, eq=False)
class LoopResult:
    """What the loop hands back: the per-step table, how the run ended, the controller's own
    summary and where the wall time went."""

    timeseries: pd.DataFrame
    outcome: Outcome
    collision_partner: str
    collision_check: CollisionCheck
    """Which check found the collision: ``overlap`` (our oriented rectangles, the stricter),
    ``sumo`` (SUMO's own), ``both``; empty without a collision."""
    detail: str
    """One line on why the run ended so (empty when completed)."""
    summary: ControllerSummary
    timings: LoopTimings
    loop_wall_time_s: float
    lanes: LaneChoice
    """The change's origin and target lanes (SUMO's indices) and why that target."""
    lane_width_m: float
    """W: the distance between the origin and target lanes' centre lines [m]."""
    lane_end_x_m: float = math.inf
    """Road x where the ego's own lane ends (inf: it does not)."""


class EgoActuation(Protocol):
    """How the ego moves: sees the ego, applies the controller's action, writes it back."""

    def ego(self, states: tuple[SumoVehicle, ...]) -> tuple[EgoBody, EgoBody, SumoVehicle] | None:
        """(the ego's true pose before the sensors: the plant's, or SUMO's when SUMO drives;
        where SUMO has it; SUMO's record); None when the ego has left the simulation."""
        ...

    def apply(self, action: Action, time_s: float, timings: LoopTimings) -> TrackingSample | None:
        """Move the ego for one period from ``time_s``; the tracking sample, if the MPC ran."""
        ...

    def write_back(self, sumo: SumoSession) -> None:
        """Tell SUMO where the ego is at the next step (nothing when SUMO drives)."""
        ...


class PlantActuation:
    """sumo_lc drives: the MPC tracks the reference on the plant, whose pose goes into SUMO."""

    def __init__(self, scenario: Scenario, road: EgoRoad, mpc: MpcController,
                 start: EgoBody, start_network: SumoVehicle | None = None) -> None:
        self.scenario = scenario
        self.road = road
        self.mpc = mpc
        params = plant_params(scenario.vehicle, scenario.plant)
        self.plant = VehiclePlant(params, _start_state(road, scenario, params, start,
                                                       start_network),
                                  dt_s=scenario.simulation.step_length,
                                  abs_brakes=scenario.plant.abs_brakes)
        latency = scenario.perception.latency_steps
        step = scenario.simulation.step_length
        # on the MPC's vehicle: what it believes, not the [plant] it drives
        observer = (DisturbanceObserver(mpc.vehicle_params,
                                        mpc.config.disturbance_time_constant, step)
                    if mpc.config.offset_free else None)
        self.compensator = (DelayCompensator(mpc.vehicle_params, step, latency, observer)
                            if latency > 0 and scenario.controller.latency_compensation
                            else None)
        perception = scenario.perception
        noisy = (perception.position_noise, perception.heading_noise, perception.speed_noise)
        self.estimator = (EgoStateFilter(scenario.simulation.step_length, *noisy)
                          if any(noisy) and scenario.controller.state_filter else None)
        # the plant the MPC's own vehicle, measured exactly: its observer would learn d = 0
        # bit for bit every period (DisturbanceObserver.reproduces), so it is given d = 0
        self._no_disturbance = (observer is not None and self.compensator is None
                                and not any(noisy) and mpc.config.sample_time == step
                                and observer.reproduces(self.plant))
        self._sample: TrackingSample | None = None
        self._report: PlantState | None = None
        self._estimate: PlantState | None = None

    def ego(self, states: tuple[SumoVehicle, ...]) -> tuple[EgoBody, EgoBody, SumoVehicle]:
        state = find(states, EGO_ID)
        if state is None:
            raise ScenarioError(f"vehicle '{EGO_ID}' left the simulation unexpectedly")
        if self.road.curved:  # both poses with one projection
            body, in_sumo = self.road.bodies(self.plant.state, state, self.scenario.ego)
            return body, in_sumo, state
        in_sumo = ego_body_from_sumo(state, self.road.frame, self.scenario.ego.cg_to_front)
        return plant_body(self.plant.state, self.scenario.ego), in_sumo, state

    def apply(self, action: Action, time_s: float, timings: LoopTimings,
              measured: PlantState | None = None) -> TrackingSample:
        """As :meth:`EgoActuation.apply`; the MPC acts on ``measured`` (what the sensors
        report of the plant, default its true state), filtered by :attr:`estimator` when the
        sensors are noisy and ``controller.state_filter`` is on (:mod:`sumo_lc.control.
        estimation`), predicted forward to now by :attr:`compensator` when the sensors are
        late and ``controller.latency_compensation`` is on (:mod:`sumo_lc.control.delay`)."""
        if action.reference is None:
            raise ScenarioError(f"the controller gave no reference at t = {time_s:g} s: "
                                "a controller with ego_model = EgoModel.PLANT must answer "
                                "every step with Action.track(reference, ...)")
        compensator = self.compensator
        if measured is not None and (compensator is not None or self.estimator is not None):
            t0 = time.perf_counter()
            new = measured is not self._report  # a late run's first reports repeat
            self._report = measured
            if self.estimator is not None:
                self._estimate = (self.estimator.update(measured) if new or self._estimate
                                  is None else self._estimate)
                measured = self._estimate
            if compensator is not None:
                measured = compensator.predict(measured)
            timings.mpc_s += time.perf_counter() - t0
        reference = self.road.plant_reference(action.reference)
        disturbance = ((0.0, 0.0) if self._no_disturbance
                       else None if compensator is None else compensator.disturbance)
        self._sample = advance(self.plant, self.mpc, reference, time_s, timings, measured,
                               disturbance)
        if compensator is not None:
            command = self._sample.command
            compensator.record(command.steering_rad, command.accel_mps2)
        return self._sample

    def write_back(self, sumo: SumoSession) -> None:
        if self._sample is None:
            raise RuntimeError("write_back before the first actuation step")
        nxt = self._sample.next_state
        x, y, yaw = self.road.plant_frame.pose_to_network(nxt.x_m, nxt.y_m, nxt.yaw_rad)
        sumo.set_pose(EGO_ID, x, y, yaw, nxt.speed_mps)


def _start_state(road: EgoRoad, scenario: Scenario, params: VehicleParams, start: EgoBody,
                 start_network: SumoVehicle | None) -> PlantState:
    """The plant at the takeover: straight along the lane at the ego's speed on a straight
    road; on a bent one in steady cornering on the lane's curvature where SUMO has the ego,
    its course along SUMO's heading."""
    if not road.curved or start_network is None:
        return PlantState.straight(scenario.ego.speed, start.x_m, 0.0)
    la = scenario.ego.cg_to_front
    cx = start_network.front_x_m - la * math.cos(start_network.yaw_rad)
    cy = start_network.front_y_m - la * math.sin(start_network.yaw_rad)
    x, y, course = road.plant_frame.pose_to_road(cx, cy, start_network.yaw_rad)
    v = scenario.ego.speed
    state = steady_cornering(params, v, road.lane_curvature_at(start.x_m), x, y, course)
    return dataclasses.replace(state, yaw_rad=course - math.atan2(state.vy_mps,
                                                                  state.vx_mps))


class SumoActuation:
    """SUMO's own models drive the ego; the loop only watches."""

    def __init__(self, scenario: Scenario, road: RoadFrame | LaneFrame) -> None:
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


def scripted_leader(scenario: Scenario) -> bool:
    """Whether the run has the scripted ``[leader]`` (``road.trigger = 'leader'``); else the
    leader is whichever vehicle is ahead in the ego's lane."""
    return scenario.road.trigger == "leader"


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


def _drive_cut_in(sumo: SumoSession, motion: CutInMotion | None, road: RoadFrame | LaneFrame,
                  time_s: float) -> None:
    """The cut-in car's pose for the step to ``time_s``: SUMO holds its speed in the ego's
    lane until ``cut_in.time``, then it follows its scripted move (:mod:`sumo_lc.cosim.
    cut_in`)."""
    if motion is None or not motion.moving(time_s):
        return
    x, y, yaw = road.pose_to_network(*motion.front_pose_at(time_s))
    sumo.move_front_to(CUT_IN_ID, x, y, yaw, motion.config.speed)


@dataclasses.dataclass(frozen=True, eq=False)
class _Rig:
    """What one run's loop works with, set up before its first step: the ego's frame and
    actuation, the cut-in car's scripted move, the sensors and the step recorder."""

    scenario: Scenario
    frame_road: RoadFrame | LaneFrame
    ego_road: EgoRoad
    lane_width_m: float
    lanes: LaneChoice
    end_time_s: float
    actuation: EgoActuation
    on_plant: PlantActuation | None
    cut_in: CutInMotion | None
    sensors: Sensors
    tracker: Tracker
    recorder: StepRecorder

    @property
    def plant_state(self) -> PlantState | None:
        """The plant's true state when sumo_lc drives the ego (None when SUMO does)."""
        return self.on_plant.plant.state if self.on_plant else None

    def move_ego(self, action: Action, time_s: float, timings: LoopTimings,
                 measured: PlantState | None) -> TrackingSample | None:
        """Move the ego for one period from ``time_s`` as ``action`` asks (the MPC acting on
        the sensors' ``measured`` plant state); nothing when the controller gives up without
        a reference. The tracking sample, if the MPC ran."""
        if action.outcome is not None and action.reference is None:
            return None
        if self.on_plant is not None:
            return self.on_plant.apply(action, time_s, timings, measured)
        return self.actuation.apply(action, time_s, timings)

    def step_sumo(self, sumo: SumoSession, next_s: float) -> None:
        """Hand the step over to SUMO: the ego's new pose, the leader's and the cut-in car's
        motion up to ``next_s``, then one SUMO step."""
        self.actuation.write_back(sumo)
        _drive_leader(sumo, self.scenario, next_s)
        _drive_cut_in(sumo, self.cut_in, self.frame_road, next_s)
        sumo.step()


def _set_up(sumo: SumoSession, scenario: Scenario, road: RoadGeometry, controller: Controller,
            mpc: MpcController | None) -> _Rig:
    """Prepare a run in SUMO: take the ego over (with ``mpc``) or leave it to SUMO, hold the
    leader's and the cut-in car's speeds, reset the controller for the run and watch the
    vehicles around the ego."""
    sim, ego = scenario.simulation, scenario.ego
    along = None if road.straight else ego_lane_of(road, scenario.road.ego_lane)
    lanes = choose_lanes(sumo.vehicle_states(), scenario, road,
                         origin_ends=along is not None and math.isfinite(along.end_s_m))
    ego_road = _ego_road(sumo, scenario, road, lanes, along)
    frame_road = ego_road.frame
    lane_width = road.spacing_m(lanes.origin, lanes.target)
    actuation: EgoActuation
    on_plant: PlantActuation | None = None
    if mpc is not None:
        sumo.take_over(EGO_ID, cg_to_front_m=ego.cg_to_front)
        if scripted_leader(scenario):
            sumo.hold_constant_speed(LEADER_ID, scenario.leader.speed)
        ego_now = find(sumo.vehicle_states(), EGO_ID)
        if ego_now is None:
            raise RuntimeError("the ego is not in the simulation at the takeover")
        start = ego_body_from_sumo(ego_now, frame_road, ego.cg_to_front)
        actuation = on_plant = PlantActuation(scenario, ego_road, mpc, start, ego_now)
    else:
        if scripted_leader(scenario):
            sumo.hold_constant_speed(LEADER_ID, scenario.leader.speed)
        actuation = SumoActuation(scenario, frame_road)
    cut_in = cut_in_start(scenario)
    motion = None
    if cut_in is not None:
        sumo.hold_constant_speed(CUT_IN_ID, cut_in.speed_mps)
        motion = CutInMotion(scenario.cut_in, lane_width, cut_in.front_pos_m, sumo.time_s)
    t_end = sumo.time_s + sim.duration
    controller.reset(RunSetup(scenario=scenario, step_s=sim.step_length,
                              start_time_s=sumo.time_s, end_time_s=t_end,
                              lane_width_m=lane_width,
                              speed_limit_mps=road.lanes[lanes.origin].speed_limit_mps,
                              lane_end_x_m=ego_road.lane_end_x_m,
                              change_from_x_m=ego_road.change_from_x_m))
    rig = _Rig(scenario, frame_road, ego_road, lane_width, lanes, t_end, actuation, on_plant,
               motion,
               Sensors(scenario.perception, sim.seed, sim.step_length),
               Tracker(TrackerSettings.of(scenario.perception)),
               StepRecorder(frame_road, lane_width))
    sumo.watch_around(EGO_ID, SENSOR_RANGE_M)
    return rig


def _ego_road(sumo: SumoSession, scenario: Scenario, road: RoadGeometry,
              lanes: LaneChoice, along: EgoLaneAlongRoute | None) -> EgoRoad:
    """The ego's road for the run (:mod:`sumo_lc.cosim.ego_road`): the rigid frame of a
    straight one-edge road, else the ego's lane along the route (``along``) from where SUMO
    has the ego now; both mirrored for a change to the right. Where the ego's lane ends and
    the change goes to the right, its lane is continued beside the right-hand neighbour
    (:func:`~sumo_lc.cosim.ego_road.ego_lane_of`) instead of the left-hand one."""
    side = lanes.direction.side
    if along is None:
        return straight_road(road, lanes.origin, side)
    ego_now = find(sumo.vehicle_states(), EGO_ID)
    if ego_now is None:
        raise RuntimeError("the ego is not in the simulation at the takeover")
    if side == -1 and math.isfinite(along.end_s_m):
        along = ego_lane_of(road, lanes.origin, side)
    horizon_s = (scenario.controller.prediction_horizon + 5) * scenario.controller.sample_time
    return road_along_route(road, ego_now, scenario.ego.cg_to_front, max(1.0, horizon_s),
                            along, side)


def choose_lanes(states: tuple[SumoVehicle, ...], scenario: Scenario,
                 road: RoadGeometry, origin_ends: bool = False) -> LaneChoice:
    """The change's origin and target lanes at the takeover: ``road.target_lane`` when
    given, else the lane-choice rule (:func:`~sumo_lc.controllers.lane_choice.
    choose_target_lane`) on what is seen ahead in each lane (every vehicle but the ego, by
    SUMO's lane, along the one straight edge) at the ego's desired speed (``ego.desired_speed``
    or the origin lane's limit); ``origin_ends``: the ego's lane ends along its route (the
    rule's mandatory change)."""
    origin, count = scenario.road.ego_lane, len(road.lanes)
    if scenario.road.target_lane >= 0:
        return fixed_choice(origin, scenario.road.target_lane, count, mandatory=origin_ends)
    ego = find(states, EGO_ID)
    if ego is None:
        raise RuntimeError("the ego is not in the simulation at the takeover")
    desired = (scenario.ego.desired_speed if scenario.ego.desired_speed > 0
               else road.lanes[origin].speed_limit_mps)
    seen = lanes_ahead(ego.lane_pos_m, [(s.lane_index, s.lane_pos_m - s.length_m, s.speed_mps)
                                        for s in states if s.veh_id != EGO_ID])
    return choose_target_lane(origin, seen, count, desired, origin_ends=origin_ends)


def _draw_plan(sumo: SumoSession, road: RoadFrame | LaneFrame, action: Action,
               drawn: Trajectory | None) -> Trajectory | None:
    """In the GUI, draw a lane change's reference when it is new; the reference now drawn."""
    if (sumo.gui and action.phase is Phase.LANE_CHANGE and action.reference is not None
            and action.reference is not drawn):
        drawn = action.reference
        pts = road.to_network(drawn.x_m[::10], drawn.y_m[::10])
        sumo.draw_polygon("plan", [tuple(p) for p in pts], color=(0, 200, 0, 255))
    return drawn


def run_loop(sumo: SumoSession, scenario: Scenario, road: RoadGeometry,
             controller: Controller, mpc: MpcController | None) -> LoopResult:
    """Drive one run from SUMO's current time to completion or ``simulation.duration``.

    ``mpc`` is the (reset) tracking controller for a controller with a PLANT ego model, None
    when SUMO drives. Ego, leader and the cut-in car (if any) must be in the simulation
    (verified insertion).
    """
    rig = _set_up(sumo, scenario, road, controller, mpc)
    braking: dict[str, BrakingLimits] = {}

    def limits_of(veh_id: str) -> BrakingLimits:  # a vType does not change: ask SUMO once
        if veh_id not in braking:
            braking[veh_id] = sumo.braking_limits(veh_id)
        return braking[veh_id]

    frame_road, lane_width = rig.frame_road, rig.lane_width_m
    leader_id = LEADER_ID if scripted_leader(scenario) else None
    watch = RunEnding(lane_width, scenario.simulation,
                      road.edges_from(rig.lanes.origin, rig.lanes.direction.side),
                      rig.ego_road.lane_end_x_m)
    step, drawn = 0, None
    action: Action | None = None
    timings = LoopTimings()
    clock = time.perf_counter
    loop_start = clock()
    while sumo.time_s < rig.end_time_s - 1e-9:
        t0 = clock()
        now = sumo.time_s
        states = sumo.states_around(EGO_ID)
        seen = rig.actuation.ego(states)
        if seen is None:
            break
        body, in_sumo, ego_state = seen
        sur = perceive(body, states, frame_road, lane_width, leader_id, EGO_ID,
                       braking_of=limits_of)
        sensed = rig.sensors.sense(body, sur, rig.plant_state, time_s=now)
        tracked = rig.tracker.tracked(sensed.surroundings, sensed.time_s)
        t1 = clock()
        # the observation carries the time its (possibly late) measurement was taken, so a
        # controller places what it plans from there where the ego was then
        action = controller.step(Observation(step, sensed.time_s, sensed.ego, tracked))
        drawn = _draw_plan(sumo, frame_road, action, drawn)
        timings.perception_s += t1 - t0
        timings.decision_s += clock() - t1
        sample = rig.move_ego(action, now, timings, sensed.plant)
        t2 = clock()
        rig.recorder.record(now, action.phase.value, in_sumo, ego_state, sur,
                            find(states, leader_id if leader_id is not None
                                 else sur.leader.veh_id if sur.leader else ""),
                            tracking_columns(sample, rig.ego_road.plant_frame)
                            if sample else None,
                            body if sample else None,
                            tuple(s for s in states if s.veh_id not in (EGO_ID, LEADER_ID)),
                            action.note,
                            rig.ego_road.reference_manoeuvre_ay(action.reference,
                                                                sample.reference)
                            if sample and action.reference is not None else math.nan)
        timings.logging_s += clock() - t2
        timings.steps += 1
        if watch.stops(now, body, in_sumo, sur, _sumo_collision(sumo), action, sample):
            break
        t3 = clock()
        rig.step_sumo(sumo, now + scenario.simulation.step_length)
        timings.sumo_s += clock() - t3
        step += 1
    frame = rig.recorder.frame()
    end = watch.final(frame, action)
    return LoopResult(timeseries=frame, outcome=end.outcome,
                      collision_partner=end.collision_partner,
                      collision_check=end.collision_check, detail=end.detail,
                      summary=controller.summary(), timings=timings,
                      loop_wall_time_s=clock() - loop_start, lanes=rig.lanes,
                      lane_width_m=rig.lane_width_m,
                      lane_end_x_m=rig.ego_road.lane_end_x_m)
