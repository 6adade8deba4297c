"""One co-simulation run: SUMO steps the traffic, the ego is driven by planner + MPC (or by
SUMO's own models, for the baselines), and every step is recorded.

``run_scenario(scenario, controller=...)`` is the whole job of ``sumo-lc run``: it starts SUMO
through the facade, inserts leader and ego exactly, runs the loop, computes the KPIs and, when
given a folder, writes the run's files (see :mod:`sumo_lc.cosim.outputs`).

Controllers:
    ``bezier-variable`` / ``bezier-constant``: the paper's planner (variable or constant
    speed) tracked by the MPC on the vehicle plant; the plant's pose is written into SUMO
    every step (moveToXY, keepRoute=2).
    ``sumo-lc2013``: the ego driven by SUMO's car following and LC2013 lane changing, with a
    continuous lane change (``--lanechange.duration``).
    ``sumo-sl2015``: SUMO's sublane model SL2015 (continuous lateral motion).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import LoopTimings, advance
from sumo_lc.controllers.bezier import BezierDriver, Decision, DriverSettings
from sumo_lc.controllers.decision import FollowingModel, GapThresholds
from sumo_lc.cosim.perception import EgoBody, perceive
from sumo_lc.cosim.records import StepRecorder, ego_body_from_sumo, plant_body, tracking_columns
from sumo_lc.cosim.sumo.facade import SumoOptions, SumoSession, VehicleState
from sumo_lc.cosim.sumo.network import RoadGeometry, check_lane_width, ego_frame_at, load_road
from sumo_lc.cosim.sumo.routes import EGO_ID, LEADER_ID, VehicleStart, write_routes
from sumo_lc.cosim.sumo.ssm import parse_ssm
from sumo_lc.errors import ScenarioError
from sumo_lc.kpi import safety
from sumo_lc.kpi.run import RunFacts, RunKpis, compute_run_kpis
from sumo_lc.planning.planner import Plan
from sumo_lc.vehicle.params import VehicleState as PlantState
from sumo_lc.vehicle.plant import VehiclePlant

CONTROLLERS = ("bezier-variable", "bezier-constant", "sumo-lc2013", "sumo-sl2015")
SUMO_BASELINE_LANE_CHANGE_DURATION_S = 3.0
"""``--lanechange.duration`` of the LC2013 baseline: a continuous 3 s change, since LC2013's
default instantaneous jump makes lateral KPIs meaningless."""
SETTLED_HEADING_RAD = math.radians(1.0)
SETTLED_OFFSET_M = 0.1
SENSOR_RANGE_M = 200.0
"""Vehicles farther than this from the ego are not perceived (a long-range radar's reach)."""
MAX_CONSECUTIVE_FALLBACKS = 25
"""Half a second of MPC fallbacks in a row ends the run as ``solver_failure``."""


class ControllerCache:
    """Built MPC controllers of one process, keyed by their settings.

    CasADi solvers are expensive to build and do not pickle: a worker builds each one once
    and reuses it for every run with the same ``[controller]`` and ``[vehicle]`` settings.
    """

    def __init__(self) -> None:
        self._controllers: dict[tuple, MpcController] = {}

    def mpc(self, scenario: Scenario) -> MpcController:
        key = (scenario.controller, scenario.vehicle)
        if key not in self._controllers:
            self._controllers[key] = MpcController(scenario.controller, scenario.vehicle)
        controller = self._controllers[key]
        controller.reset()
        return controller

    def __len__(self) -> int:
        return len(self._controllers)


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: its KPIs, its per-step table, the plan (if any) and its folder."""

    kpis: RunKpis
    timeseries: pd.DataFrame
    plan: Plan | None
    out_dir: Path | None
    timings: LoopTimings

    def kpi_row(self) -> dict[str, float | int | str]:
        return self.kpis.to_row()


@dataclasses.dataclass
class _Outcome:
    name: str = "timeout"
    partner: str = ""


def _validate(scenario: Scenario, controller: str, road: RoadGeometry) -> None:
    if controller not in CONTROLLERS:
        raise ScenarioError(f"unknown controller '{controller}': one of {', '.join(CONTROLLERS)}")
    check_lane_width(road, scenario.road.lane_width)
    sim = scenario.simulation
    if abs(scenario.controller.sample_time - sim.step_length) > 1e-12:
        raise ScenarioError(
            f"{scenario.name}: controller.sample_time = {scenario.controller.sample_time!r} s "
            f"must equal simulation.step_length = {sim.step_length!r} s (one MPC step per "
            "SUMO step)")
    needed = sim.ego_start + scenario.leader.gap + scenario.leader.length
    if needed + sim.duration * max(scenario.ego.speed, scenario.leader.speed) > road.length_m:
        raise ScenarioError(
            f"{scenario.name}: the road ({road.length_m:g} m) is too short for "
            f"simulation.duration = {sim.duration:g} s at {scenario.ego.speed:g} m/s from "
            f"simulation.ego_start = {sim.ego_start:g} m")


def _starts(scenario: Scenario, controller: str) -> tuple[VehicleStart, VehicleStart]:
    sim, ego, leader = scenario.simulation, scenario.ego, scenario.leader
    ego_start = VehicleStart(
        front_pos_m=sim.ego_start, speed_mps=ego.speed, length_m=ego.length,
        width_m=ego.width, max_speed_mps=ego.speed if controller.startswith("sumo-") else 70.0)
    leader_start = VehicleStart(
        front_pos_m=sim.ego_start + leader.gap + leader.length, speed_mps=leader.speed,
        length_m=leader.length, width_m=leader.width)
    return leader_start, ego_start


def _options(scenario: Scenario, controller: str, road: RoadGeometry, work: Path,
             gui: bool, keep_files: bool) -> SumoOptions:
    """SUMO's options; the FCD trace (for replays) only when the run folder is kept."""
    sim = scenario.simulation
    lateral: float | None = sim.lateral_resolution
    # ballistic position updates: what SUMO recommends, and needed by the background
    # drivers' action step (SUMO would switch to it itself, with a warning)
    extra: tuple[str, ...] = ("--step-method.ballistic", "true")
    if controller == "sumo-lc2013":
        lateral = None
        extra += ("--lanechange.duration", repr(SUMO_BASELINE_LANE_CHANGE_DURATION_S))
    return SumoOptions(
        network=road.net_path, routes=work / "routes.rou.xml", step_length_s=sim.step_length,
        seed=sim.seed, lateral_resolution_m=lateral,
        collision_output=work / "collisions.xml",
        ssm_output=work / "ssm.xml" if sim.ssm else None,
        fcd_output=work / "fcd.xml" if sim.fcd and keep_files else None, gui=gui,
        extra_args=extra)


@dataclasses.dataclass
class _SettleWatch:
    """Completion: the ego has stayed on the target lane's centre (within 0.1 m, heading within
    1 degree) for ``settle_time_s`` since it started changing lane."""

    lane_width_m: float
    settle_time_s: float
    since_s: float | None = None

    def done(self, time_s: float, body: EgoBody, changing: bool) -> bool:
        settled = (changing and abs(body.y_m - self.lane_width_m) <= SETTLED_OFFSET_M
                   and abs(body.yaw_rad) <= SETTLED_HEADING_RAD)
        if not settled:
            self.since_s = None
            return False
        self.since_s = time_s if self.since_s is None else self.since_s
        return time_s - self.since_s >= self.settle_time_s - 1e-9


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


def run_scenario(
    scenario: Scenario,
    *,
    controller: str = "bezier-variable",
    out_dir: Path | None = None,
    cache: ControllerCache | None = None,
    gui: bool = False,
) -> RunResult:
    """Run the scenario in SUMO with ``controller``; return (and optionally write) the result.

    Planner and solver failures are outcomes of the run (``infeasible_plan``,
    ``solver_failure``), not exceptions; a SUMO that cannot start, a network that disagrees
    with the scenario or a bad setting raise :class:`~sumo_lc.errors.SumoLcError`.
    """
    wall_start = time.perf_counter()
    road = load_road(scenario.network_path)
    _validate(scenario, controller, road)
    if controller.startswith("bezier-"):
        mode = controller.removeprefix("bezier-")
        scenario = dataclasses.replace(
            scenario, planner=dataclasses.replace(scenario.planner, velocity_mode=mode))
    with tempfile.TemporaryDirectory(prefix="sumo_lc_") as tmp:
        work = Path(tmp) if out_dir is None else Path(out_dir)
        work.mkdir(parents=True, exist_ok=True)
        leader_start, ego_start = _starts(scenario, controller)
        lane_change_model = {"sumo-lc2013": "LC2013", "sumo-sl2015": "SL2015"}.get(controller)
        write_routes(work / "routes.rou.xml", scenario.traffic, road, leader_start, ego_start,
                     depart_s=scenario.simulation.warmup,
                     ego_lane_change_model=lane_change_model, seed=scenario.simulation.seed,
                     prefill_end_m=_relevant_traffic_end_m(scenario, road))
        options = _options(scenario, controller, road, work, gui, keep_files=out_dir is not None)
        with SumoSession.start(options) as sumo:
            sumo.verify_insertion({LEADER_ID: leader_start, EGO_ID: ego_start},
                                  depart_s=scenario.simulation.warmup)
            loop = (_run_bezier if controller.startswith("bezier-") else _run_sumo_driven)
            frame, facts_partial, plan, timings = loop(sumo, scenario, road, cache)
        ssm = parse_ssm(options.ssm_output) if options.ssm_output else None
        facts = dataclasses.replace(
            facts_partial, controller=controller,
            pet_s=_pet(frame, scenario.road.lane_width),
            ssm_min_ttc_s=ssm.min_ttc_s if ssm else math.nan,
            ssm_conflicts=len(ssm.conflicts) if ssm else 0,
            wall_time_s=time.perf_counter() - wall_start)
        kpis = compute_run_kpis(frame, facts)
        if out_dir is not None:
            from sumo_lc.cosim.outputs import write_run

            write_run(work, scenario, options, frame, kpis, plan)
    return RunResult(kpis=kpis, timeseries=frame, plan=plan, out_dir=out_dir, timings=timings)


def _relevant_traffic_end_m(scenario: Scenario, road: RoadGeometry) -> float:
    """How far along the road prefilled traffic can still come within sensor range of the
    ego during the run: ahead of the ego's start by the sensor range plus what the ego can
    gain on the slowest background car over the run. Filling beyond is wasted SUMO time."""
    traffic = scenario.traffic
    scale = road.speed_limit_mps if traffic.speed_basis == "limit_factor" else 1.0
    gain_mps = max(scenario.ego.speed - traffic.speed_min * scale, 0.0)
    return (scenario.simulation.ego_start + SENSOR_RANGE_M + 50.0
            + gain_mps * scenario.simulation.duration)


def _pet(frame: pd.DataFrame, lane_width_m: float) -> float:
    """PET of the lane change against the target-lane follower (inf without one)."""
    entered = np.flatnonzero(frame["target_lane_offset"].to_numpy(float) > -lane_width_m / 2)
    if entered.size == 0:
        return math.inf
    follower = frame["target_follower_front_road_x"].to_numpy(float)
    if np.isnan(follower[entered[0]]):
        return math.inf
    return float(safety.lane_change_pet_s(
        frame["time"].to_numpy(float), frame["ego_rear_road_x"].to_numpy(float),
        follower, int(entered[0])))


def _facts(scenario: Scenario, outcome: _Outcome, trigger_index: int | None,
           planned_s: float, plan_time_s: float, loop_start: float) -> RunFacts:
    return RunFacts(scenario=scenario.name, seed=scenario.simulation.seed, controller="",
                    outcome=outcome.name, collision_partner=outcome.partner,
                    trigger_index=trigger_index, planned_duration_s=planned_s, pet_s=math.nan,
                    ssm_min_ttc_s=math.nan, ssm_conflicts=0, plan_time_s=plan_time_s,
                    loop_wall_time_s=time.perf_counter() - loop_start, wall_time_s=math.nan)


_LoopResult = tuple[pd.DataFrame, RunFacts, "Plan | None", LoopTimings]


def _run_bezier(sumo: SumoSession, scenario: Scenario, road: RoadGeometry,
                cache: ControllerCache | None) -> _LoopResult:
    sim, ego = scenario.simulation, scenario.ego
    frame_road = ego_frame_at(road, 0.0)
    lane_width = road.lane_centre_spacing_m
    dt = sim.step_length
    mpc = (cache if cache is not None else ControllerCache()).mpc(scenario)
    sumo.take_over(EGO_ID, cg_to_front_m=ego.cg_to_front)
    sumo.hold_constant_speed(LEADER_ID, scenario.leader.speed)
    start = ego_body_from_sumo(_find(sumo.vehicle_states(), EGO_ID), frame_road, ego.cg_to_front)
    plant = VehiclePlant(scenario.vehicle, PlantState.straight(ego.speed, start.x_m, 0.0),
                         dt_s=dt)
    trigger_gap = sim.trigger_gap if sim.trigger_gap >= 0 else scenario.leader.gap
    driver = BezierDriver(
        DriverSettings(
            trigger_gap_m=trigger_gap, gap_acceptance=sim.gap_acceptance,
            thresholds=GapThresholds(sim.min_time_gap_lead, sim.min_time_gap_follow,
                                     sim.min_ttc),
            following=FollowingModel(desired_speed_mps=ego.speed),
            cg_to_front_m=ego.cg_to_front,
            vehicle_width_m=max(ego.width, scenario.leader.width),
            lane_width_m=lane_width, speed_limit_mps=road.speed_limit_mps),
        scenario.planner, dt, sim.duration)
    recorder = StepRecorder(frame_road, lane_width)
    outcome = _Outcome()
    t_end = sumo.time_s + sim.duration
    settle = _SettleWatch(lane_width, sim.settle_time)
    fallbacks_in_row = 0
    step = 0
    sumo.watch_around(EGO_ID, SENSOR_RANGE_M)
    timings = LoopTimings()
    loop_start = time.perf_counter()
    clock = time.perf_counter
    while sumo.time_s < t_end - 1e-9:
        t0 = clock()
        now = sumo.time_s
        states = sumo.states_around(EGO_ID)
        ego_state = _find(states, EGO_ID)
        ego_sumo = ego_body_from_sumo(ego_state, frame_road, ego.cg_to_front)
        body = plant_body(plant.state, scenario)
        sur = perceive(body, states, frame_road, lane_width, LEADER_ID, EGO_ID)
        t1 = clock()
        decision: Decision = driver.decide(step, now, body.x_m, body.speed_mps, sur)
        if driver.plan is not None and step == driver.trigger_index and sumo.gui:
            pts = frame_road.to_network(driver.reference.x_m[::10], driver.reference.y_m[::10])
            sumo.draw_polygon("plan", [tuple(p) for p in pts], color=(0, 200, 0, 255))
        timings.perception_s += t1 - t0
        timings.decision_s += clock() - t1
        sample = advance(plant, mpc, decision.reference, now, timings)
        t2 = clock()
        leader_state = _find(states, LEADER_ID, required=False)
        recorder.record(now, decision.phase, ego_sumo, ego_state, sur, leader_state,
                        tracking_columns(sample, frame_road), body)
        timings.logging_s += clock() - t2
        timings.steps += 1
        partner = sur.collision_partner or _sumo_collision(sumo)
        if partner:
            outcome = _Outcome("collision", partner)
            break
        if driver.failed_at_trigger:
            outcome = _Outcome("infeasible_plan")
            break
        fallbacks_in_row = fallbacks_in_row + 1 if sample.command.fallback else 0
        if fallbacks_in_row >= MAX_CONSECUTIVE_FALLBACKS:
            outcome = _Outcome("solver_failure")
            break
        if settle.done(now, body, driver.changing_lane):
            outcome = _Outcome("completed")
            break
        t3 = clock()
        nxt = sample.next_state
        xy = frame_road.to_network(nxt.x_m, nxt.y_m)
        sumo.set_pose(EGO_ID, float(xy[0]), float(xy[1]),
                      float(frame_road.yaw_to_network(nxt.yaw_rad)), nxt.speed_mps)
        _drive_leader(sumo, scenario, now + dt)
        sumo.step()
        timings.sumo_s += clock() - t3
        step += 1
    if outcome.name == "timeout" and not driver.changing_lane:
        outcome = _Outcome("no_gap")
    planned = driver.plan.manoeuvre_time_s if driver.plan else math.nan
    facts = _facts(scenario, outcome, driver.trigger_index, planned, driver.plan_time_s,
                   loop_start)
    return recorder.frame(), facts, driver.plan, timings


def _run_sumo_driven(sumo: SumoSession, scenario: Scenario, road: RoadGeometry,
                     cache: ControllerCache | None) -> _LoopResult:
    sim, ego = scenario.simulation, scenario.ego
    frame_road = ego_frame_at(road, 0.0)
    lane_width = road.lane_centre_spacing_m
    sumo.hold_constant_speed(LEADER_ID, scenario.leader.speed)
    recorder = StepRecorder(frame_road, lane_width)
    outcome = _Outcome()
    t_end = sumo.time_s + sim.duration
    settle = _SettleWatch(lane_width, sim.settle_time)
    left_lane = False
    sumo.watch_around(EGO_ID, SENSOR_RANGE_M)
    timings = LoopTimings()
    clock = time.perf_counter
    loop_start = clock()
    while sumo.time_s < t_end - 1e-9:
        t0 = clock()
        now = sumo.time_s
        states = sumo.states_around(EGO_ID)
        ego_state = _find(states, EGO_ID, required=False)
        if ego_state is None:
            break  # SUMO took the ego off the road (end of route)
        body = ego_body_from_sumo(ego_state, frame_road, ego.cg_to_front)
        sur = perceive(body, states, frame_road, lane_width, LEADER_ID, EGO_ID)
        t1 = clock()
        recorder.record(now, "sumo", body, ego_state, sur,
                        _find(states, LEADER_ID, required=False), None, None)
        timings.perception_s += t1 - t0
        timings.logging_s += clock() - t1
        timings.steps += 1
        partner = sur.collision_partner or _sumo_collision(sumo)
        if partner:
            outcome = _Outcome("collision", partner)
            break
        left_lane = left_lane or abs(body.y_m) > SETTLED_OFFSET_M
        if settle.done(now, body, left_lane):
            outcome = _Outcome("completed")
            break
        t2 = clock()
        _drive_leader(sumo, scenario, now + sim.step_length)
        sumo.step()
        timings.sumo_s += clock() - t2
    if outcome.name == "timeout" and not left_lane:
        outcome = _Outcome("no_gap")
    return (recorder.frame(), _facts(scenario, outcome, None, math.nan, math.nan, loop_start),
            None, timings)


def _find(states: tuple[VehicleState, ...], veh_id: str,
          required: bool = True) -> VehicleState | None:
    for s in states:
        if s.veh_id == veh_id:
            return s
    if required:
        raise ScenarioError(f"vehicle '{veh_id}' left the simulation unexpectedly")
    return None
