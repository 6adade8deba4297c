"""Checks that span sections of a scenario: each section validates its own keys, these the
keys whose allowed values depend on another section's.

Called by the scenario loader (:func:`sumo_lc.config.scenario.load_scenario`, and every
``--set`` override) once all sections are built, so that ``sumo-lc plan``, ``run`` and
``sweep`` refuse the same scenarios before anything runs. Here rather than in
:mod:`sumo_lc.controllers.monitor`, whose keys they concern, because the controllers import
the scenario: the loader importing them would close an import cycle.
"""

from __future__ import annotations

import dataclasses

from sumo_lc.config.sections import (
    CutInConfig,
    EgoConfig,
    LeaderConfig,
    MonitorConfig,
    RoadConfig,
    SimulationConfig,
)
from sumo_lc.config.traffic import TrafficConfig
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.mismatch import NOMINAL, PlantConfig, plant_params
from sumo_lc.vehicle.params import VehicleParams

_TOLERANCE = 1e-12


def check_across_sections(origin: str, *, monitor: MonitorConfig, vehicle: VehicleParams,
                          planner: PlannerConfig, simulation: SimulationConfig,
                          plant: PlantConfig, ego: EgoConfig, traffic: TrafficConfig,
                          **_other_sections: object) -> None:
    """Raise :class:`~sumo_lc.errors.ScenarioError` (one line naming both keys, their values
    and what is allowed, prefixed with ``origin``) on the first of the following; the
    sections come by name (``check_across_sections(origin, **sections)``):

    * ``monitor.min_brake`` or ``monitor.max_brake`` above the friction limit
      ``plant.friction`` * g (the road; ``vehicle.friction`` when the plant keeps the
      nominal) while the monitor is on (``planner.replan_period`` > 0): no
      vehicle on that road brakes harder;
    * a ``[plant]`` that makes an implausible vehicle of ``[vehicle]``
      (:func:`~sumo_lc.vehicle.mismatch.plant_params`);
    * ``planner.replan_period`` > 0 but shorter than ``simulation.step_length``, the control
      period at which re-plans can happen;
    * ``simulation.step_length`` not a whole number of milliseconds (SUMO's clock: it would
      step another length than the plant integrates), or below 1 ms;
    * ``traffic.action_step_s`` not 0 and not a whole multiple of the step (SUMO would round
      it silently);
    * a wheelbase (``vehicle.cg_to_front_axle`` + ``cg_to_rear_axle``) whose axles lie
      outside the ego's body (``ego.length``, ``ego.cg_to_front``).
    """
    _check_clock(origin, simulation, traffic)
    _check_body(origin, vehicle, ego)
    try:
        plant_params(vehicle, plant)
    except ParameterError as err:
        raise ScenarioError(
            f"{origin}: {err.key} = {err.value!r}: expected {err.allowed}") from None
    road_key, mu = (("plant.friction", plant.friction) if plant.friction != NOMINAL
                    else ("vehicle.friction", vehicle.friction))
    limit = mu * GRAVITY_MPS2
    for key in ("min_brake", "max_brake") if planner.replan_period > 0 else ():
        value = getattr(monitor, key)
        if value > limit + _TOLERANCE:
            raise ScenarioError(
                f"{origin}: monitor.{key} = {value!r} m/s^2 is above the friction limit "
                f"{road_key} * g = {mu!r} * {GRAVITY_MPS2:g} = {limit:.2f} "
                f"m/s^2: expected at most {limit:.2f} (or a larger {road_key})")
    period, step = planner.replan_period, simulation.step_length
    periods = period / step
    if period >= step and abs(periods - round(periods)) > 1e-6:
        raise ScenarioError(
            f"{origin}: planner.replan_period = {period!r} s is not a whole number of control "
            f"periods simulation.step_length = {step!r} s: expected a multiple of {step!r} s "
            f"(e.g. {round(periods) * step:g})")
    if 0.0 < period < step - _TOLERANCE:
        raise ScenarioError(
            f"{origin}: planner.replan_period = {period!r} s is shorter than the control "
            f"period simulation.step_length = {step!r} s: expected 0 (plan once) or at least "
            f"{step!r} s")


def check_given_keys(origin: str, given: frozenset[str], planner: PlannerConfig,
                     monitor: MonitorConfig, simulation: SimulationConfig) -> None:
    """Refuse settings that would do nothing: a ``[monitor]`` key given a value other than
    its default while the monitor is off (``planner.replan_period`` = 0); a
    ``simulation.settle_time`` given that is not shorter than ``simulation.duration`` (no run
    could complete: each would end ``timeout``; a short run with the default settle time,
    to look at its start, stays allowed). (A resolved scenario file writes every key with
    its value; defaults there are harmless.)"""
    if ("simulation.settle_time" in given
            and simulation.settle_time >= simulation.duration - _TOLERANCE
            and simulation.settle_time != SimulationConfig().settle_time):
        raise ScenarioError(
            f"{origin}: simulation.settle_time = {simulation.settle_time!r} s is not shorter "
            f"than simulation.duration = {simulation.duration!r} s: no run could complete "
            "(each would end 'timeout'); expected a longer duration or a shorter settle_time")
    if planner.replan_period > 0:
        return
    defaults = MonitorConfig()
    unused = sorted(k for k in given if k.startswith("monitor.")
                    and getattr(monitor, k.removeprefix("monitor."))
                    != getattr(defaults, k.removeprefix("monitor.")))
    if unused:
        raise ScenarioError(
            f"{origin}: {unused[0]} is set but the safety monitor is off "
            f"(planner.replan_period = 0 plans once): set planner.replan_period > 0 to use "
            f"[monitor], or drop the key")


def _check_clock(origin: str, simulation: SimulationConfig, traffic: TrafficConfig) -> None:
    step = simulation.step_length
    ms = step * 1000.0
    if step < 0.001 - _TOLERANCE or abs(ms - round(ms)) > 1e-6:
        raise ScenarioError(
            f"{origin}: simulation.step_length = {step!r} s: expected a whole number of "
            "milliseconds, at least 0.001 s (SUMO counts time in whole ms: it would step "
            "another length than the plant integrates, or not start)")
    action = traffic.action_step_s
    ratio = action / step
    if action > 0 and (ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6):
        raise ScenarioError(
            f"{origin}: traffic.action_step_s = {action!r} s is not a whole multiple of "
            f"simulation.step_length = {step!r} s (SUMO would round it to a multiple "
            f"silently): expected 0 or a multiple of {step!r} s")


def _check_body(origin: str, vehicle: VehicleParams, ego: EgoConfig) -> None:
    front_overhang = ego.cg_to_front - vehicle.cg_to_front_axle
    rear_overhang = (ego.length - ego.cg_to_front) - vehicle.cg_to_rear_axle
    if front_overhang < 0 or rear_overhang < 0:
        raise ScenarioError(
            f"{origin}: vehicle.cg_to_front_axle + cg_to_rear_axle = "
            f"{vehicle.cg_to_front_axle!r} + {vehicle.cg_to_rear_axle!r} m puts an axle outside "
            f"the body (ego.length = {ego.length!r} m, ego.cg_to_front = {ego.cg_to_front!r} m): "
            "expected cg_to_front_axle <= ego.cg_to_front and cg_to_rear_axle <= ego.length - "
            "ego.cg_to_front")


TAKEOVER_KEYS = {
    "simulation.warmup": "the takeover's time is road.takeover_time's",
    "simulation.ego_start": "the takeover's place is road.takeover_position's",
    "road.ego_lane": "the ego starts in the lane the vehicle is in at the takeover",
    "ego.speed": "the ego starts at the vehicle's speed at the takeover",
    **{f"cut_in.{f.name}": "the scripted cut-in car is placed ahead of an ego sumo_lc inserts"
       for f in dataclasses.fields(CutInConfig)},
}
"""The keys of an ego sumo_lc inserts (and of the cut-in car placed relative to it),
meaningless when it takes over a vehicle of the route files (``road.ego_vehicle``), with what
decides instead."""


def unused_keys(road: RoadConfig) -> frozenset[str]:
    """The keys ``road.trigger`` and ``road.ego_vehicle`` make meaningless (dotted): every
    ``[leader]`` key without the scripted leader (a trigger other than ``leader``),
    ``simulation.trigger_gap`` with ``lane_end`` (the mandatory change is wished from the
    takeover), and where the ego is a vehicle taken over the keys of an inserted one
    (:data:`TAKEOVER_KEYS`). :func:`check_road_keys` refuses them when given; the written
    resolved scenario leaves them out, so that it loads again as it ran."""
    keys = set(TAKEOVER_KEYS) if road.ego_vehicle else set()
    if road.trigger == "leader":
        return frozenset(keys)
    keys.update(f"leader.{f.name}" for f in dataclasses.fields(LeaderConfig))
    if road.trigger == "lane_end":
        keys.add("simulation.trigger_gap")
    return frozenset(keys)


def check_road_keys(origin: str, given: frozenset[str], road: RoadConfig,
                    simulation: SimulationConfig) -> None:
    """Refuse what ``road.trigger`` makes meaningless: ``[leader]`` keys given while no
    scripted leader is inserted (a trigger other than ``leader``), and a trigger gap that
    would be the scripted leader's (``simulation.trigger_gap`` = -1) without one, or any
    trigger gap with ``road.trigger = 'lane_end'`` (the mandatory change is wished from the
    takeover); and with ``road.ego_vehicle`` the keys of an inserted ego
    (:data:`TAKEOVER_KEYS`)."""
    if road.ego_vehicle:
        taken = sorted(k for k in given if k in TAKEOVER_KEYS)
        if taken:
            raise ScenarioError(
                f"{origin}: {taken[0]} is set but road.ego_vehicle = {road.ego_vehicle!r} "
                f"is taken over, not inserted ({TAKEOVER_KEYS[taken[0]]}): drop {taken[0]}")
    if road.trigger == "leader":
        return
    leader_keys = sorted(k for k in given if k.startswith("leader."))
    if leader_keys:
        raise ScenarioError(
            f"{origin}: {leader_keys[0]} is set but road.trigger = {road.trigger!r} inserts no "
            "scripted leader: drop the [leader] keys, or set road.trigger = 'leader'")
    if road.trigger == "slower_vehicle" and simulation.trigger_gap < 0:
        raise ScenarioError(
            f"{origin}: simulation.trigger_gap = {simulation.trigger_gap!r} means the scripted "
            f"leader's gap, but road.trigger = 'slower_vehicle' has none: give "
            "simulation.trigger_gap in [0, 500] m (the gap to the vehicle ahead at which the "
            "change is wished)")
    if "simulation.trigger_gap" in given & unused_keys(road):
        raise ScenarioError(
            f"{origin}: simulation.trigger_gap = {simulation.trigger_gap!r} has no effect with "
            "road.trigger = 'lane_end': the mandatory change is wished from the takeover; "
            "drop simulation.trigger_gap")
