"""The figure of one SUMO run (the paper's Fig. 10 layout, plus the traffic and safety margins).

Drawn from the run's ``timeseries`` table alone, so it can be redrawn from ``timeseries.csv``.
Lateral positions are in the road frame (0 = ego-lane centre, W = target-lane centre). Every
time panel spans the whole run and shades the lane-change phase; labels and units come from
:mod:`sumo_lc.kpi.labels`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from sumo_lc.config.scenario import Scenario
from sumo_lc.controllers.interface import Phase
from sumo_lc.kpi.labels import axis_label, label, unit
from sumo_lc.kpi.run import (
    RunKpis,
    change_side,
    path_kinematics,
    r79_lateral_acceleration,
    road_lateral_accel,
)
from sumo_lc.planning.planner import Plan
from sumo_lc.plots.parallel import draw_all
from sumo_lc.plots.planning import plot_plan

TTC_CEILING_S = 10.0
"""Largest TTC drawn [s]: beyond it (and for an infinite TTC) nobody is closing in."""
CLIP_FACTOR = 3.0
"""The a_y panel is zoomed onto the filtered and planned a_y when the raw peaks exceed them by
more than this factor (a jump of SUMO's lane-change model); the raw peak is then written."""
_PHASE_COLOUR = "tab:olive"
TITLE_Y = 1.0
"""Every panel's title sits on its top edge, placed so explicitly: where matplotlib places it
itself it measures the tick labels of the panel and its twin on every draw (a fifth of the
figure's drawing) to find that nothing is above the panel."""
PNG_DPI = 100
"""Resolution of the figure's PNG (1300 px square)."""
PNG_COMPRESSION = {"compress_level": 1}
"""PIL's PNG options: zlib level 1 (a tenth larger than the default level 6, in two thirds of
its time)."""
TARGET_LEADER_COLOUR, TARGET_FOLLOWER_COLOUR = "tab:green", "tab:brown"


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
    ax.set_title(title, y=TITLE_Y)
    ax.legend(fontsize=8)


_SHADED_PHASES = {Phase.LANE_CHANGE: _PHASE_COLOUR, Phase.CANCEL: "tab:purple",
                  Phase.ABORT: "tab:orange", Phase.EMERGENCY_BRAKE: "tab:red"}
"""The phases shaded in the time panels, and their colours."""


def _shade_phase(ax: plt.Axes, t: np.ndarray, phase: pd.Series) -> None:
    """Shade the steps of the lane change and of a cancel, abort or emergency brake."""
    text = phase.astype(str).to_numpy()
    for shaded, colour in _SHADED_PHASES.items():
        inside = text == shaded.value
        if not inside.any():
            continue
        edges = np.flatnonzero(np.diff(np.r_[0, inside.astype(int), 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            ax.axvspan(t[start], t[stop - 1], color=colour, alpha=0.08, lw=0, zorder=0)


def _mark_replans(ax: plt.Axes, t: np.ndarray, notes: pd.Series | None) -> bool:
    """Tick the steps at which a closed-loop controller adopted a re-plan; whether any."""
    if notes is None:
        return False
    replanned = notes.astype(str).str.startswith("re-planned").to_numpy()
    for when in t[replanned & ~np.r_[False, replanned[:-1]]]:
        ax.axvline(when, color="tab:green", lw=0.6, alpha=0.5, zorder=0)
    return bool(replanned.any())


def _ttc(values: pd.Series) -> np.ndarray:
    ttc = values.to_numpy(float)
    return np.where(np.isfinite(ttc) & (ttc <= TTC_CEILING_S), ttc, np.nan)


def _segments_by_id(ids: pd.Series) -> list[tuple[str, np.ndarray]]:
    """(vehicle id, row indices) of each run of consecutive rows with the same non-empty id."""
    text = np.where(ids.isna(), "", ids.astype(str))
    out = []
    start = 0
    for k in range(1, len(text) + 1):
        if k == len(text) or text[k] != text[start]:
            if text[start]:
                out.append((text[start], np.arange(start, k)))
            start = k
    return out


def _apart(stretches: list[np.ndarray]) -> np.ndarray:
    """The row indices of ``stretches`` in order, -1 between two stretches (one line per
    series, broken where one vehicle's stretch ends: one artist instead of one per vehicle)."""
    pieces = [stretches[0]]
    for rows in stretches[1:]:
        pieces += [np.array([-1]), rows]
    return np.concatenate(pieces)


def _take(values: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``values[rows]`` as floats, NaN where ``rows`` is -1 (see :func:`_apart`)."""
    out = values[rows].astype(float)
    out[rows < 0] = np.nan
    return out


def _gap_ttc_panel(ax: plt.Axes, t: np.ndarray, lines: list[tuple[str, pd.Series, pd.Series,
                   str, pd.Series | None]], title: str) -> plt.Axes:
    """Gaps [m] on the left axis, TTCs [s] on a twin right axis; one colour per vehicle role.
    With ids, each vehicle's stretch is its own piece of the role's line (a NaN between two
    vehicles: no line joins them) and its id is written where it first appears. A negative
    gap: the two are side by side."""
    twin = ax.twinx()
    handles = []
    lowest = 0.0
    for name, gap, ttc, colour, ids in lines:
        g, c = gap.to_numpy(float), _ttc(ttc)
        stretches = (_segments_by_id(ids) if ids is not None
                     else [("", np.arange(len(t)))])
        if not stretches:
            continue
        rows_apart = _apart([rows for _, rows in stretches])
        (h_gap,) = ax.plot(_take(t, rows_apart), _take(g, rows_apart), color=colour, lw=2,
                           label=f"gap, {name}")
        (h_ttc,) = twin.plot(_take(t, rows_apart), _take(c, rows_apart), color=colour,
                             lw=1.2, ls="--", label=f"TTC, {name}")
        handles += [h_gap, h_ttc]
        for vid, rows in stretches:
            seen = rows[np.isfinite(g[rows])]
            if vid and seen.size:
                ax.annotate(vid, (t[seen[0]], g[seen[0]]), textcoords="offset points",
                            xytext=(2, 4), fontsize=7, color=colour)
        if np.isfinite(g).any():
            lowest = min(lowest, float(np.nanmin(g)))
    ax.set_ylim(bottom=lowest - 2.0 if lowest < 0 else 0.0)
    twin.set_ylim(0.0, TTC_CEILING_S)
    ax.set_ylabel("gap [m]")
    twin.set_ylabel(axis_label("ttc_leader").replace("TTC to the leader", "TTC"))
    ax.set_title(title, y=TITLE_Y)
    if any(np.isfinite(gap.to_numpy(float)).any() for _, gap, *_ in lines):
        ax.legend(handles=handles, fontsize=7, loc="upper right")
    else:
        ax.text(0.5, 0.5, "no such vehicle within sensor range during the run",
                transform=ax.transAxes, ha="center", va="center", color="0.4")
    return twin


def plot_run(ts: pd.DataFrame, path: Path | str, *, title: str = "",
             lane_width_m: float = 3.5, side: int = 1) -> Path:
    """Write :func:`run_figure` to ``path``; returns it."""
    path = Path(path)
    fig = run_figure(ts, title=title, lane_width_m=lane_width_m, side=side)
    fig.savefig(path, dpi=PNG_DPI, pil_kwargs=PNG_COMPRESSION)
    plt.close(fig)
    return path


def run_figure(ts: pd.DataFrame, *, title: str = "", lane_width_m: float = 3.5,
               side: int = 1) -> plt.Figure:
    """Seven panels: (a) Y over X, (b) Y over time, (c) a_y (raw, R79-filtered, planned),
    (d) speed, (e) a_x, (f) gap and TTC to the leader, (g) gaps and TTCs of the target-lane
    leader and follower (with their ids). ``side``: the road frame's (-1 for a change to
    the right, :func:`~sumo_lc.kpi.run.change_side`), which a_y from the network positions
    of a bent road takes its sign from, as the KPIs do."""
    t = ts["time"].to_numpy(float)
    x0 = float(ts["road_x"].iloc[0])
    road_x = ts["road_x"].to_numpy(float) - x0
    road_y = ts["road_y"].to_numpy(float)
    kin = path_kinematics(t, ts, side)  # as the KPIs: the Cartesian path
    ay_r79 = r79_lateral_acceleration(t, np.nan_to_num(kin.ay_mps2))
    bent = "lane_curvature" in ts and bool(np.any(ts["lane_curvature"].to_numpy(float)))
    has_ref = "ref_y" in ts and ts["ref_y"].notna().any()
    # the reference in the road frame: the actual position minus the cross-track error
    ref_y = road_y - ts["lateral_error"].to_numpy(float) if has_ref else None
    # fixed margins: a constrained layout measures every tick label twice (~40 % of the time)
    fig = plt.figure(figsize=(13, 13))
    grid = fig.add_gridspec(4, 2, height_ratios=(1, 1, 1, 0.9), left=0.055, right=0.95,
                            bottom=0.075, top=0.935, hspace=0.38, wspace=0.22)
    ax_a = fig.add_subplot(grid[0, 0])
    ax_b = fig.add_subplot(grid[0, 1])
    ax_c = fig.add_subplot(grid[1, 0], sharex=ax_b)
    ax_d = fig.add_subplot(grid[1, 1], sharex=ax_b)
    ax_e = fig.add_subplot(grid[2, 0], sharex=ax_b)
    ax_f = fig.add_subplot(grid[2, 1], sharex=ax_b)
    ax_g = fig.add_subplot(grid[3, :], sharex=ax_b)
    time_axes = (ax_b, ax_c, ax_d, ax_e, ax_f, ax_g)
    time_label = axis_label("time")

    for ax in (ax_a, ax_b):
        for y in (-lane_width_m / 2, 1.5 * lane_width_m):
            ax.axhline(y, color="0.3", lw=0.8)
        ax.axhline(lane_width_m / 2, color="0.3", lw=0.8, ls="--")
    ref_ay = ts["ref_ay"] if has_ref and "ref_ay" in ts else None
    x_label = f"{label('road_x')} from the start [{unit('road_x')}]"
    # Y is towards the target lane: to the ego lane's right in the mirrored frame
    y_label = (axis_label("road_y") if side == 1
               else f"{label('road_y')}, to the right [{unit('road_y')}]")
    _panel(ax_a, road_x, road_y, ref_y, "ego (SUMO)", x_label, y_label, "(a) path")
    _panel(ax_b, t, road_y, ref_y, "ego", time_label, y_label,
           "(b) lateral position over time")

    ax_c.plot(t, kin.ay_mps2, color="tab:blue", lw=0.9, alpha=0.6,
              label="ego, from positions (raw)")
    ax_c.plot(t, ay_r79, color="tab:blue", lw=2.2, label="ego, R79 filter (0.5 Hz)")
    if ref_ay is not None:
        ax_c.plot(t, ref_ay, color="tab:orange", ls="--", lw=1.5, label="reference")
    if bent:  # on a bend: the manoeuvre's own part beside the vehicle's a_y
        own = np.nan_to_num(kin.ay_mps2) - np.nan_to_num(road_lateral_accel(
            kin.speed_mps, ts["lane_curvature"].to_numpy(float), road_y))
        ax_c.plot(t, r79_lateral_acceleration(t, own), color="tab:green", lw=1.6,
                  label="ego, the manoeuvre's part (R79)")
        if has_ref and "ref_manoeuvre_ay" in ts:
            ax_c.plot(t, ts["ref_manoeuvre_ay"], color="tab:green", ls="--", lw=1.2,
                      label="reference, the manoeuvre's part")
    raw_peak = float(np.nanmax(np.abs(kin.ay_mps2))) if np.isfinite(kin.ay_mps2).any() else 0.0
    shown = max(float(np.nanmax(np.abs(ay_r79))),
                float(np.nanmax(np.abs(ref_ay))) if ref_ay is not None else 0.0, 0.1)
    if raw_peak > CLIP_FACTOR * shown:
        ax_c.set_ylim(-1.6 * shown, 1.6 * shown)
        ax_c.text(0.01, 0.03, f"raw peaks up to |a_y| = {raw_peak:.1f} m/s^2, clipped",
                  transform=ax_c.transAxes, fontsize=8, color="tab:blue")
    ax_c.set_xlabel(time_label)
    ax_c.set_ylabel(axis_label("ay_from_positions") if side == 1 else
                    f"{label('ay_from_positions')}, + to the right "
                    f"[{unit('ay_from_positions')}]")
    ax_c.set_title("(c) lateral acceleration", y=TITLE_Y)
    ax_c.legend(fontsize=8, loc="upper right")

    _panel(ax_d, t, ts["ego_speed"], ts["ref_speed"] if has_ref else None, "ego",
           time_label, f"speed [{unit('ego_speed')}]", "(d) speed",
           extra=("leader", ts["leader_speed"], "0.5"))
    _panel(ax_e, t, kin.ax_mps2, None, "ego (from positions)", time_label,
           axis_label("ax_from_positions"), "(e) longitudinal acceleration",
           extra=("MPC command", ts["accel_cmd"], "tab:green"))

    _gap_ttc_panel(ax_f, t, [("leader", ts["gap_to_leader"], ts["ttc_leader"], "tab:purple",
                              None)],
                   f"(f) gap and TTC to the leader (in the ego's lane; TTC up to "
                   f"{TTC_CEILING_S:g} s)")
    _gap_ttc_panel(ax_g, t, [
        ("target-lane leader (ahead)", ts["target_leader_gap"], ts["ttc_target_leader"],
         TARGET_LEADER_COLOUR, ts["target_leader_id"]),
        ("target-lane follower (behind)", ts["target_follower_gap"], ts["ttc_target_follower"],
         TARGET_FOLLOWER_COLOUR, ts["target_follower_id"]),
    ], "(g) target-lane vehicles: gaps and TTCs (TTC counted while they overlap the ego "
       "laterally); ids at first sight")
    for ax in (ax_f, ax_g):
        ax.set_xlabel(time_label)
    for ax in time_axes:
        _shade_phase(ax, t, ts["phase"])
    replanned = _mark_replans(ax_b, t, ts.get("note"))
    if t[-1] > t[0]:  # a run of one step has no span to set
        ax_b.set_xlim(float(t[0]), float(t[-1]))
    for ax in (ax_a, *time_axes):
        ax.grid(alpha=0.3)
    phases = set(ts["phase"].astype(str))
    handles: list[Artist] = [
        Patch(color=colour, alpha=0.25, label=f"phase: {shaded.value.replace('_', ' ')}")
        for shaded, colour in _SHADED_PHASES.items() if shaded.value in phases]
    if replanned:
        handles.append(Line2D([], [], color="tab:green", lw=0.8, label="re-plan adopted (b)"))
    if handles:
        fig.legend(handles=handles, loc="lower center", fontsize=8, frameon=False,
                   ncols=len(handles))
    if title:
        fig.suptitle(title)
    return fig


def write_run_figures(folder: Path | str, scenario: Scenario, kpis: RunKpis,
                      timeseries: pd.DataFrame, plan: object | None) -> list[Path]:
    """``run.png`` (and ``plan.png`` for a Bezier plan) of a run folder, drawn at the same
    time (:func:`~sumo_lc.plots.parallel.draw_all`)."""
    folder = Path(folder)
    title = f"{scenario.name} ({kpis.controller}, seed {kpis.seed}): {kpis.outcome}"
    if (kpis.origin_lane, kpis.target_lane) != (0, 1):  # Y is towards the target lane
        side = "left" if kpis.target_lane > kpis.origin_lane else "right"
        title += f", lane {kpis.origin_lane} -> {kpis.target_lane} ({side})"
    figures: list[tuple[Path, Callable[[], object]]] = [(
        folder / "run.png",
        functools.partial(plot_run, timeseries, folder / "run.png", title=title,
                          lane_width_m=scenario.road.lane_width,
                          side=change_side(kpis.origin_lane, kpis.target_lane)))]
    if isinstance(plan, Plan):
        figures.append((folder / "plan.png", functools.partial(
            plot_plan, plan, folder / "plan.png", leader_length_m=scenario.leader.length,
            leader_width_m=scenario.leader.width,
            title=f"{scenario.name}: plan at the trigger")))
    return draw_all(figures)
