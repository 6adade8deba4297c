"""Checks that span sections of a scenario: each section validates its own keys, these the
keys whose allowed values depend on another section's.

Called by the scenario loader (:func:`sumo_lc.config.scenario.load_scenario`, and every
``--set`` override) once all sections are built, so that ``sumo-lc plan``, ``run`` and
``sweep`` refuse the same scenarios before anything runs. Here rather than in
:mod:`sumo_lc.controllers.monitor`, whose keys they concern, because the controllers import
the scenario: the loader importing them would close an import cycle.
"""

from __future__ import annotations

from sumo_lc.config.sections import MonitorConfig, SimulationConfig
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.units import GRAVITY_MPS2
from sumo_lc.vehicle.mismatch import NOMINAL, PlantConfig, plant_params
from sumo_lc.vehicle.params import VehicleParams

_TOLERANCE = 1e-12


def check_across_sections(origin: str, *, monitor: MonitorConfig, vehicle: VehicleParams,
                          planner: PlannerConfig, simulation: SimulationConfig,
                          plant: PlantConfig, **_other_sections: object) -> None:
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
      period at which re-plans can happen.
    """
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
                     monitor: MonitorConfig) -> None:
    """Refuse settings that would do nothing: a ``[monitor]`` key given a value other than
    its default while the monitor is off (``planner.replan_period`` = 0). (A resolved
    scenario file writes every key with its value; defaults there are harmless.)"""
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
