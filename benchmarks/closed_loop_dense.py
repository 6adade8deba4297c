"""The closed loop in dense traffic against SUMO's own lane-change models: docs/results tables.

Reads two finished sweep folders of ``traffic_dense`` (the closed loop's, gap acceptance off
and on, and SUMO's SL2015 and LC2013 on the same seeds) and writes
``docs/results/closed_loop_dense.md`` (outcomes, what the ego did to others, gap choice) and
``docs/results/closed_loop_dense_paired.md`` (paired differences against SL2015, which runs in
the same traffic world, with percentile-bootstrap intervals over the seeds). The closed loop's
seeds may come in several folders (all are read)::

    sumo-lc sweep --scenario traffic_dense --seeds 0-29 --controller bezier-variable \
        --set planner.replan_period=0.2 --grid simulation.gap_acceptance=false,true \
        --jobs 2 --out results/sweeps/i17_dense_closed_0_29
    sumo-lc sweep --scenario traffic_dense --seeds 30-59 --controller bezier-variable \
        --set planner.replan_period=0.2 --grid simulation.gap_acceptance=false,true \
        --jobs 2 --out results/sweeps/i17_dense_closed_30_59
    sumo-lc sweep --scenario traffic_dense --seeds 0-59 --controller sumo-sl2015 \
        --controller sumo-lc2013 --jobs 2 --out results/sweeps/i17_dense_sumo
    python benchmarks/closed_loop_dense.py results/sweeps/i17_dense_closed_0_29 \
        results/sweeps/i17_dense_closed_30_59 results/sweeps/i17_dense_sumo

The issue's 200 seeds: ``--seeds 0-199`` in one closed-loop folder and the SUMO one (800 runs,
about 1.5 h with --jobs 2 on this shared machine).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import number, write_table

from sumo_lc.report.stats import bootstrap_mean_interval
from sumo_lc.sweep.store import SweepStore, rows_frame

BY_S = 20.0
"""The earlier of the two completion times reported [s]."""


def _runs(folder: Path) -> pd.DataFrame:
    frame = rows_frame(SweepStore(folder).rows())
    return frame[frame["status"] == "ok"].copy()


def _label(row: pd.Series) -> str:
    if "simulation.gap_acceptance" in row and isinstance(row["simulation.gap_acceptance"],
                                                         (bool, np.bool_)):
        state = "on" if row["simulation.gap_acceptance"] else "off"
        return f"{row['controller']} (gap acceptance {state})"
    return str(row["controller"])


def summary_rows(runs: pd.DataFrame) -> list[list[object]]:
    rows = []
    for label, group in runs.groupby("label", sort=False):
        done = group["outcome"] == "completed"
        early = done & (group["lane_change_end_s"] <= BY_S)
        decel = group.loc[done, "max_decel_others_mps2"].to_numpy(float)
        wish = group.loc[done, "wish_to_start_s"].to_numpy(float)
        rows.append([
            label, len(group), int(early.sum()), int(done.sum()),
            int((group["outcome"] == "collision").sum()),
            int((group["emergency_brakings_ego"] > 0).sum()),
            number(float(np.percentile(decel, 95)) if decel.size else math.nan),
            number(float(decel.max()) if decel.size else math.nan),
            number(float(np.nanmedian(wish)) if np.isfinite(wish).any() else math.nan, 1),
            number(float(group["gaps_considered"].mean()), 1),
            number(float(group["gap_rechoices"].mean()), 1),
            int(group["monitor_vetoes"].sum()), int(group["monitor_cancels"].sum()),
            int(group["monitor_aborts"].sum()), int(group["monitor_emergency_brakes"].sum()),
            int(group["planning_failures"].sum()),
        ])
    return rows


def paired_rows(runs: pd.DataFrame, reference: str) -> list[list[object]]:
    base = runs[runs["label"] == reference].set_index("seed")
    rows = []
    for label, group in runs.groupby("label", sort=False):
        if label == reference:
            continue
        other = group.set_index("seed")
        seeds = other.index.intersection(base.index)
        done = ((other.loc[seeds, "outcome"] == "completed").astype(float)
                - (base.loc[seeds, "outcome"] == "completed").astype(float))
        interval = bootstrap_mean_interval(done.to_numpy(), seed=0)
        both = seeds[(other.loc[seeds, "outcome"] == "completed").to_numpy()
                     & (base.loc[seeds, "outcome"] == "completed").to_numpy()]
        decel = (other.loc[both, "max_decel_others_mps2"].to_numpy(float)
                 - base.loc[both, "max_decel_others_mps2"].to_numpy(float))
        decel_interval = bootstrap_mean_interval(decel, seed=0)
        rows.append([label, len(seeds),
                     f"{interval.estimate:+.2f} [{interval.low:+.2f}, {interval.high:+.2f}]",
                     len(both),
                     f"{decel_interval.estimate:+.2f} [{decel_interval.low:+.2f}, "
                     f"{decel_interval.high:+.2f}]" if len(both) else "-"])
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="finished sweep folders")
    args = parser.parse_args(argv)
    runs = pd.concat([_runs(f) for f in args.folders], ignore_index=True)
    runs["label"] = runs.apply(_label, axis=1)
    seeds = f"{runs['seed'].min()}-{runs['seed'].max()}"
    write_table(
        "closed_loop_dense",
        ["controller", "runs", f"completed by {BY_S:g} s", "completed by 40 s", "collisions",
         "runs with an ego-caused SUMO emergency braking", "others' max braking p95 [m/s^2]",
         "others' max braking max [m/s^2]", "first wish to start, median [s]",
         "gaps considered, mean", "gaps re-chosen, mean", "vetoes", "cancels", "aborts",
         "emergency brakes", "planning failures"],
        summary_rows(runs),
        notes=f"`traffic_dense`, seeds {seeds}, 40 s runs; the closed loop with "
              "`planner.replan_period=0.2`. Braking of others: `max_decel_others_mps2`, the "
              "strongest deceleration of any other vehicle from the change's start to the end "
              "of the record (at least `simulation.record_after` = 5 s after completion), over "
              "the completed runs. SL2015 runs in the closed loop's traffic world (sublane), "
              "LC2013 in its own.")
    write_table(
        "closed_loop_dense_paired",
        ["controller", "seeds", "completion minus SL2015's (mean, 95 % interval)",
         "seeds both completed", "others' max braking minus SL2015's [m/s^2]"],
        paired_rows(runs, "sumo-sl2015"),
        notes="Paired by seed against `sumo-sl2015` (the same traffic world for the closed "
              "loop; LC2013's world differs, its row is for orientation); percentile "
              "bootstrap of the mean over the seeds, 2000 resamples, seed 0.")


if __name__ == "__main__":
    main()
