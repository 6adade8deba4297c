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

from sumo_lc.config.scenario import Scenario
from sumo_lc.kpi.run import RunKpis, kinematics_from_positions
from sumo_lc.planning.planner import Plan
from sumo_lc.plots.planning import plot_plan


def _panel(ax: plt.Axes, x, actual, reference, label: str, xlabel: str, ylabel: str,
           title: str, extra: tuple[str, pd.Series, str] | None = None) -> None:
    """One panel: the actual signal, its reference dashed (if any), one more line (if any)."""
    ax.plot(x, actual, color="tab:blue", lw=2, label=label)
    if reference is not None:
        ax.plot(x, reference, color="tab:orange", ls="--", lw=1.5, label="reference")
    if extra is not None and extra[1].notna().any():
        ax.plot(x, extra[1], color=extra[2], lw=1, label=extra[0])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)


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
    ref_ay = ts["ref_ay"] if has_ref and "ref_ay" in ts else None
    _panel(ax_a, road_x, road_y, ref_y, "ego (SUMO)", "X from start [m]", "Y [m]",
           "(a) path")
    _panel(ax_b, t, road_y, ref_y, "ego", "time [s]", "Y [m]",
           "(b) lateral position over time")
    _panel(ax_c, t, kin.ay_mps2, ref_ay, "ego (from positions)", "time [s]",
           "a_y [m/s^2]", "(c) lateral acceleration")
    _panel(ax_d, t, ts["ego_speed"], ts["ref_speed"] if has_ref else None, "ego",
           "time [s]", "speed [m/s]", "(d) speed",
           extra=("leader", ts["leader_speed"], "0.5"))
    _panel(ax_e, t, kin.ax_mps2, None, "ego (from positions)", "time [s]", "a_x [m/s^2]",
           "(e) longitudinal acceleration",
           extra=("MPC command", ts["accel_cmd"], "tab:green"))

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


def write_run_figures(folder: Path | str, scenario: Scenario, kpis: RunKpis,
                      timeseries: pd.DataFrame, plan: object | None) -> list[Path]:
    """``run.png`` (and ``plan.png`` for a Bezier plan) of a run folder."""
    folder = Path(folder)
    title = f"{scenario.name} ({kpis.controller}, seed {kpis.seed}): {kpis.outcome}"
    written = [plot_run(timeseries, folder / "run.png", title=title,
                        lane_width_m=scenario.road.lane_width)]
    if isinstance(plan, Plan):
        written.append(plot_plan(plan, folder / "plan.png",
                                 leader_length_m=scenario.leader.length,
                                 leader_width_m=scenario.leader.width,
                                 title=f"{scenario.name}: plan at the trigger"))
    return written
