"""The disturbance observer's tuning: lateral tracking error against its time constant.

Tracks the paper's case 1 and case 2 plans (both speed modes, ``sumo-lc track``'s path: the MPC
on the nominal vehicle driving the plant, no SUMO) with ``controller.offset_free`` off and on
at several ``controller.disturbance_time_constant``, on the nominal plant (the model, Fiala
tyres) and on the worst plant of the robustness sweep (tyres 30 % softer, 20 % heavier, dry
road mu 0.85), and writes ``docs/results/offset_free_tuning.md``.

Run: ``python benchmarks/offset_free_tuning.py [--taus 0.04,0.1,0.2,0.5]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import sumo_lc
from sumo_lc.cli.track import track_on_plant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import write_table

PLANTS = {
    "nominal": (),
    "worst (0.7 tyres, 1.2 mass, mu 0.85)": ("plant.tyre_stiffness_scale=0.7",
                                            "plant.mass_scale=1.2", "plant.friction=0.85"),
}
CASES = ("case1_72kmh", "case2_36kmh")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taus", default="0.04,0.1,0.2,0.5")
    args = parser.parse_args()
    settings = [("off", ("controller.offset_free=false",))]
    settings += [(f"tau {tau} s", (f"controller.disturbance_time_constant={tau}",))
                 for tau in args.taus.split(",")]
    rows = []
    for plant, plant_keys in PLANTS.items():
        for label, keys in settings:
            row: list[object] = [plant, label]
            for case in CASES:
                runs = track_on_plant(sumo_lc.load_scenario(case).with_overrides(
                    (*plant_keys, *keys)))
                for mode in ("variable", "constant"):
                    k = runs[mode].result.kpis
                    row.append(f"{100 * k.rms_lateral_error_m:.2f} / "
                               f"{100 * k.max_lateral_error_m:.2f}")
            rows.append(row)
    header = ["plant", "offset-free", *[f"{case} {mode} [cm]" for case in CASES
                                        for mode in ("variable", "constant")]]
    write_table("offset_free_tuning", header, rows,
                notes="RMS / max lateral error of the CoM from the plan [cm]; the MPC's model "
                      "is the nominal vehicle (linear tyres, mu 0.9) in every row.")


if __name__ == "__main__":
    main()
