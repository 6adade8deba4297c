"""The on-ramp's mandatory change, the closed loop beside SUMO's own models:
docs/results/onramp.md.

Reads a finished sweep of ``onramp`` (the ego up the ramp onto the acceleration lane, which
ends; main-road traffic from ``networks/on_ramp.rou.xml``): the closed loop in both traffic
worlds, so that each SUMO model pairs with it, and SUMO's SL2015 and LC2013 egos on the same
seeds. One row per controller: outcomes (``off_lane_end``: a part of the footprint still in
the acceleration lane past its end), how near the end the ego came while in that lane, and
the KPIs of the completed runs::

    sumo-lc sweep --scenario onramp --seeds 0-19 --controller bezier-variable \\
        --controller bezier-variable@lc2013-no-sublane --controller sumo-sl2015 \\
        --controller sumo-lc2013 --jobs 2 --progress off --out results/sweeps/i19c_onramp
    python benchmarks/onramp.py results/sweeps/i19c_onramp

The closed loop's runs may come from a later sweep of their own (its controllers replace
those of the earlier folders)::

    python benchmarks/onramp.py results/sweeps/onramp_200 results/sweeps/i17_onramp_closed
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import number, outcome_counts, write_table

from sumo_lc.sweep.store import SweepStore, rows_frame

HEADER = ("controller", "world", "runs", "completed", "collisions", "off the lane's end",
          "other outcomes", "nearest to the lane's end: min / median [m]",
          "duration median [s]", "max lateral error p95 [m]", "max abs a_y R79 median [m/s^2]",
          "min TTC target lane median [s]", "max decel of others p95 [m/s^2]")


def rows(frame: pd.DataFrame) -> list[list[object]]:
    """One row per controller of the sweep's ``frame`` (its ``ok`` rows)."""
    out: list[list[object]] = []
    for (controller, world), group in frame.groupby(["controller", "world"], sort=True):
        done = group[group["outcome"] == "completed"]
        other_text = outcome_counts(group["outcome"], ("completed", "collision", "off_lane_end"))
        clearance = group["lane_end_clearance_m"].astype(float)
        out.append([
            controller, world, len(group), len(done),
            int((group["outcome"] == "collision").sum()),
            int((group["outcome"] == "off_lane_end").sum()), other_text,
            f"{number(float(clearance.min()), 1)} / {number(float(clearance.median()), 1)}",
            number(float(done["lane_change_duration_s"].median())),
            number(float(done["max_lateral_error_m"].quantile(0.95)), 3),
            number(float(done["max_abs_ay_r79_mps2"].median())),
            number(float(done["min_ttc_target_lane_s"].replace(math.inf, math.nan).median()), 1),
            number(float(done["max_decel_others_mps2"].quantile(0.95))),
        ])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", type=Path, nargs="+",
                        help="finished sweep folders; a controller's runs in a later folder "
                             "replace its runs in the earlier ones")
    args = parser.parse_args(argv)
    frames = [rows_frame(SweepStore(folder).rows()) for folder in args.sweeps]
    for k, later in enumerate(frames[1:], start=1):
        for j in range(k):
            frames[j] = frames[j][~frames[j]["controller"].isin(later["controller"])]
    frame = pd.concat(frames, ignore_index=True)
    frame = frame[(frame["status"] == "ok") & (frame["scenario"] == "onramp")]
    seeds = sorted(frame["seed"].unique())
    notes = (f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}), the same main-road traffic for "
             "every controller of a world on a seed (SUMO's LC2013 ego runs in the LC2013 "
             "world without the sublane model: the closed loop runs there too, as "
             "bezier-variable@lc2013-no-sublane). 'Nearest to the lane's end': "
             "lane_end_clearance_m, the least distance of the footprint's corners still in the "
             "acceleration lane to its end over the run (negative: past it). Duration, "
             "lateral error, a_y (R79: 0.5 Hz low-pass; SUMO's own egos jump across the "
             "junctions, docs/roads.md), TTC and the others' braking over the completed "
             "runs; TTC medians over runs with a target-lane vehicle in conflict ('-': "
             "none).")
    write_table("onramp", HEADER, rows(frame), notes=notes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
