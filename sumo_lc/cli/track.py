"""The ``sumo-lc track`` subcommand: plan, then track with the MPC on the plant (no SUMO).

The parser is :func:`sumo_lc.cli.main.build_parser`'s. The command runs both
speed modes (the paper's Fig. 10c / 11c compare their lateral accelerations), whatever the
scenario's ``planner.velocity_mode``, and writes into one folder:

* ``timeseries.csv``: both modes stacked, a ``velocity_mode`` column first, then
  :data:`sumo_lc.control.tracking.TIMESERIES_COLUMNS` (SI units, ego frame of docs/METHOD.md);
* ``kpis.csv``: one row per mode (:meth:`sumo_lc.control.plan_tracking.PlanTracking.kpi_row`);
* ``scenario.toml``: the resolved scenario (``--scenario DIR/scenario.toml`` repeats the run);
* ``tracking.png``: Fig. 10 / 11 (a)-(e) with the cross-track error.

An infeasible plan raises :class:`~sumo_lc.errors.InfeasiblePlanError` (one line, exit 3).
"""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

from sumo_lc.cli.folders import prepare_out_folder
from sumo_lc.config.scenario import load_scenario, parse_assignment
from sumo_lc.control.plan_tracking import kpi_table, summary_lines, timeseries_table, track_scenario
from sumo_lc.controllers.registry import VELOCITY_MODE_KEY
from sumo_lc.errors import ScenarioError

RESULTS_DIR = Path("results")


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


def cmd_track(args: argparse.Namespace) -> int:
    """Plan and track both speed modes; write the run folder; print a summary."""
    from sumo_lc.plots.tracking import plot_tracking

    scenario = load_scenario(args.scenario, args.overrides)
    if any(parse_assignment(o)[0] == VELOCITY_MODE_KEY for o in args.overrides):
        raise ScenarioError(
            f"--set {VELOCITY_MODE_KEY}: 'sumo-lc track' tracks both speed modes and would "
            "ignore it; drop it (or use 'sumo-lc plan' for one mode)")
    folder = prepare_out_folder(args.out if args.out is not None
                                else default_folder(scenario.name), keep=False)
    runs = track_scenario(scenario)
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
    print(f"results written to {folder}")
    return 0
