"""``sumo-lc run``: one co-simulation in SUMO, its run folder, a KPI summary, then figures."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path

from sumo_lc.cli.figure_worker import FigureWorker
from sumo_lc.cli.folders import prepare_out_folder
from sumo_lc.config.scenario import Scenario, load_scenario, parse_assignment
from sumo_lc.controllers.registry import ControllerRef, resolve
from sumo_lc.cosim.outputs import INCOMPLETE_MARKER
from sumo_lc.cosim.run import run_scenario
from sumo_lc.errors import InfeasiblePlanError, ScenarioError, SolverError, SumoLcError
from sumo_lc.kpi.outcomes import Outcome

RUN_FILES = ("timeseries.csv", "kpis.csv", "scenario.toml", "routes.rou.xml", "fcd.xml",
             "ssm.xml", "collisions.xml", "replay.sumocfg", "vtypes.add.xml", "sumo.log",
             "run.png", "plan.png", "run.mp4", "run.gif")
"""The files a run folder may hold: removed before a run writes into an existing folder."""
RUN_FILE_PATTERNS = ("still-*.png", ".*-partial.*")
"""More files of a run folder, by pattern: the animation's stills and its unfinished files."""


class RunFolderError(SumoLcError):
    """The run folder could not be written (the disk is full...); it stays marked incomplete."""

    exit_code = 1


OUTCOME_EXIT_CODES = {
    Outcome.INFEASIBLE_PLAN: InfeasiblePlanError.exit_code,
    Outcome.SOLVER_FAILURE: SolverError.exit_code,
}
"""Outcomes that mean the controller could not do its job: ``sumo-lc run`` writes the run
folder, says why on stderr and exits with these codes (3, 4); a collision, a timeout or no
gap are results of the experiment and exit 0. (In a sweep every outcome is a row.)"""


def _default_run_dir(scenario: Scenario, controller: ControllerRef) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    name = f"{stamp}-{_folder_word(controller)}-seed{scenario.simulation.seed}"
    return Path("results") / scenario.name / name


def _print_kpi_summary(row: Mapping[str, object]) -> None:
    shown = (
        ("outcome", "outcome", ""), ("outcome_detail", "why", ""),
        ("collision_partner", "collision partner", ""),
        ("lane_change_duration_s", "lane-change duration", "s"),
        ("planned_manoeuvre_time_s", "planned manoeuvre time", "s"),
        ("max_abs_ay_r79_mps2", "max |a_y| (R79, 0.5 Hz low-pass)", "m/s^2"),
        ("max_abs_ax_mps2", "max |a_x|", "m/s^2"),
        ("max_abs_lateral_jerk_r79_mps3", "max |lateral jerk| (R79, 0.5 s)", "m/s^3"),
        ("rms_lateral_error_m", "RMS lateral error", "m"),
        ("max_lateral_error_m", "max lateral error", "m"),
        ("min_ttc_leader_s", "min TTC to leader", "s"), ("ssm_min_ttc_s", "SUMO SSM min TTC", "s"),
        ("min_gap_m", "min gap to leader", "m"),
        ("min_ttc_target_lane_s", "min TTC in target lane", "s"),
        ("max_pose_discrepancy_m", "max |SUMO - plant| position", "m"),
        ("mpc_solve_time_median_s", "MPC solve median", "s"),
        ("mpc_solve_time_p99_s", "MPC solve p99", "s"),
        ("real_time_factor", "real-time factor", "x"),
    )
    for key, label, unit in shown:
        value = row[key]
        if isinstance(value, float):
            text = f"{value:.3g}" if abs(value) < 1e-2 and value != 0 else f"{value:.3f}"
        else:
            text = str(value) or "-"
        print(f"  {label:<34} {text} {unit}".rstrip())


def cmd_run(args: argparse.Namespace) -> int:
    """Co-simulate the scenario in SUMO, write the run folder, print the KPIs, then draw."""
    overrides = list(args.overrides)
    if args.seed is not None:
        if any(parse_assignment(o)[0] == "simulation.seed" for o in overrides):
            raise ScenarioError("--seed and --set simulation.seed both give the seed: give one")
        overrides.append(f"simulation.seed={args.seed}")
    if args.gui and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ScenarioError("--gui needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is "
                            "set: run without --gui (sumo-gui -c RUN_DIR/replay.sumocfg "
                            "replays a run later), or under xvfb-run")
    scenario = load_scenario(args.scenario, overrides)
    controller, scenario = resolve(scenario, args.controller)
    _ = scenario.situation  # the planner's verdict on the situation, before any folder
    if args.animate and not scenario.simulation.fcd:
        raise ScenarioError("--animate needs the run's FCD trace, which simulation.fcd = false "
                            "turns off: drop one of the two")
    controller.build()  # a controller that does not import or build: before any folder
    out = args.out or _default_run_dir(scenario, controller)
    prepare_out_folder(out, keep=False)  # a file, read-only or /proc: one line, before the run
    marker = Path(out) / INCOMPLETE_MARKER
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:  # a folder run into again: nothing of the last run stays
            (Path(out) / name).unlink(missing_ok=True)
        for pattern in RUN_FILE_PATTERNS:
            for path in Path(out).glob(pattern):
                path.unlink(missing_ok=True)
        marker.write_text("sumo-lc run has not finished writing this folder (or failed to)\n",
                          encoding="utf-8")
        with contextlib.ExitStack() as stack:
            # matplotlib is imported by the figure worker while the run runs
            worker = None if args.no_figures else stack.enter_context(FigureWorker())
            result = run_scenario(scenario, controller=controller, out_dir=out, gui=args.gui)
            print(f"{scenario.name} / {controller} / seed {scenario.simulation.seed}")
            _print_kpi_summary(result.kpi_row())
            print(f"run written to {out}/ (timeseries.csv, kpis.csv, scenario.toml, "
                  "replay.sumocfg)", flush=True)
            if worker is not None:
                figures = worker.draw(Path(out), scenario, result.kpis, result.timeseries,
                                      result.plan)
                print(f"figures: {', '.join(f.name for f in figures)}")
        marker.unlink()
    except OSError as err:  # a full disk, a folder removed under us
        raise RunFolderError(
            f"{out}: cannot write the run folder ({err.strerror or err}"
            f"{': ' + str(err.filename) if err.filename else ''}); it is incomplete "
            f"({INCOMPLETE_MARKER} marks it)") from None
    if args.animate:  # matplotlib and ffmpeg only when asked for, after the numbers
        from sumo_lc.plots.animation import animate_run

        print(f"animation: {', '.join(f.name for f in animate_run(out))}", flush=True)
    code = OUTCOME_EXIT_CODES.get(Outcome(result.kpis.outcome), 0)
    if code:
        print(f"sumo-lc: {result.kpis.outcome}: {result.kpis.outcome_detail}", file=sys.stderr)
    return code


def _folder_word(controller: ControllerRef) -> str:
    """The controller's name as a folder-name part (``mypkg.mod:Cls`` -> ``mypkg.mod-Cls``)."""
    return controller.name.replace(":", "-").replace("/", "-")
