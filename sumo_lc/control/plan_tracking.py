"""Plan a scenario and track the plan with the MPC on the plant, without SUMO (Fig. 10 / 11).

The paper's tracking figures compare, for one case on a clear road, the variable- and the
constant-speed plan: both are planned from the scenario (``planner.velocity_mode`` replaced),
sampled at the controller's period with :data:`TAIL_S` of straight driving after the
manoeuvre, and tracked from a state exactly on the reference. :func:`track_scenario` does
this for every mode; :func:`timeseries_table` and :func:`kpi_table` give the long tables the
``sumo-lc track`` command writes. No files are written here.
"""

from __future__ import annotations

import dataclasses
import math

import pandas as pd

import sumo_lc
from sumo_lc.config.scenario import Scenario
from sumo_lc.control.friction import controller_vehicle
from sumo_lc.control.mpc import MpcController
from sumo_lc.control.tracking import TrackingResult, track
from sumo_lc.planning.planner import Plan
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.mismatch import plant_params

VELOCITY_MODES = ("variable", "constant")
"""The speed modes of the paper's comparison, in the order they are run and tabulated."""

TAIL_S = 1.5
"""Straight driving tracked after the manoeuvre's end [s], to see the ego settle."""


@dataclasses.dataclass(frozen=True, eq=False)
class PlanTracking:
    """One speed mode of a scenario: its plan, the sampled reference and the closed loop."""

    scenario: Scenario
    """The scenario with ``planner.velocity_mode`` set to this mode."""
    plan: Plan
    reference: Trajectory
    result: TrackingResult

    @property
    def velocity_mode(self) -> str:
        return self.plan.velocity_mode

    @property
    def final_lateral_offset_m(self) -> float:
        """Last state's Y minus the target lane's centre Y = W [m] (positive: to its left)."""
        return float(self.result.timeseries["ego_y"].iloc[-1]) - self.scenario.road.lane_width

    @property
    def final_heading_rad(self) -> float:
        """Last state's yaw angle [rad] (0: straight along the road)."""
        return float(self.result.timeseries["ego_heading"].iloc[-1])

    def kpi_row(self) -> dict[str, float | int | str]:
        """The tracking KPIs with the scenario, mode, planned times and final pose."""
        return {
            "scenario": self.scenario.name,
            "velocity_mode": self.velocity_mode,
            **dataclasses.asdict(self.result.kpis),
            "planned_lane_change_time_s": self.plan.lane_change_time_s,
            "planned_manoeuvre_time_s": self.plan.manoeuvre_time_s,
            "planned_max_abs_ay_mps2": self.plan.max_lateral_accel_mps2,
            "final_lateral_offset_m": self.final_lateral_offset_m,
            "final_heading_rad": self.final_heading_rad,
        }


def with_velocity_mode(scenario: Scenario, mode: str) -> Scenario:
    """The scenario with ``planner.velocity_mode = mode`` (validated)."""
    planner = dataclasses.replace(scenario.planner, velocity_mode=mode)
    return dataclasses.replace(scenario, planner=planner)


def build_controller(scenario: Scenario) -> MpcController:
    """An MPC for the scenario's ``[controller]`` and ``[vehicle]`` (build once, reuse)."""
    return MpcController(scenario.controller, controller_vehicle(
        scenario.vehicle, scenario.plant, scenario.controller))


def track_plan(
    scenario: Scenario, mode: str, mpc: MpcController | None = None, tail_s: float = TAIL_S
) -> PlanTracking:
    """Plan ``scenario`` with speed mode ``mode`` and track it with the MPC (built on the
    nominal ``[vehicle]``) on the plant ``[plant]`` makes of it.

    The plan is sampled every ``controller.sample_time`` up to its end plus ``tail_s``
    straight on; the loop starts on the reference and runs to the last sample. ``mpc`` is
    reused (and reset) when given; it must match the scenario's controller and vehicle.
    Raises :class:`~sumo_lc.errors.InfeasiblePlanError` if the plan is infeasible.
    """
    moded = with_velocity_mode(scenario, mode)
    plan = sumo_lc.plan(moded)
    reference = plan.sample(moded.controller.sample_time, tail_s=tail_s)
    result = track(reference, controller_vehicle(moded.vehicle, moded.plant, moded.controller),
                   moded.controller, mpc=mpc, plant=plant_params(moded.vehicle, moded.plant),
                   abs_brakes=moded.plant.abs_brakes)
    return PlanTracking(scenario=moded, plan=plan, reference=reference, result=result)


def track_scenario(
    scenario: Scenario,
    modes: tuple[str, ...] = VELOCITY_MODES,
    mpc: MpcController | None = None,
    tail_s: float = TAIL_S,
) -> dict[str, PlanTracking]:
    """:func:`track_plan` for each of ``modes`` with one controller (built here if None)."""
    if mpc is None:
        mpc = build_controller(scenario)
    return {mode: track_plan(scenario, mode, mpc, tail_s) for mode in modes}


def timeseries_table(runs: dict[str, PlanTracking]) -> pd.DataFrame:
    """Every mode's time series stacked, a ``velocity_mode`` column first."""
    frames = [run.result.timeseries.assign(velocity_mode=mode) for mode, run in runs.items()]
    table = pd.concat(frames, ignore_index=True)
    return table[["velocity_mode", *(c for c in table.columns if c != "velocity_mode")]]


def kpi_table(runs: dict[str, PlanTracking]) -> pd.DataFrame:
    """One row per mode: :meth:`PlanTracking.kpi_row`."""
    return pd.DataFrame([run.kpi_row() for run in runs.values()])


def summary_lines(runs: dict[str, PlanTracking]) -> list[str]:
    """A short fixed-width table of the main KPIs per mode (cm, m/s, m/s^2, ms)."""
    header = (f"{'mode':<9} {'T_lc':>6} {'lat RMS':>8} {'lat max':>8} {'v RMS':>7} "
              f"{'|ay| max':>8} {'|ax| max':>8} {'solve med':>9} {'solve p99':>9} "
              f"{'end dy':>7} {'end yaw':>7}")
    units = (f"{'':<9} {'[s]':>6} {'[cm]':>8} {'[cm]':>8} {'[m/s]':>7} {'[m/s2]':>8} "
             f"{'[m/s2]':>8} {'[ms]':>9} {'[ms]':>9} {'[cm]':>7} {'[deg]':>7}")
    lines = [header, units]
    for mode, run in runs.items():
        k = run.result.kpis
        lines.append(
            f"{mode:<9} {run.plan.lane_change_time_s:>6.2f} {100 * k.rms_lateral_error_m:>8.2f} "
            f"{100 * k.max_lateral_error_m:>8.2f} {k.rms_speed_error_mps:>7.3f} "
            f"{k.max_abs_ay_mps2:>8.2f} {k.max_abs_ax_mps2:>8.2f} "
            f"{1e3 * k.mpc_solve_time_median_s:>9.2f} {1e3 * k.mpc_solve_time_p99_s:>9.2f} "
            f"{100 * run.final_lateral_offset_m:>7.2f} "
            f"{math.degrees(run.final_heading_rad):>7.3f}")
    warnings = [
        f"{mode}: {run.result.kpis.bound_violations} steps outside the MPC bounds, "
        f"{run.result.kpis.mpc_fallbacks} fallback commands"
        for mode, run in runs.items()
        if run.result.kpis.bound_violations or run.result.kpis.mpc_fallbacks
    ]
    return lines + [f"warning: {w}" for w in warnings]

