"""The ``sumo-lc`` command line.

Every subcommand is a small function over the library; errors the user can fix
(:class:`~sumo_lc.errors.SumoLcError`) print one line and exit non-zero, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from sumo_lc.cli import sweep as cli_sweep
from sumo_lc.cli import track as cli_track
from sumo_lc.config.scenario import Scenario, available_scenarios, load_scenario
from sumo_lc.errors import SumoLcError

Handler = Callable[[argparse.Namespace], int]


def _controllers() -> tuple[str, ...]:
    from sumo_lc.cosim.run import CONTROLLERS

    return CONTROLLERS


def _add_scenario_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, metavar="NAME|PATH",
                        help="scenario name (see 'sumo-lc list') or path to a TOML file")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="override a scenario key, e.g. --set leader.gap=35 (repeatable)")


def _scenario(args: argparse.Namespace) -> Scenario:
    return load_scenario(args.scenario, args.overrides)


def cmd_list(args: argparse.Namespace) -> int:
    """One line per available scenario."""
    import tomllib

    known = available_scenarios()
    width = max((len(n) for n in known), default=0)
    for name, path in known.items():
        try:
            description = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
        except (OSError, tomllib.TOMLDecodeError) as err:
            description = f"(unreadable: {err})"
        print(f"{name:<{width}}  {description}")
    return 0


def cmd_keys(args: argparse.Namespace) -> int:
    """Every scenario key with its default, unit and range (scenarios/README.md)."""
    from sumo_lc.config.scenario import scenarios_readme

    print(scenarios_readme(), end="")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan the scenario's manoeuvre; print JSON or a summary; optionally plot Fig. 1-3."""
    import sumo_lc

    scenario = _scenario(args)
    plan = sumo_lc.plan(scenario)
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2))
    else:
        d = plan.to_dict()
        print(f"scenario {scenario.name}: v0 = {scenario.ego.speed:g} m/s, "
              f"leader {scenario.leader.speed:g} m/s at D = {scenario.leader.gap:g} m, "
              f"{plan.velocity_mode} speed")
        for label, key in (("P1 (collision avoidance)", "collision_avoidance"),
                           ("P2 (lane change)", "lane_change")):
            pts = "  ".join(f"({x:.2f}, {y:.2f}, {z:.2f})" for x, y, z in d[key]["control_points"])
            print(f"  {label:<25} {pts}   [x m, y m, speed m/s]")
        print(f"  kd = {plan.danger_coefficient:.3f}, reserved distance d = "
              f"{plan.circle.reserved_distance_m:.2f} m, x23 = {d['x23']:.2f} m")
        print(f"  lane-change time T = {d['lane_change_time']:.2f} s (P2), manoeuvre "
              f"{d['manoeuvre_time']:.2f} s, final speed {d['final_speed']:.2f} m/s")
        print(f"  max |a_y| = {d['max_lateral_accel']:.2f} m/s^2, max |a_x| = "
              f"{d['max_longitudinal_accel']:.2f} m/s^2, max curvature = "
              f"{d['max_curvature']:.4f} 1/m")
    if args.plot:
        from sumo_lc.plots.planning import plot_plan

        out = plot_plan(plan, args.plot, leader_length_m=scenario.leader.length,
                        leader_width_m=scenario.leader.width,
                        title=f"{scenario.name}: {scenario.description}")
        print(f"plot written to {out}", file=sys.stderr if args.json else sys.stdout)
    return 0


def cmd_plot_family(args: argparse.Namespace) -> int:
    """Fig. 5, 8 and 9: families of plans around the scenario."""
    from sumo_lc.plots.planning import plot_family

    scenario = _scenario(args)
    out = plot_family(scenario.situation, scenario.planner, args.out)
    print(f"plot written to {out}")
    return 0


def _default_run_dir(scenario: Scenario, controller: str) -> Path:
    from datetime import datetime

    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / scenario.name / f"{stamp}-{controller}-seed{scenario.simulation.seed}"


def _print_kpi_summary(row: dict[str, object]) -> None:
    shown = (
        ("outcome", "outcome", ""), ("collision_partner", "collision partner", ""),
        ("lane_change_duration_s", "lane-change duration", "s"),
        ("planned_lane_change_duration_s", "planned manoeuvre time", "s"),
        ("max_abs_ay_mps2", "max |a_y|", "m/s^2"), ("max_abs_ax_mps2", "max |a_x|", "m/s^2"),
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
    """Co-simulate the scenario in SUMO and write the run folder."""
    from sumo_lc.cosim.run import run_scenario

    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"simulation.seed={args.seed}")
    scenario = load_scenario(args.scenario, overrides)
    out = args.out or _default_run_dir(scenario, args.controller)
    result = run_scenario(scenario, controller=args.controller, out_dir=out, gui=args.gui)
    print(f"{scenario.name} / {args.controller} / seed {scenario.simulation.seed}")
    _print_kpi_summary(result.kpi_row())
    print(f"run written to {out}/ (timeseries.csv, kpis.csv, run.png, replay.sumocfg)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sumo-lc",
        description="Lane-change collision avoidance (cubic 3-D Bezier, Chen et al. 2019): "
                    "plan, track with MPC, co-simulate in SUMO.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("list", help="list the available scenarios")
    p.set_defaults(handler=cmd_list)

    p = sub.add_parser("keys", help="document every scenario key (default, unit, range)")
    p.set_defaults(handler=cmd_keys)

    p = sub.add_parser("plan", help="plan a scenario's manoeuvre (no simulation)")
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="draw Fig. 1-3 (3-D curve, XY path, speed over X)")
    p.set_defaults(handler=cmd_plan)

    p = sub.add_parser("run", help="co-simulate a scenario in SUMO (the main job)")
    _add_scenario_args(p)
    p.add_argument("--seed", type=int, help="SUMO and traffic seed (simulation.seed)")
    p.add_argument("--controller", default="bezier-variable", choices=_controllers(),
                   help="who drives the ego (default: bezier-variable)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="run folder (default: results/<scenario>/<timestamp>-...)")
    p.add_argument("--gui", action="store_true",
                   help="run in sumo-gui (needs a display), with the plan drawn")
    p.set_defaults(handler=cmd_run)

    p = sub.add_parser("plot-family", help="draw Fig. 5, 8, 9 (families of plans)")
    _add_scenario_args(p)
    p.add_argument("--out", type=Path, default=Path("plan_family.png"), metavar="FILE.png")
    p.set_defaults(handler=cmd_plot_family)

    cli_track.add_commands(sub)
    cli_sweep.add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sumo-lc``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except SumoLcError as err:
        print(f"sumo-lc: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("sumo-lc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
