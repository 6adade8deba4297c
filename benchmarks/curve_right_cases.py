"""Changes to the right on the shipped curve and on the straight road: docs/results table.

The paper's cases 1 and 2 with the ego in lane 1 changing into lane 0
(``road.ego_lane=1 road.target_lane=0``): ``curve_left_case1`` and ``curve_left_case2`` (in
the left bend of radius 400 m: to the outer lane), ``curve_right_case1`` and
``curve_right_case2`` (in the right bend of radius 600 m: to the inner lane) and the straight
``case1_72kmh``, ``case2_36kmh``, with the Bezier (variable speed) and the quintic
controllers; and the two case-1 curve runs with the target chosen by the lane-choice rule
(``road.ego_lane=1`` alone: the ego held up in lane 1, the right lane free, ``keep_right``).
One process; writes ``docs/results/curve_right_cases.md``::

    python benchmarks/curve_right_cases.py

Per run, as ``benchmarks/curve_cases.py`` (the changes to the left): the outcome, the MPC's
largest lateral tracking error, the smallest clearance of the footprint to the road's edges,
and the lateral accelerations in the road frame, which for a change to the right is mirrored
(y and a_y positive to the right, towards the target lane): the vehicle's and the manoeuvre's
own part, driven (UN R79 low-pass) and planned, and the signed a_y while keeping the target
lane over the record's last second (the bend's v^2 kappa in the road frame: negative where the
road turns away from the target side).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from curve_cases import CONTROLLERS, edge_clearance_m
from doc_table import write_table

from sumo_lc.config.scenario import load_scenario
from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.kpi.run import change_side, path_kinematics

RIGHT = ("road.ego_lane=1", "road.target_lane=0")
"""The change to the right: from lane 1 (the leader's lane too) into lane 0."""
CASES = (("case1_72kmh", "straight"), ("curve_left_case1", "left, R 400 m (to the outer lane)"),
         ("curve_right_case1", "right, R 600 m (to the inner lane)"),
         ("case2_36kmh", "straight"), ("curve_left_case2", "left, R 400 m (to the outer lane)"),
         ("curve_right_case2", "right, R 600 m (to the inner lane)"))
CHOSEN = ("curve_left_case1", "curve_right_case1")
"""Case-1 curve runs with the target lane left to the lane-choice rule."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    cache = ControllerCache()
    runs = [(name, bend, controller, RIGHT) for name, bend in CASES
            for controller in CONTROLLERS]
    runs += [(name, dict(CASES)[name], "bezier-variable", ("road.ego_lane=1",))
             for name in CHOSEN]
    rows = []
    for name, bend, controller, overrides in runs:
        scenario = load_scenario(name, [*overrides, "simulation.fcd=false"])
        result = run_scenario(scenario, controller=controller, cache=cache)
        k, ts = result.kpis, result.timeseries
        t = ts["time"].to_numpy(float)
        ay = path_kinematics(t, ts, change_side(k.origin_lane, k.target_lane)).ay_mps2
        keeping = float(np.mean(ay[t >= t[-1] - 1.0]))
        rows.append([
            name, bend, controller, f"{k.origin_lane} -> {k.target_lane} ({k.lane_choice})",
            k.outcome, f"{k.lane_change_duration_s:.2f}", f"{100 * k.max_lateral_error_m:.1f}",
            f"{edge_clearance_m(scenario, result.timeseries):.2f}",
            f"{k.max_abs_ay_r79_mps2:.2f}", f"{k.max_abs_manoeuvre_ay_r79_mps2:.2f}",
            f"{k.max_abs_plan_ay_mps2:.2f}", f"{k.max_abs_plan_manoeuvre_ay_mps2:.2f}",
            f"{keeping:+.2f}"])
    write_table(
        "curve_right_cases",
        ["scenario", "bend", "controller", "lanes (choice)", "outcome", "change [s]",
         "max lateral error [cm]", "min edge clearance [m]", "max a_y (R79) [m/s^2]",
         "manoeuvre's (R79) [m/s^2]", "planned max a_y [m/s^2]",
         "planned manoeuvre's [m/s^2]", "a_y keeping the target lane [m/s^2]"],
        rows,
        notes="A change to the right runs in the mirrored road frame (y to the right of the "
              "ego lane's centre line, the target lane at y = +W): a_y is the vehicle's in "
              "that frame (its path's v^2 kappa: the bend's part included, negative where the "
              "road turns away from the target side); the manoeuvre's part is a_y less "
              "v^2 kappa_r / (1 - kappa_r d), kappa_r and d in the same frame. Driven: from "
              "SUMO's positions through the R79 low-pass; planned: the reference the MPC "
              "tracked. The edge clearance is the footprint's corners' distance inside the "
              "road's outer edges. \"fixed\": road.target_lane = 0; \"keep_right\": chosen "
              "by the lane-choice rule. a_y keeping the target lane: the signed mean over "
              "the record's last second, in the road frame.")


if __name__ == "__main__":
    main()
