"""The figure of one SUMO run (the paper's Fig. 10 layout, plus the leader and safety margins).

Drawn from the run's ``timeseries`` table alone, so it can be redrawn from ``timeseries.csv``.
Lateral positions are in the road frame (0 = ego-lane centre, W = target-lane centre).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from sumo_lc.kpi import kinematics_from_positions


def plot_run(ts: pd.DataFrame, path: Path | str, *, title: str = "",
             lane_width_m: float = 3.5) -> Path:
    """Six panels: (a) Y over X, (b) Y over time, (c) a_y, (d) speed, (e) a_x, (f) gap/TTC."""
    path = Path(path)
    t = ts["time"].to_numpy(float)
    x0 = float(ts["road_x"].iloc[0])
    road_x = ts["road_x"].to_numpy(float) - x0
    road_y = ts["road_y"].to_numpy(float)
    kin = kinematics_from_positions(t, ts["road_x"].to_numpy(float), road_y)
    has_ref = "ref_y" in ts and ts["ref_y"].notna().any()
    # the reference in the road frame: the actual position minus the cross-track error
    ref_y = road_y - ts["lateral_error"].to_numpy(float) if has_ref else None
    fig, axes = plt.subplots(3, 2, figsize=(13, 10))
    (ax_a, ax_b), (ax_c, ax_d), (ax_e, ax_f) = axes

    for ax in (ax_a, ax_b):
        for y in (-lane_width_m / 2, 1.5 * lane_width_m):
            ax.axhline(y, color="0.3", lw=0.8)
        ax.axhline(lane_width_m / 2, color="0.3", lw=0.8, ls="--")
    ax_a.plot(road_x, road_y, color="tab:blue", lw=2, label="ego (SUMO)")
    if has_ref:
        ax_a.plot(road_x, ref_y, color="tab:orange", ls="--", lw=1.5, label="reference")
    ax_a.set_xlabel("X from start [m]")
    ax_a.set_ylabel("Y [m]")
    ax_a.set_title("(a) path")
    ax_a.legend(fontsize=8)

    ax_b.plot(t, road_y, color="tab:blue", lw=2, label="ego")
    if has_ref:
        ax_b.plot(t, ref_y, color="tab:orange", ls="--", lw=1.5, label="reference")
    ax_b.set_xlabel("time [s]")
    ax_b.set_ylabel("Y [m]")
    ax_b.set_title("(b) lateral position over time")
    ax_b.legend(fontsize=8)

    ax_c.plot(t, kin.ay_mps2, color="tab:blue", label="ego (from positions)")
    if "ref_ay" in ts and has_ref:
        ax_c.plot(t, ts["ref_ay"], color="tab:orange", ls="--", label="reference")
    ax_c.set_xlabel("time [s]")
    ax_c.set_ylabel("a_y [m/s^2]")
    ax_c.set_title("(c) lateral acceleration")
    ax_c.legend(fontsize=8)

    ax_d.plot(t, ts["ego_speed"], color="tab:blue", label="ego")
    if has_ref:
        ax_d.plot(t, ts["ref_speed"], color="tab:orange", ls="--", label="reference")
    if ts["leader_speed"].notna().any():
        ax_d.plot(t, ts["leader_speed"], color="0.5", label="leader")
    ax_d.set_xlabel("time [s]")
    ax_d.set_ylabel("speed [m/s]")
    ax_d.set_title("(d) speed")
    ax_d.legend(fontsize=8)

    ax_e.plot(t, kin.ax_mps2, color="tab:blue", label="ego (from positions)")
    if "accel_cmd" in ts and ts["accel_cmd"].notna().any():
        ax_e.plot(t, ts["accel_cmd"], color="tab:green", lw=0.8, label="MPC command")
    ax_e.set_xlabel("time [s]")
    ax_e.set_ylabel("a_x [m/s^2]")
    ax_e.set_title("(e) longitudinal acceleration")
    ax_e.legend(fontsize=8)

    ax_f.plot(t, ts["gap_to_leader"], color="tab:purple", label="gap to leader [m]")
    ttc = ts["ttc_leader"].to_numpy(float)
    ax_f.plot(t, np.where(np.isfinite(ttc), ttc, np.nan), color="tab:red",
              label="TTC to leader [s]")
    ax_f.set_ylim(0, max(5.0, float(np.nanmax(ts["gap_to_leader"])) * 1.1))
    ax_f.set_xlabel("time [s]")
    ax_f.set_title("(f) gap and TTC to the leader")
    ax_f.legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
