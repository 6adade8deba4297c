"""The closed loop against fast closing followers and on noisy sensors in dense traffic: tables.

Reads finished sweep folders and writes ``docs/results/closed_loop_closing_follower.md``
(``closing_follower_seeded`` with target-lane traffic up to 50 m/s: outcomes, collisions, the
others' strongest braking against their vType ``decel`` of 4.5 m/s^2) and
``docs/results/closed_loop_noise_dense.md`` (``traffic_dense`` with speed noise 0.2 m/s and
position noise 0.1 m, latency 0 and 3 periods: outcomes, emergency brakes)::

    sumo-lc sweep --scenario closing_follower_seeded --seeds 0-199 \\
        --controller bezier-variable --set planner.replan_period=0.2 \\
        --set simulation.gap_acceptance=false --set traffic.speed_mean=40 \\
        --set traffic.speed_std=5 --set traffic.speed_max=50 --jobs 2 \\
        --out results/sweeps/i17_closing_fast
    sumo-lc sweep --scenario traffic_dense --seeds 0-199 --controller bezier-variable \\
        --set planner.replan_period=0.2 --set simulation.gap_acceptance=false \\
        --set perception.speed_noise=0.2 --set perception.position_noise=0.1 \\
        --grid perception.latency_steps=0,3 --jobs 2 --out results/sweeps/i17_dense_noise
    python benchmarks/closed_loop_sweeps.py --closing results/sweeps/i17_closing_fast \\
        --noise results/sweeps/i17_dense_noise
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import write_table

from sumo_lc.sweep.store import SweepStore, rows_frame

FOLLOWER_DECEL_MPS2 = 4.5
"""The background traffic's vType ``decel`` [m/s^2]."""
EARLY_START_S = 1.0
"""A change started this soon after the run's start [s] evades the leader from the first
periods (the paper's TTC of 2.6 s), before the target-lane traffic has entered the road 35 m
behind the ego: a car entering behind it mid-change meets a change it can no longer undo."""


def _runs(folder: Path) -> pd.DataFrame:
    frame = rows_frame(SweepStore(folder).rows())
    return frame[frame["status"] == "ok"].copy()


def _fmt(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:.2f}"


def _outcomes(group: pd.DataFrame) -> str:
    counts = group["outcome"].value_counts()
    return ", ".join(f"{name} {count}" for name, count in counts.items())


def _seeds(runs: pd.DataFrame) -> str:
    return f"{runs['seed'].min()}-{runs['seed'].max()}"


def closing_rows(runs: pd.DataFrame) -> list[list[object]]:
    decel = runs["max_decel_others_mps2"].to_numpy(float)
    finite = decel[np.isfinite(decel)]
    above = decel > FOLLOWER_DECEL_MPS2 + 1e-9
    early = runs["lane_change_start_s"].to_numpy(float) < EARLY_START_S
    return [[len(runs), _outcomes(runs), int((runs["outcome"] == "collision").sum()),
             int(above.sum()), int((above & early).sum()),
             int((runs["emergency_brakings_ego"] > 0).sum()),
             _fmt(float(np.percentile(finite, 95)) if finite.size else math.nan),
             _fmt(float(finite.max()) if finite.size else math.nan),
             int(runs["monitor_cancels"].sum()), int(runs["monitor_aborts"].sum()),
             int(runs["monitor_emergency_brakes"].sum())]]


def noise_rows(runs: pd.DataFrame) -> list[list[object]]:
    rows = []
    for latency, group in runs.groupby("perception.latency_steps", sort=True):
        braking = group["max_decel_before_crossing_mps2"].to_numpy(float)
        finite = braking[np.isfinite(braking)]
        rows.append([int(latency), len(group), _outcomes(group),
                     int((group["outcome"] == "collision").sum()),
                     int((group["monitor_emergency_brakes"] > 0).sum()),
                     int((group["outcome"] == "emergency_stop").sum()),
                     _fmt(float(finite.max()) if finite.size else math.nan)])
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--closing", type=Path, help="closing_follower_seeded sweep folder")
    parser.add_argument("--noise", type=Path, help="traffic_dense noise sweep folder")
    args = parser.parse_args(argv)
    if args.closing is not None:
        runs = _runs(args.closing)
        write_table(
            "closed_loop_closing_follower",
            ["runs", "outcomes", "collisions",
             f"runs with another vehicle braking above {FOLLOWER_DECEL_MPS2:g} m/s^2",
             f"of them, changes started within {EARLY_START_S:g} s",
             "runs with an ego-caused SUMO emergency braking",
             "others' max braking p95 [m/s^2]", "others' max braking max [m/s^2]",
             "cancels", "aborts", "emergency brakes"],
            closing_rows(runs),
            notes=f"`closing_follower_seeded`, seeds {_seeds(runs)}, closed loop "
                  "(`planner.replan_period=0.2`), gap acceptance off, target-lane traffic "
                  "40 +- 5 m/s up to 50 m/s. Braking of others: `max_decel_others_mps2` (every "
                  "other vehicle, from the change's start to the end of the record), against "
                  "their vType `decel` 4.5 m/s^2. A change started within "
                  f"{EARLY_START_S:g} s evades the leader from the first periods, before the "
                  "target-lane traffic has entered the road 35 m behind the ego.")
    if args.noise is not None:
        runs = _runs(args.noise)
        write_table(
            "closed_loop_noise_dense",
            ["latency [periods]", "runs", "outcomes", "collisions",
             "runs with a monitor emergency brake", "emergency stops",
             "ego's max braking before the crossing, max [m/s^2]"],
            noise_rows(runs),
            notes=f"`traffic_dense`, seeds {_seeds(runs)}, closed loop, gap acceptance off, "
                  "speed noise 0.2 m/s and position noise 0.1 m (`perception.speed_noise`, "
                  "`perception.position_noise`), 40 s runs.")


if __name__ == "__main__":
    main()
