"""The robustness tables of docs/robustness.md: controller variants side by side.

Reads the ``runs.csv`` of sweeps (``sumo-lc sweep`` of the README's robustness grid, or of the
noise sweep) run once per controller variant, and writes ``docs/results/<name>.md``
(:func:`doc_table.write_table`) with one row per scenario group, road friction and latency
and, per variant, the worst RMS / max lateral error on the worst plant (tyres 30 % softer,
mass 20 % more) and on the nominal one, and the outcomes.

Run: ``python benchmarks/robustness_table.py NAME --variant LABEL=SWEEP_DIR[,SWEEP_DIR...]
[--variant ...] [--by KEY ...]`` (the variants in the order given; ``--by`` the grid keys of
the rows, default plant friction and latency).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import write_table

WORST = {"plant.tyre_stiffness_scale": 0.7, "plant.mass_scale": 1.2}
NOMINAL = {"plant.tyre_stiffness_scale": 1.0, "plant.mass_scale": 1.0}
LANE_MARGIN_M = (3.5 - 1.8) / 2.0
"""Lateral error that keeps the 1.8 m wide ego inside the 3.5 m lane its reference is in."""


def _group(scenario: str) -> str:
    return "traffic_dense" if scenario.startswith("traffic") else "paper cases"


def _error(runs: pd.DataFrame, plant: dict[str, float]) -> str:
    """'worst RMS / worst max' [cm] over the runs of ``plant`` (all runs if a key is absent)."""
    part = runs
    for key, value in plant.items():
        if key in part:
            part = part[part[key] == value]
    part = part[part["status"] == "ok"]
    if part.empty:
        return "-"
    return (f"{100 * part['rms_lateral_error_m'].max():.1f} / "
            f"{100 * part['max_lateral_error_m'].max():.1f}")


def _outcomes(runs: pd.DataFrame) -> str:
    ok = runs[runs["status"] == "ok"]
    counts = ok["outcome"].value_counts()
    off = int(counts.get("off_road", 0))
    hit = int(counts.get("collision", 0))
    wide = int((ok["max_lateral_error_m"] > LANE_MARGIN_M).sum())
    return f"{int(counts.get('completed', 0))} / {off} / {hit} / {wide}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name")
    parser.add_argument("--variant", action="append", required=True,
                        help="LABEL=SWEEP_DIR[,SWEEP_DIR...]")
    parser.add_argument("--by", action="append", default=None)
    args = parser.parse_args()
    by = args.by or ["plant.friction", "perception.latency_steps"]
    variants: dict[str, pd.DataFrame] = {}
    for spec in args.variant:
        label, folders = spec.split("=", 1)
        runs = pd.concat([pd.read_csv(Path(f) / "runs.csv") for f in folders.split(",")])
        runs["group"] = runs["scenario"].map(_group)
        variants[label] = runs
    keys = ["group", *by]
    first = next(iter(variants.values()))
    plant_grid = all(key in first for key in WORST)
    header = ["scenarios", *[k.split(".")[-1] for k in by], "runs"]
    for label in variants:
        header += ([f"{label}: worst plant [cm]", f"{label}: nominal plant [cm]"] if plant_grid
                   else [f"{label}: error [cm]"])
        header += [f"{label}: completed / off_road / collision / > lane", f"{label}: QP failures"]
    rows = []
    for values, _ in first.groupby(keys, sort=True):
        row: list[object] = list(values)
        counted = False
        for runs in variants.values():
            mask = pd.Series(True, index=runs.index)
            for key, value in zip(keys, values, strict=True):
                mask &= runs[key] == value
            part = runs[mask]
            if not counted:
                row.append(len(part))
                counted = True
            row += [_error(part, WORST), _error(part, NOMINAL)] if plant_grid else [
                _error(part, {})]
            row += [_outcomes(part), int(part["mpc_qp_failures"].sum())]
        rows.append(row)
    notes = ("Errors: worst over the rows' runs of the RMS / max lateral error of the CoM from "
             "the reference [cm]; worst plant: tyre_stiffness_scale 0.7, mass_scale 1.2; "
             "nominal plant: 1.0, 1.0 (a sweep without those grid keys: one error column, all "
             "its runs). Outcomes "
             "over all the rows' runs; '> lane': runs whose max lateral error exceeds "
             f"{LANE_MARGIN_M:.2f} m, (lane 3.5 m - ego 1.8 m) / 2, i.e. the ego's body left "
             "the lane its reference was in.")
    write_table(args.name, header, rows, notes=notes)


if __name__ == "__main__":
    main()
