"""The README's controller comparison on ``traffic_dense``, rerun on the current definitions:
the paired differences on the same seeds within one traffic world.

    python benchmarks/compare_pairs.py --seeds 0-29 --jobs 2

Runs ``sumo-lc sweep`` (``bezier-variable``, ``sumo-sl2015``, ``sumo-lc2013``: the sweep adds
``bezier-variable@lc2013-no-sublane`` to pair with LC2013) into a temporary folder, reports it,
and writes ``docs/results/compare_pairs.md`` (:func:`doc_table.write_table`): per pair and KPI,
the pairs and the mean difference with its 95 % bootstrap interval, and the pairs the report
says are missing and why.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd

from sumo_lc.cli.main import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import write_table  # a script beside this one

CONTROLLERS = ("bezier-variable", "sumo-sl2015", "sumo-lc2013")
KPIS = ("lane_change_duration_s", "max_abs_ay_r79_mps2", "max_abs_lateral_jerk_r79_mps3",
        "min_gap_m", "min_ttc_2d_target_lane_s")


def _fmt(value: float) -> str:
    return f"{value:.3g}"


def run(seeds: str, jobs: int, scenario: str) -> Path:
    with tempfile.TemporaryDirectory(prefix="compare_pairs_") as tmp:
        out = Path(tmp) / "sweep"
        args = ["sweep", "--scenario", scenario, "--seeds", seeds, "--jobs", str(jobs),
                "--out", str(out), "--progress", "off", "--set", "simulation.fcd=false"]
        for c in CONTROLLERS:
            args += ["--controller", c]
        if main(args) != 0 or main(["report", str(out), "--no-plots"]) != 0:
            raise SystemExit("the sweep or its report failed")
        paired = pd.read_csv(out / "paired.csv")
        summary = pd.read_csv(out / "summary.csv")
    rows = []
    for _, r in paired[paired["kpi"].isin(KPIS)].iterrows():
        rows.append([f"{r['controller_a']} − {r['controller_b']}", r["kpi"], int(r["n_pairs"]),
                     f"{_fmt(r['mean_diff'])} [{_fmt(r['diff_low'])}, {_fmt(r['diff_high'])}]"])
    medians = "; ".join(
        f"{r['controller']}: lane change {_fmt(r['lane_change_duration_s_median'])} s, "
        f"R79 a_y {_fmt(r['max_abs_ay_r79_mps2_median'])} m/s^2"
        for _, r in summary.iterrows())
    return write_table(
        "compare_pairs", ["a − b (" + scenario + ")", "KPI", "pairs",
                          "mean difference [95 % bootstrap]"], rows,
        notes=f"Medians per controller: {medians}.")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-19")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--scenario", default="traffic_dense")
    a = parser.parse_args()
    print(run(a.seeds, a.jobs, a.scenario))
