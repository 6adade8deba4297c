"""End-to-end speed of the co-simulation: real-time factor and where the time goes.

Runs paper case 1 without traffic and with dense target-lane traffic, each with the ego driven
by planner + MPC (``bezier-variable``, ``quintic``; in traffic also the Bezier closed loop)
and, as the floor measured in the same run, by SUMO's own models (``sumo-sl2015``: the same
world, sublane model on; ``sumo-lc2013``: no sublane model, a cheaper SUMO step). Every run
simulates a fixed stretch (the lane change, then straight driving: ``record_after`` is raised
so the run does not stop at completion). The MPC's QP data are compiled first
(``SUMO_LC_MPC_COMPILE=now``), as every run after the first does. Each row is run once
untimed (warm caches), then the rows of a scenario take turns, repeat by repeat, so that
load elsewhere on the machine hits them alike.

    python benchmarks/bench_cosim.py [--repeats 3] [--duration 20]

Writes a markdown table to ``docs/results/cosim.md`` (:func:`doc_table.write_table`): the
loop's real-time factor (simulated s per wall s; median over the repeats), its per-step cost
split into SUMO's step, perception, decision (incl. planning), MPC, plant and logging, and the
start-up (SUMO start, routes, KPIs, outside the loop).
"""

from __future__ import annotations

import argparse
import os
import statistics

from doc_table import options_note, write_table

import sumo_lc
from sumo_lc.cosim.run import ControllerCache, run_scenario

CASES = (("case1_72kmh", "no traffic"), ("traffic_dense", "dense target lane, 1200 veh/h"))
CONTROLLERS = ("bezier-variable", "quintic", "sumo-sl2015", "sumo-lc2013")
FLOOR = "sumo-sl2015"
CLOSED_LOOP = ("bezier-variable", "planner.replan_period=0.2")
"""One more row in traffic: the Bezier controller's closed loop (re-planning, the monitor,
the gap choice), against the same floor."""
PARTS = ("sumo", "perception", "decision", "mpc", "plant", "logging")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per run")
    args = parser.parse_args()
    os.environ.setdefault("SUMO_LC_MPC_COMPILE", "now")
    cache = ControllerCache()
    overrides = [f"simulation.duration={args.duration}",
                 f"simulation.record_after={min(args.duration, 120.0)}"]
    header = ("scenario", "ego driven by", "real-time factor (median)", "min", "vs floor",
              "ms/step", "beyond SUMO's step", *PARTS, "start-up [s]")
    table = []
    for name, label in CASES:
        scenario = sumo_lc.load_scenario(name, overrides)
        runs = [(c, c, scenario) for c in CONTROLLERS]
        if name == "traffic_dense":
            controller, key = CLOSED_LOOP
            runs.append((f"{controller}, closed loop ({key})", controller,
                         scenario.with_overrides([key])))
        rows: dict[str, list] = {row: [] for row, _, _ in runs}
        for _, controller, world in runs:
            run_scenario(world, controller=controller, cache=cache)  # warm caches
        for _ in range(args.repeats):  # the rows take turns: load elsewhere hits them alike
            for row, controller, world in runs:
                rows[row].append(run_scenario(world, controller=controller, cache=cache))
        floor = statistics.median(r.kpis.real_time_factor for r in rows[FLOOR])
        for controller, results in rows.items():
            rtf = [r.kpis.real_time_factor for r in results]
            best = min(results, key=lambda r: -r.kpis.real_time_factor)
            parts = best.timings.per_step_ms()
            per_step = 1e3 * best.kpis.loop_wall_time_s / max(best.timings.steps, 1)
            startup = statistics.median(r.kpis.wall_time_s - r.kpis.loop_wall_time_s
                                        for r in results)
            table.append([f"{name} ({label})", controller, f"{statistics.median(rtf):.1f}x",
                          f"{min(rtf):.1f}x", f"{statistics.median(rtf) / floor:.2f}",
                          f"{per_step:.3f}", f"{per_step - parts['sumo']:.3f}",
                          *(f"{parts[p]:.3f}" for p in PARTS), f"{startup:.2f}"])
            print(f"{name} {controller}: done", flush=True)
    write_table("cosim", header, table,
                notes=f"{args.duration:g} simulated s per run, median of {args.repeats} "
                f"repeats; per-part columns in ms per step of the fastest repeat. "
                f"{options_note(parser, args)}")


if __name__ == "__main__":
    main()
