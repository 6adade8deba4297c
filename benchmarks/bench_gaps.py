"""Benchmark: wall time of one period's gap choice (``sumo_lc.controllers.gaps.choose``), the
gaps at once (numpy, as shipped) against gap by gap (``gaps.option_for`` per gap, the same
options and choice: ``tests/controllers/test_tactical.py`` checks it).

Run: ``python benchmarks/bench_gaps.py [--calls 2000]``. For 4, 8 and 16 vehicles in the
target lane (30 +- 3 m/s, 60 m apart, around an ego at 8.3 m/s behind its leader, the
``traffic_dense`` situation) times ``--calls`` choices each way, interleaved so that load
elsewhere on the machine hits both alike, and writes ``docs/results/gaps.md``
(:func:`doc_table.write_table`): median and p95 per call [us] and the ratio of the medians.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from doc_table import write_table

from sumo_lc.controllers import gaps
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings

W = 3.5
EGO = EgoBody(100.0, 0.0, 0.0, 8.3, 4.6, 1.8, 2.1)


def lane(count: int) -> Surroundings:
    rng = np.random.default_rng(0)
    cars = []
    for i in range(count):
        front = EGO.x_m + 60.0 * (i - count / 2)
        speed = float(rng.normal(30.0, 3.0))
        ahead = front - 2.3 >= EGO.x_m
        gap = front - 4.6 - EGO.front_x_m if ahead else EGO.rear_x_m - front
        cars.append(Neighbour(f"c{i}", gap, speed, front, False, front - 2.3, W, 0.0, 4.6, 1.8,
                              ahead, decel_mps2=4.5))
    return Surroundings(None, None, None, None, tuple(cars))


def gap_by_gap(surroundings: Surroundings, model: gaps.FitModel) -> str | None:
    options = [gaps.option_for(g, EGO, model) for g in gaps.enumerate_gaps(surroundings, W)]
    valid = [o for o in options if o.rejection is None]
    return min(valid, key=lambda o: o.cost).gap.name if valid else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()
    model = gaps.FitModel()
    rows = []
    for count in (4, 8, 16):
        sur = lane(count)
        fast, slow = [], []
        for _ in range(args.calls):
            t0 = time.perf_counter()
            gaps.choose(sur, EGO, W, None, model)
            t1 = time.perf_counter()
            gap_by_gap(sur, model)
            t2 = time.perf_counter()
            fast.append(t1 - t0)
            slow.append(t2 - t1)
        f, s = np.array(fast) * 1e6, np.array(slow) * 1e6
        rows.append([count, count + 1, f"{np.median(f):.0f}", f"{np.percentile(f, 95):.0f}",
                     f"{np.median(s):.0f}", f"{np.percentile(s, 95):.0f}",
                     f"{np.median(s) / np.median(f):.1f}"])
    write_table(
        "gaps",
        ["vehicles in the target lane", "gaps", "all at once: median [us]", "p95 [us]",
         "gap by gap: median [us]", "p95 [us]", "gap by gap / all at once"],
        rows, notes=f"{args.calls} calls each way, interleaved; one period's choice (the "
                    "controller chooses every control period while it wishes to change).")


if __name__ == "__main__":
    main()
