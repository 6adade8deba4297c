"""Changes to the left and to the right on the three-lane motorway: docs/results/three_lanes.md.

Reads a finished sweep of ``motorway3_left`` and ``motorway3_right`` (the closed loop, and
SUMO's own SL2015 and LC2013 egos on the same seeds; the closed loop runs in both traffic
worlds so that each SUMO model pairs with it) and writes one row per scenario and
controller: the change chosen, outcomes, and the KPIs of the completed runs::

    sumo-lc sweep --scenario motorway3_left --scenario motorway3_right --seeds 0-19 \\
        --controller bezier-variable --controller sumo-sl2015 --controller sumo-lc2013 \\
        --jobs 2 --progress off --out results/sweeps/i19b_motorway3
    python benchmarks/three_lanes.py results/sweeps/i19b_motorway3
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

HEADER = ("scenario", "controller", "change (rule)", "runs", "completed", "collisions",
          "other outcomes", "duration median [s]", "max lateral error p95 [m]",
          "max abs a_y median [m/s^2]", "min TTC target lane median [s]",
          "max decel of others p95 [m/s^2]")


def rows(frame: pd.DataFrame) -> list[list[object]]:
    out: list[list[object]] = []
    for (scenario, controller), group in frame.groupby(["scenario", "controller"], sort=True):
        done = group[group["outcome"] == "completed"]
        changes = ", ".join(sorted({f"{int(o)} -> {int(t)} ({c})" for o, t, c in zip(
            group["origin_lane"], group["target_lane"], group["lane_choice"], strict=True)}))
        other_text = outcome_counts(group["outcome"], ("completed", "collision"))
        out.append([
            scenario, controller, changes, len(group), len(done),
            int((group["outcome"] == "collision").sum()), other_text,
            number(float(done["lane_change_duration_s"].median())),
            number(float(done["max_lateral_error_m"].quantile(0.95)), 3),
            number(float(done["max_abs_ay_mps2"].median())),
            number(float(done["min_ttc_target_lane_s"].replace(math.inf, math.nan).median()), 1),
            number(float(done["max_decel_others_mps2"].quantile(0.95))),
        ])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the finished sweep folder")
    args = parser.parse_args(argv)
    frame = rows_frame(SweepStore(args.sweep).rows())
    frame = frame[frame["status"] == "ok"]
    notes = ("Lateral quantities are signed towards the target lane (the road frame is "
             "mirrored for a change to the right). The controller names NAME@WORLD run in "
             "WORLD (sumo-lc2013's world is LC2013 without the sublane model); the rule's "
             "choice is made at the takeover for every controller, SUMO's own egos then "
             "decide for themselves. TTC medians over completed runs with a target-lane "
             "vehicle in conflict ('-': none).")
    write_table("three_lanes", HEADER, rows(frame), notes=notes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
