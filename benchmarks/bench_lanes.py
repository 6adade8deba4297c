"""Benchmark: the lane layer's per-call wall time on the shipped curve (docs/roads.md).

Run: ``python benchmarks/bench_lanes.py`` (about 20 s; ``--runs`` sets the calls timed per
row). Writes ``docs/results/lanes.md`` through :func:`doc_table.write_table`. Each row is the
median and p95 over ``--runs`` calls of one operation on lane 0 of ``networks/curve.net.xml``
read as a lane sequence (2385 m, a table segment every metre), after 5 warm-up calls:

* building the lane sequence (reading the network with sumolib included);
* ``local_coordinates`` of 1, 10 and 100 points within 5 m of the centre line;
* ``position`` of 1 and 100 (s, d);
* ``to_frenet`` of 1 and 10 full states;
* ``lay_along`` of the paper's case-1 plan (its dense profile, 1002 samples).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np
from doc_table import write_table

from sumo_lc.cosim.sumo.network import NETWORKS_DIR, load_lane_sequence, route_lane_ids
from sumo_lc.geometry.frenet import CartesianState, lay_along, to_frenet
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import plan_manoeuvre

CURVE = NETWORKS_DIR / "curve.net.xml"
EDGES = ("approach", "left_bend", "right_bend", "exit")


def _times_ms(call: Callable[[], object], runs: int) -> tuple[float, float]:
    for _ in range(5):
        call()
    out = np.empty(runs)
    for k in range(runs):
        start = time.perf_counter()
        call()
        out[k] = time.perf_counter() - start
    return float(np.median(out) * 1e3), float(np.percentile(out, 95) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200, help="calls timed per row")
    args = parser.parse_args()
    ids = route_lane_ids(CURVE, EDGES, 0)
    lane = load_lane_sequence(CURVE, ids)
    rng = np.random.default_rng(0)

    def points(n: int) -> np.ndarray:
        return lane.position(rng.uniform(100.0, 2200.0, n), rng.uniform(-5.0, 5.0, n))

    def states(n: int) -> CartesianState:
        s = rng.uniform(100.0, 2200.0, n)
        xy = lane.position(s, rng.uniform(-3.0, 3.0, n))
        return CartesianState(xy[:, 0], xy[:, 1], lane.heading_at(s) + 0.02, np.full(n, 25.0),
                              np.zeros(n), np.full(n, 1e-3))

    dense = plan_manoeuvre(Situation(20.0, 8.333, 30.0, 2.1, 1.8, 3.5),
                           PlannerConfig().resolved(36.0)).dense
    plan = CartesianState(dense.x_m, dense.y_m, dense.heading_rad, dense.speed_mps,
                          dense.ax_mps2, dense.curvature_1pm)
    p1, p10, p100 = points(1)[0], points(10), points(100)
    s100, d100 = rng.uniform(0.0, lane.length_m, 100), rng.uniform(-5.0, 5.0, 100)
    st1, st10 = states(1), states(10)
    rows_in = [
        ("build the lane sequence (sumolib read included)",
         lambda: load_lane_sequence(CURVE, ids), max(5, args.runs // 20)),
        ("local_coordinates, 1 point", lambda: lane.local_coordinates(p1), args.runs),
        ("local_coordinates, 10 points", lambda: lane.local_coordinates(p10), args.runs),
        ("local_coordinates, 100 points", lambda: lane.local_coordinates(p100), args.runs),
        ("position, 1 (s, d)", lambda: lane.position(1000.0, 0.5), args.runs),
        ("position, 100 (s, d)", lambda: lane.position(s100, d100), args.runs),
        ("to_frenet, 1 state", lambda: to_frenet(lane, st1), args.runs),
        ("to_frenet, 10 states", lambda: to_frenet(lane, st10), args.runs),
        (f"lay_along, case-1 plan ({len(dense.time_s)} samples)",
         lambda: lay_along(lane, plan, 900.0), max(5, args.runs // 10)),
    ]
    load = os.getloadavg()[0]  # other processes on the machine inflate every row
    rows = []
    for name, call, runs in rows_in:
        median, p95 = _times_ms(call, runs)
        rows.append((name, runs, f"{median:.3f}", f"{p95:.3f}"))
    write_table("lanes", ("operation", "calls", "median [ms]", "p95 [ms]"), rows,
                notes=f"Lane 0 of `networks/curve.net.xml` as one lane sequence "
                      f"({lane.length_m:.0f} m); wall time per call, one process; the "
                      f"machine's 1-minute load average was {load:.1f} when it started "
                      f"({os.cpu_count()} cores).")


if __name__ == "__main__":
    main()
