"""The paper's cases 1 and 2 on the shipped curve and on the straight road: docs/results table.

Runs ``curve_left_case1``, ``curve_right_case1``, ``curve_left_case2``,
``curve_right_case2`` and the straight ``case1_72kmh``, ``case2_36kmh`` with the Bezier
(variable speed) and the quintic controllers, and ``traffic_dense`` on the straight road and
on the curve (the ego starting 50 m into the left bend) over ``--seeds`` seeds with the Bezier
controller, one process, and writes ``docs/results/curve_cases.md`` and
``docs/results/curve_traffic.md``::

    python benchmarks/curve_cases.py

Per run: the outcome, the MPC's largest lateral tracking error, the smallest clearance of the
ego's footprint to the road's edges (its corners, from SUMO's pose, projected onto the
outermost lanes' smoothed centre lines: negative would be off the road), and the lateral
accelerations in the road frame: the vehicle's (its Cartesian path's, the bend's v^2 kappa
included) and the manoeuvre's own part beside it (the road's part taken off), driven (UN R79
low-pass) and planned (the reference the MPC tracked, as laid along the road).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import options_note, write_table

from sumo_lc.config.scenario import Scenario, load_scenario
from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.cosim.sumo.network import load_road, route_lane_chains

CASES = (("case1_72kmh", "straight"), ("curve_left_case1", "left, R 400 m"),
         ("curve_right_case1", "right, R 600 m"), ("case2_36kmh", "straight"),
         ("curve_left_case2", "left, R 400 m"), ("curve_right_case2", "right, R 600 m"))
CONTROLLERS = ("bezier-variable", "quintic")


def edge_clearance_m(scenario: Scenario, ts: pd.DataFrame) -> float:
    """The smallest distance of a footprint corner inside the road's edges over the run [m]."""
    road = load_road(scenario.network_path)
    chains = [c for c in route_lane_chains(road.net_path, road.route_edges)
              if c.first_edge == 0]
    right, left = chains[0].lane, chains[-1].lane
    ego = scenario.ego
    x, y = ts["sumo_ego_x"].to_numpy(), ts["sumo_ego_y"].to_numpy()
    yaw = ts["ego_heading"].to_numpy()
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    along = np.array([1.0, 1.0, 0.0, 0.0]) * -ego.length + ego.cg_to_front
    across = 0.5 * ego.width * np.array([1.0, -1.0, -1.0, 1.0])
    corners = np.stack((x[:, None] + c * along - s * across,
                        y[:, None] + s * along + c * across), -1)
    half = 0.5 * scenario.road.lane_width
    return float(min((right.local_coordinates(corners)[..., 1] + half).min(),
                     (half - left.local_coordinates(corners)[..., 1]).min()))


CURVE_TRAFFIC = ("road.network=curve.net.xml", "simulation.ego_start=850")
"""traffic_dense moved onto the curve: the ego 50 m into the left bend."""


def traffic_rows(cache: ControllerCache, seeds: int) -> list[list[object]]:
    rows = []
    for road, extra in (("straight", ()), ("curve, left bend", CURVE_TRAFFIC)):
        kpis = [run_scenario(load_scenario("traffic_dense", [*extra, "simulation.fcd=false",
                                                             f"simulation.seed={seed}"]),
                             cache=cache).kpis for seed in range(seeds)]
        errors = np.array([k.max_lateral_error_m for k in kpis])
        ay = np.array([k.max_abs_ay_r79_mps2 for k in kpis])
        own = np.array([k.max_abs_manoeuvre_ay_r79_mps2 for k in kpis])
        rows.append([road, seeds, sum(k.outcome == "completed" for k in kpis),
                     sum(k.collision_partner != "" for k in kpis),
                     f"{100 * np.median(errors):.1f} / {100 * errors.max():.1f}",
                     f"{np.nanmedian(ay):.2f} / {np.nanmax(ay):.2f}",
                     f"{np.nanmedian(own):.2f} / {np.nanmax(own):.2f}"])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8,
                        help="traffic_dense seeds 0..N-1 on each road (default 8)")
    args = parser.parse_args()
    cache = ControllerCache()
    rows = []
    for name, bend in CASES:
        scenario = load_scenario(name, ["simulation.fcd=false"])
        for controller in CONTROLLERS:
            result = run_scenario(scenario, controller=controller, cache=cache)
            k = result.kpis
            rows.append([
                name, bend, controller, k.outcome, f"{k.lane_change_duration_s:.2f}",
                f"{100 * k.max_lateral_error_m:.1f}",
                f"{edge_clearance_m(scenario, result.timeseries):.2f}",
                f"{k.max_abs_ay_r79_mps2:.2f}", f"{k.max_abs_manoeuvre_ay_r79_mps2:.2f}",
                f"{k.max_abs_plan_ay_mps2:.2f}", f"{k.max_abs_plan_manoeuvre_ay_mps2:.2f}",
                f"{k.real_time_factor:.1f}"])
    write_table(
        "curve_cases",
        ["scenario", "bend", "controller", "outcome", "change [s]", "max lateral error [cm]",
         "min edge clearance [m]", "max a_y (R79) [m/s^2]", "manoeuvre's (R79) [m/s^2]",
         "planned max a_y [m/s^2]", "planned manoeuvre's [m/s^2]", "real-time factor"],
        rows,
        notes="a_y is the vehicle's, in the road frame (its path's v^2 kappa: the bend's "
              "part included); the manoeuvre's part is a_y less v^2 kappa_r / (1 - kappa_r d), "
              "what keeping the offset d from the ego lane's centre line takes. Driven: from "
              "SUMO's positions through the R79 low-pass; planned: the reference the MPC "
              "tracked. The edge clearance is the footprint's corners' distance inside the "
              "road's outer edges. Real-time factor: simulated over loop wall time, on a "
              "shared 2-core machine.")
    write_table(
        "curve_traffic",
        ["road", "seeds", "completed", "collisions", "max lateral error [cm], median / max",
         "max a_y (R79) [m/s^2], median / max", "manoeuvre's (R79) [m/s^2], median / max"],
        traffic_rows(cache, args.seeds),
        notes="traffic_dense (1200 veh/h in the target lane at 30 +- 3 m/s, the case-1 ego "
              "and leader), bezier-variable, the same seeds on both roads. "
              + options_note(parser, args))


if __name__ == "__main__":
    main()
