"""One co-simulation run: SUMO steps the traffic, a controller drives the ego, every step is
recorded, and the KPIs are computed from the records.

``run_scenario(scenario, controller=...)`` is the whole job of ``sumo-lc run``: it starts SUMO
through the facade, inserts leader, ego and the cut-in car (if any) exactly, runs
:func:`~sumo_lc.cosim.loop.run_loop`, computes the KPIs and, when given a folder, writes the
run's files (see :mod:`sumo_lc.cosim.outputs`). Controllers are named by
:class:`~sumo_lc.controllers.registry.ControllerRef` (built-ins, ``module:Class``, entry
points); SUMO is set up for the controller's :class:`~sumo_lc.controllers.interface.EgoModel`.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from pathlib import Path

import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.control.friction import controller_vehicle
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import LoopTimings
from sumo_lc.controllers.interface import Controller, ControllerSummary, EgoModel
from sumo_lc.controllers.registry import ControllerRef, resolve
from sumo_lc.controllers.sumo_models import ONLY_WORLD, traffic_world
from sumo_lc.cosim.cut_in import check_cut_in, cut_in_start
from sumo_lc.cosim.loop import SENSOR_RANGE_M, run_loop, scripted_leader
from sumo_lc.cosim.outputs import write_run
from sumo_lc.cosim.sumo.facade import SumoOptions, SumoSession
from sumo_lc.cosim.sumo.messages import emergency_brakings, messages_to
from sumo_lc.cosim.sumo.network import RoadGeometry, check_lane_width, load_road
from sumo_lc.cosim.sumo.routes import CUT_IN_ID, EGO_ID, LEADER_ID, VehicleStart, write_routes
from sumo_lc.cosim.sumo.ssm import parse_ssm
from sumo_lc.cosim.sumo.user_road import check_user_road
from sumo_lc.cosim.takeover import Takeover, as_taken_over, take_over
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.kpi.outcomes import World
from sumo_lc.kpi.run import RunFacts, RunKpis, compute_run_kpis

SUMO_LOG = "sumo.log"
"""SUMO's console messages of the run (its warnings), in the run folder."""
_BACKGROUND_MODEL = {World.SUBLANE: "SL2015", World.LC2013: "LC2013"}
SUMO_BASELINE_LANE_CHANGE_DURATION_S = 3.0
"""``--lanechange.duration`` of the LC2013 baseline: a continuous 3 s change, since LC2013's
default instantaneous jump makes lateral KPIs meaningless."""


class ControllerCache:
    """What one process builds once and reuses for every run: controllers by name, and MPC
    controllers keyed by their settings.

    CasADi solvers are expensive to build and do not pickle: a worker builds each one once
    (or loads it from the on-disk solver cache) and reuses it for every run with the same
    ``[controller]`` and ``[vehicle]`` settings.
    """

    def __init__(self) -> None:
        self._mpcs: dict[tuple, MpcController] = {}
        self._controllers: dict[ControllerRef, Controller] = {}

    def mpc(self, scenario: Scenario) -> MpcController:
        """The MPC for the scenario's settings, reset."""
        vehicle = controller_vehicle(scenario.vehicle, scenario.plant, scenario.controller)
        key = (scenario.controller, vehicle)
        if key not in self._mpcs:
            self._mpcs[key] = MpcController(scenario.controller, vehicle)
        controller = self._mpcs[key]
        controller.reset()
        return controller

    def controller(self, ref: ControllerRef) -> Controller:
        """The controller named ``ref``, built on first use."""
        if ref not in self._controllers:
            self._controllers[ref] = ref.build()
        return self._controllers[ref]

    def __len__(self) -> int:
        return len(self._mpcs)


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: its KPIs, its per-step table, the controller's summary (with the plan,
    if any), the folder it was written to and where the loop's time went."""

    kpis: RunKpis
    timeseries: pd.DataFrame
    summary: ControllerSummary
    out_dir: Path | None
    timings: LoopTimings

    @property
    def plan(self) -> object | None:
        """The controller's plan object (a :class:`~sumo_lc.planning.planner.Plan` for the
        Bezier controllers), or None."""
        return self.summary.plan

    def kpi_row(self) -> dict[str, float | int | str]:
        return self.kpis.to_row()


def _validate(scenario: Scenario, road: RoadGeometry, taken_over: bool = False) -> None:
    """The scenario against its road before SUMO starts; ``taken_over``: the ego is a vehicle
    of the route files, whose start (lane, place, speed) is checked at the takeover
    (:func:`_validate_takeover`)."""
    origin, target = scenario.road.ego_lane, scenario.road.target_lane
    count = len(road.lanes)
    for key, lane in (("road.ego_lane", origin), ("road.target_lane", target)):
        if lane >= count:
            raise ScenarioError(
                f"{scenario.name}: {key} = {lane}: network {road.net_path.name} (edge "
                f"{road.edge_id!r}) has lanes 0 to {count - 1}")
    for lane, flow in enumerate(scenario.traffic.flows_vph):
        if flow > 0 and lane >= count:
            raise ScenarioError(
                f"{scenario.name}: traffic.flow_lane{lane}_vph = {flow!r}: network "
                f"{road.net_path.name} has no lane {lane} (lanes 0 to {count - 1}): expected 0")
    neighbours = (target,) if target >= 0 else tuple(
        k for k in (origin - 1, origin + 1) if 0 <= k < count)
    check_lane_width(road, scenario.road.lane_width, lanes=(origin, *neighbours))
    try:
        scenario.planner.resolved(road.speed_limit_mps)
    except ParameterError as err:
        raise ScenarioError(f"{scenario.name}: {err.key} = {err.value!r}: expected "
                            f"{err.allowed}") from None
    sim = scenario.simulation
    if abs(scenario.controller.sample_time - sim.step_length) > 1e-12:
        raise ScenarioError(
            f"{scenario.name}: controller.sample_time = {scenario.controller.sample_time!r} s "
            f"must equal simulation.step_length = {sim.step_length!r} s (one MPC step per "
            "SUMO step)")
    check_cut_in(scenario, road.length_m)
    if taken_over:
        return
    scripted = scripted_leader(scenario)
    needed = sim.ego_start + (scenario.leader.gap + scenario.leader.length if scripted else 0.0)
    fastest = max(scenario.ego.speed, scenario.leader.speed if scripted else 0.0)
    if needed + sim.duration * fastest > road.length_m:
        raise ScenarioError(
            f"{scenario.name}: the road ({road.length_m:g} m) is too short for "
            f"simulation.duration = {sim.duration:g} s at {scenario.ego.speed:g} m/s from "
            f"simulation.ego_start = {sim.ego_start:g} m")


def _validate_takeover(scenario: Scenario, road: RoadGeometry, takeover: Takeover) -> None:
    """What :func:`_validate` checks of an inserted ego, for the vehicle taken over: the
    lanes the change may use, the route left for the run."""
    place = takeover.place
    lanes = (place.lane_index, *(k for k in (place.lane_index - 1, place.lane_index + 1)
                                  if 0 <= k < len(road.lanes)))
    check_lane_width(road, scenario.road.lane_width, lanes=lanes)
    left_m = road.length_m - place.along_route_m
    if scenario.simulation.duration * place.speed_mps > left_m:
        raise ScenarioError(
            f"{scenario.name}: the route of {takeover.veh_id!r} has {left_m:.0f} m left after "
            f"the takeover ({takeover.describe()}): too short for simulation.duration = "
            f"{scenario.simulation.duration:g} s at {place.speed_mps:.2f} m/s; expected a "
            "shorter duration or an earlier takeover")


def _starts(scenario: Scenario,
            ego_model: EgoModel) -> tuple[VehicleStart | None, VehicleStart]:
    sim, ego, leader = scenario.simulation, scenario.ego, scenario.leader
    lane = scenario.road.ego_lane
    ego_start = VehicleStart(
        front_pos_m=sim.ego_start, speed_mps=ego.speed, length_m=ego.length,
        width_m=ego.width, lane_index=lane,
        # SUMO's own ego keeps the inserted ego's speed; one taking a vehicle over drives
        # at the road's limits, as that vehicle did
        max_speed_mps=(70.0 if ego_model is EgoModel.PLANT or scenario.road.ego_vehicle
                       else ego.speed))
    leader_start = VehicleStart(
        front_pos_m=sim.ego_start + leader.gap + leader.length, speed_mps=leader.speed,
        length_m=leader.length, width_m=leader.width, lane_index=lane)
    return (leader_start if scripted_leader(scenario) else None), ego_start


def _options(scenario: Scenario, world: World, road: RoadGeometry, work: Path,
             gui: bool, keep_files: bool, user_routes: tuple[Path, ...] = ()) -> SumoOptions:
    """SUMO's options, the same for every ego in one traffic ``world``; the FCD trace (for
    replays) only when the run folder is kept."""
    sim = scenario.simulation
    lateral: float | None = sim.lateral_resolution
    # ballistic position updates: what SUMO recommends, and needed by the background
    # drivers' action step (SUMO would switch to it itself, with a warning)
    extra: tuple[str, ...] = ("--step-method.ballistic", "true")
    if world is World.LC2013:
        lateral = None  # SUMO refuses LC2013 under the sublane model
        extra += ("--lanechange.duration", repr(SUMO_BASELINE_LANE_CHANGE_DURATION_S))
    return SumoOptions(
        network=road.net_path, routes=work / "routes.rou.xml", step_length_s=sim.step_length,
        seed=sim.seed, lateral_resolution_m=lateral,
        collision_output=work / "collisions.xml",
        ssm_output=work / "ssm.xml" if sim.ssm else None,
        fcd_output=work / "fcd.xml" if sim.fcd and keep_files else None, gui=gui,
        extra_args=extra, extra_routes=user_routes, route=road.route)


def run_scenario(
    scenario: Scenario,
    *,
    controller: str | ControllerRef | None = None,
    out_dir: Path | None = None,
    cache: ControllerCache | None = None,
    gui: bool = False,
) -> RunResult:
    """Run the scenario in SUMO with ``controller`` (default: the scenario's
    ``simulation.controller``); return (and optionally write) the result.

    Planner and solver failures are outcomes of the run (``infeasible_plan``,
    ``solver_failure``), not exceptions; a SUMO that cannot start, a network that disagrees
    with the scenario, an unusable controller or a bad setting raise
    :class:`~sumo_lc.errors.SumoLcError`. With ``out_dir`` the run folder's numbers are
    written (tables, resolved scenario, SUMO's outputs, the replay); its figures are
    :func:`sumo_lc.plots.run.write_run_figures`'s.
    """
    wall_start = time.perf_counter()
    ref, scenario = resolve(scenario, controller)
    cache = cache if cache is not None else ControllerCache()
    driver = cache.controller(ref)
    if scripted_leader(scenario):
        _ = scenario.situation  # no slower leader: InfeasiblePlanError, as sumo-lc plan says
    user = check_user_road(scenario.road, scenario.simulation, scenario.network_path)
    road = load_road(scenario.network_path, route=user.ego_route)
    _validate(scenario, road, taken_over=bool(scenario.road.ego_vehicle))
    ego_model = driver.ego_model
    world = traffic_world(scenario.simulation.world, ego_model)
    if world is None:
        raise ScenarioError(
            f"simulation.world = '{scenario.simulation.world}' cannot host the controller "
            f"{ref.name}: SUMO runs its {ego_model.value} ego only in "
            f"{ONLY_WORLD[ego_model].value}: give that world, or auto")
    with tempfile.TemporaryDirectory(prefix="sumo_lc_") as tmp:
        work = Path(tmp) if out_dir is None else Path(out_dir)
        work.mkdir(parents=True, exist_ok=True)
        leader_start, ego_start = _starts(scenario, ego_model)
        cut_in = cut_in_start(scenario)
        starts = {**({LEADER_ID: leader_start} if leader_start else {}), EGO_ID: ego_start,
                  **({CUT_IN_ID: cut_in} if cut_in else {})}
        write_routes(work / "routes.rou.xml", scenario.traffic, road, leader_start, ego_start,
                     depart_s=scenario.simulation.warmup,
                     ego_lane_change_model=(None if ego_model is EgoModel.PLANT
                                            else ego_model.value),
                     seed=scenario.simulation.seed,
                     prefill_end_m=(road.length_m if scenario.road.ego_vehicle  # anywhere
                                    else _relevant_traffic_end_m(scenario, road)),
                     background_lane_change_model=_BACKGROUND_MODEL[world], cut_in=cut_in,
                     insert_ego=not scenario.road.ego_vehicle)
        options = _options(scenario, world, road, work, gui, keep_files=out_dir is not None,
                           user_routes=user.route_files)
        mpc = cache.mpc(scenario) if ego_model is EgoModel.PLANT else None
        log = work / SUMO_LOG
        with messages_to(log), SumoSession.start(options) as sumo:
            driven = scenario
            if scenario.road.ego_vehicle:
                takeover = take_over(sumo, scenario)
                _validate_takeover(scenario, road, takeover)
                driven = as_taken_over(scenario, takeover)
            else:
                sumo.verify_insertion(starts, depart_s=scenario.simulation.warmup)
            loop = run_loop(sumo, driven, road, driver, mpc)
        ssm = parse_ssm(options.ssm_output) if options.ssm_output else None
        frame = loop.timeseries
        facts = RunFacts(
            scenario=scenario.name, seed=scenario.simulation.seed, controller=ref.name,
            world=world.value,
            outcome=loop.outcome.value, collision_partner=loop.collision_partner,
            collision_check=loop.collision_check,
            outcome_detail=loop.detail,
            trigger_time_s=loop.summary.trigger_time_s,
            planned_duration_s=loop.summary.planned_duration_s,
            lane_width_m=loop.lane_width_m,
            origin_lane=loop.lanes.origin, target_lane=loop.lanes.target,
            lane_choice=loop.lanes.reason.value,
            settle_time_s=scenario.simulation.settle_time, ego_length_m=scenario.ego.length,
            ego_width_m=scenario.ego.width, ego_cg_to_front_m=scenario.ego.cg_to_front,
            ax_limit_mps2=scenario.planner.ax_max,
            ay_limit_mps2=scenario.planner.lateral_accel_limit_mps2,
            speed_limit_mps=scenario.planner.resolved(road.speed_limit_mps).v_max,
            ssm_min_ttc_s=ssm.min_ttc_s if ssm else math.nan,
            ssm_conflicts=len(ssm.conflicts) if ssm else 0,
            emergency_brakings=emergency_brakings(log),
            plan_time_s=loop.summary.plan_time_s, loop_wall_time_s=loop.loop_wall_time_s,
            replans=loop.summary.replans,
            replan_time_median_s=loop.summary.replan_time_median_s,
            replan_time_p99_s=loop.summary.replan_time_p99_s,
            monitor_decisions=loop.summary.monitor_decisions,
            planning_failures=loop.summary.planning_failures,
            first_wish_time_s=loop.summary.first_wish_time_s,
            gaps_considered=loop.summary.gaps_considered,
            gap_rechoices=loop.summary.gap_rechoices,
            lane_end_x_m=loop.lane_end_x_m,
            wall_time_s=time.perf_counter() - wall_start)
        kpis = compute_run_kpis(frame, facts)
        if out_dir is not None:
            write_run(work, scenario, options, frame, kpis)
    return RunResult(kpis=kpis, timeseries=frame, summary=loop.summary, out_dir=out_dir,
                     timings=loop.timings)


def _relevant_traffic_end_m(scenario: Scenario, road: RoadGeometry) -> float:
    """How far along the road prefilled traffic can still come within sensor range of the
    ego during the run: ahead of the ego's start by the sensor range plus what the ego can
    gain on the slowest background car over the run. Filling beyond is wasted SUMO time."""
    traffic = scenario.traffic
    scale = road.speed_limit_mps if traffic.speed_basis == "limit_factor" else 1.0
    gain_mps = max(scenario.ego.speed - traffic.speed_min * scale, 0.0)
    return (scenario.simulation.ego_start + SENSOR_RANGE_M + 50.0
            + gain_mps * scenario.simulation.duration)
