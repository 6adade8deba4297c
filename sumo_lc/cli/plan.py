"""``sumo-lc plan`` and ``sumo-lc plot-family``: the planner alone, no simulation."""

from __future__ import annotations

import argparse
import json
import sys

from sumo_lc.cli.scenario_args import scenario_of
from sumo_lc.planning.planner import plan_manoeuvre


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan the scenario's manoeuvre; print JSON or a summary; optionally plot Fig. 1-3."""
    scenario = scenario_of(args)
    plan = plan_manoeuvre(scenario.situation, scenario.planner)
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
        from sumo_lc.plots import planning as figures  # matplotlib only when drawing

        out = figures.plot_plan(plan, args.plot, leader_length_m=scenario.leader.length,
                        leader_width_m=scenario.leader.width,
                        title=f"{scenario.name}: {scenario.description}")
        print(f"plot written to {out}", file=sys.stderr if args.json else sys.stdout)
    return 0


def cmd_plot_family(args: argparse.Namespace) -> int:
    """Fig. 5, 8 and 9: families of plans around the scenario."""
    from sumo_lc.plots import planning as figures  # the handler module stays light

    scenario = scenario_of(args)
    out = figures.plot_family(scenario.situation, scenario.planner, args.out)
    print(f"plot written to {out}")
    return 0
