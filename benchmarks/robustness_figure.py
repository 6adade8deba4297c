"""The robustness figure of the README: lateral tracking error against model mismatch.

Reads the ``runs.csv`` of a robustness sweep (``sumo-lc sweep ... --grid
plant.tyre_stiffness_scale=... --grid plant.mass_scale=... --grid plant.friction=... --grid
perception.latency_steps=...`` then ``sumo-lc report``) and draws, per perception latency, the
worst RMS and max lateral error over the sweep's scenarios and seeds against the plant's
tyre-stiffness scale, one line per road friction and plant mass.

Run: ``python benchmarks/robustness_figure.py SWEEP_DIR [SWEEP_DIR ...] --out FILE.png``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

KEYS = ("plant.tyre_stiffness_scale", "plant.mass_scale", "plant.friction",
        "perception.latency_steps")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    runs = pd.concat([pd.read_csv(folder / "runs.csv") for folder in args.sweeps])
    runs = runs[runs["status"] == "ok"]
    worst = runs.groupby(list(KEYS))[["rms_lateral_error_m", "max_lateral_error_m"]].max()
    latencies = sorted(runs["perception.latency_steps"].unique())
    fig, axes = plt.subplots(1, len(latencies), figsize=(4.2 * len(latencies), 3.6),
                             sharey=True, squeeze=False)
    for ax, latency in zip(axes[0], latencies, strict=True):
        part = worst.xs(latency, level="perception.latency_steps").reset_index()
        for (friction, mass), line in part.groupby(["plant.friction", "plant.mass_scale"]):
            style = "-" if mass == 1.0 else "--"
            ax.plot(line["plant.tyre_stiffness_scale"], 100 * line["max_lateral_error_m"],
                    style, marker="o", label=f"mu {friction:g}, mass x{mass:g}")
        ax.set_title(f"latency {latency} periods ({20 * latency} ms)")
        ax.set_xlabel("plant tyre stiffness / model's [-]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("max lateral error [cm] (worst case)")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle("MPC tracking under model mismatch (the MPC's model: nominal, mu 0.9)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
