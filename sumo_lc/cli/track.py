"""The ``sumo-lc track`` subcommand: plan, then track with the MPC on the plant (no SUMO).

The parser is :func:`sumo_lc.cli.main.build_parser`'s. The command runs both
speed modes (the paper's Fig. 10c / 11c compare their lateral accelerations), whatever the
scenario's ``planner.velocity_mode``, with the MPC built on the nominal ``[vehicle]`` driving
the plant that ``[plant]`` makes of it (:func:`track_on_plant`), and writes into one folder:

* ``timeseries.csv``: both modes stacked, a ``velocity_mode`` column first, then
  :data:`sumo_lc.control.tracking.TIMESERIES_COLUMNS` (SI units, ego frame of docs/METHOD.md);
* ``kpis.csv``: one row per mode (:meth:`sumo_lc.control.plan_tracking.PlanTracking.kpi_row`),
  the limit violations measured against the scenario's ``[planner]`` limits
  (:func:`with_limit_kpis`);
* ``scenario.toml``: the resolved scenario (``--scenario DIR/scenario.toml`` repeats the run);
* ``tracking.png``: Fig. 10 / 11 (a)-(e) with the cross-track error.

An infeasible plan raises :class:`~sumo_lc.errors.InfeasiblePlanError` (one line, exit 3).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
from pathlib import Path

from sumo_lc.cli.folders import prepare_out_folder
from sumo_lc.cli.plan import road_planner
from sumo_lc.config.scenario import Scenario, load_scenario, parse_assignment
from sumo_lc.control.plan_tracking import (
    PlanTracking,
    kpi_table,
    summary_lines,
    timeseries_table,
    track_scenario,
)
from sumo_lc.controllers.registry import REPLAN_KEY, VELOCITY_MODE_KEY
from sumo_lc.errors import ScenarioError
from sumo_lc.kpi.limits import LimitExcess, MotionLimits
from sumo_lc.kpi.tracking import compute_kpis

RESULTS_DIR = Path("results")
TRACK_IGNORES = ("perception", "monitor", "cut_in")
"""The sections of a scenario that ``sumo-lc track`` (no SUMO, perfect state) cannot use."""


def default_folder(scenario_name: str, now: dt.datetime | None = None) -> Path:
    """``results/<scenario>/track-<YYYYmmdd-HHMMSS>`` (local time, as ``sumo-lc run``'s
    folders beside it), with a ``-N`` suffix if taken."""
    stamp = (now or dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    base = RESULTS_DIR / scenario_name / f"track-{stamp}"
    folder, n = base, 1
    while folder.exists():
        n += 1
        folder = base.with_name(f"{base.name}-{n}")
    return folder


def with_limit_kpis(run: PlanTracking) -> PlanTracking:
    """``run`` with its KPIs measured against its ``[planner]`` limits too (the closed loop
    knows only the MPC's settings, so its own KPIs leave the limit violations NaN)."""
    limits = MotionLimits.of_planner(road_planner(run.scenario))
    kpis = compute_kpis(run.result.timeseries, run.scenario.controller, limits)
    return dataclasses.replace(run, result=dataclasses.replace(run.result, kpis=kpis))


def limit_warnings(runs: dict[str, PlanTracking]) -> list[str]:
    """One line per mode, motion (driven, planned) and limit exceeded."""
    lines = []
    for mode, run in runs.items():
        limits = MotionLimits.of_planner(road_planner(run.scenario))
        for motion, prefix in (("driven", ""), ("planned", "plan_")):
            lines += [f"{mode}: {motion} {v}"
                      for v in LimitExcess.of_kpis(run.result.kpis, prefix).violations(limits)]
    return lines


def track_on_plant(scenario: Scenario) -> dict[str, PlanTracking]:
    """:func:`~sumo_lc.control.plan_tracking.track_scenario`: each speed mode planned, then
    tracked by one MPC built on the nominal ``scenario.vehicle`` driving the plant
    ``plant_params(scenario.vehicle, scenario.plant)`` (an implausible one was refused when
    the scenario loaded)."""
    return track_scenario(scenario)


def cmd_track(args: argparse.Namespace) -> int:
    """Plan and track both speed modes; write the run folder; print a summary."""
    from sumo_lc.plots.tracking import plot_tracking

    scenario = load_scenario(args.scenario, args.overrides)
    if any(parse_assignment(o)[0] == VELOCITY_MODE_KEY for o in args.overrides):
        raise ScenarioError(
            f"--set {VELOCITY_MODE_KEY}: 'sumo-lc track' tracks both speed modes and would "
            "ignore it; drop it (or use 'sumo-lc plan' for one mode)")
    ignored = [*scenario.non_default(TRACK_IGNORES),
               *(k for k in scenario.non_default(("planner",)) if k == REPLAN_KEY),
               *(k for k in scenario.non_default(("road",))
                 if k not in ("road.lane_width", "road.network"))]  # lanes, routes, trigger
    if ignored:
        raise ScenarioError(
            f"{ignored[0]} has no effect on 'sumo-lc track' (the plan tracked on the plant "
            "alone: no SUMO traffic, no sensors, no re-planning): drop it, or use 'sumo-lc "
            "run'")
    folder = prepare_out_folder(args.out if args.out is not None
                                else default_folder(scenario.name), keep=False)
    runs = {mode: with_limit_kpis(run) for mode, run in track_on_plant(scenario).items()}
    folder.mkdir(parents=True, exist_ok=True)
    timeseries_table(runs).to_csv(folder / "timeseries.csv", index=False)
    kpi_table(runs).to_csv(folder / "kpis.csv", index=False)
    (folder / "scenario.toml").write_text(scenario.to_toml(), encoding="utf-8")
    v0, vf = scenario.ego.speed, scenario.leader.speed
    title = (f"{scenario.name}: MPC tracking on the vehicle plant, no traffic; ego "
             f"{v0:.1f} m/s ({3.6 * v0:.0f} km/h), leader {vf:.1f} m/s ({3.6 * vf:.0f} km/h) "
             f"at D = {scenario.leader.gap:g} m")
    plot_tracking({f"{mode} speed": run.result for mode, run in runs.items()},
                  folder / "tracking.png", title=title, lane_width_m=scenario.road.lane_width,
                  joint_times_s={f"{mode} speed": run.plan.collision_avoidance_time_s
                                 for mode, run in runs.items()})
    print(f"scenario {scenario.name}: tracked {len(runs)} plans with the MPC "
          f"(dt = {scenario.controller.sample_time:g} s, Np = "
          f"{scenario.controller.prediction_horizon}, Nc = {scenario.controller.control_horizon})")
    for line in summary_lines(runs):
        print(f"  {line}")
    for line in limit_warnings(runs):
        print(f"  warning: {line}")
    print(f"results written to {folder}")
    return 0
