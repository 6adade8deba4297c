"""Figures of closed-loop tracking: the paper's Fig. 10 / 11 (a)-(e).

One figure per case, from one or two :class:`~sumo_lc.control.tracking.TrackingResult`
(typically the
constant- and variable-speed plans of one case): (a) Y over X, (b) Y over time, reference
dashed and actual solid; (c) lateral acceleration, with each result's peak |a_y| written in
the panel (the comparison of Fig. 10c / 11c); (d) speed, reference and actual (m/s, km/h on
the right); (e) longitudinal acceleration; (f) the cross-track error. One legend at the bottom
explains colours (results) and line styles (actual, reference). Optionally the target lane's
centre and the time of the P1 / P2 joint (where the planned curvature, hence a_y, jumps) are
marked. Drawn with matplotlib's Agg backend into a PNG file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from sumo_lc.control.tracking import TrackingResult

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
_ACTUAL_WIDTHS = (3.0, 1.8, 1.4, 1.2)  # the first result drawn widest, so overlaps show both
_MARKERS = ("o", "s", "^", "D")
"""Path markers, one every :data:`_MARKER_PERIOD_S` of each result: where two paths coincide
in (a), the markers of each stay visible (and show how far each got per second)."""
_MARKER_PERIOD_S = 1.0
_TIME_LABEL = "time since the trigger [s]"
_MPS_TO_KMH = 3.6


def _marker_style(k: int, colour: str) -> dict[str, Any]:
    """The path markers of result ``k``: the first hollow and large, later ones filled and
    smaller, so that markers on top of each other show both."""
    return {"marker": _MARKERS[k % len(_MARKERS)], "ms": 8 - 1.5 * k,
            "mfc": "none" if k == 0 else colour, "mec": colour, "mew": 1.4}


def plot_tracking(
    results: Mapping[str, TrackingResult] | TrackingResult,
    path: str | Path,
    *,
    title: str | None = None,
    lane_width_m: float | None = None,
    joint_times_s: Mapping[str, float] | None = None,
) -> Path:
    """Draw Fig. 10/11 (a)-(e) for ``results`` (label -> result, at most 4) into ``path``
    (:func:`tracking_figure`); returns the PNG's path."""
    fig = tracking_figure(results, title=title, lane_width_m=lane_width_m,
                          joint_times_s=joint_times_s)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def tracking_figure(
    results: Mapping[str, TrackingResult] | TrackingResult,
    *,
    title: str | None = None,
    lane_width_m: float | None = None,
    joint_times_s: Mapping[str, float] | None = None,
) -> plt.Figure:
    """Fig. 10/11 (a)-(e) for ``results`` (label -> result, at most 4).

    ``lane_width_m`` marks the target lane's centre (Y = W) in (a) and (b);
    ``joint_times_s`` (label -> time [s], same labels as ``results``) marks each plan's
    P1 / P2 joint in the time panels. A single result is labelled ``"plan"``.
    """
    if isinstance(results, TrackingResult):
        results = {"plan": results}
    if not 1 <= len(results) <= len(_COLOURS):
        raise ValueError(f"plot_tracking takes 1 to {len(_COLOURS)} results, got {len(results)}")
    joints = dict(joint_times_s or {})
    fig, axes = plt.subplots(3, 2, figsize=(11, 10.5), constrained_layout=True)
    ax_xy, ax_yt, ax_ay, ax_v, ax_ax, ax_err = axes.ravel()
    time_axes = (ax_yt, ax_ay, ax_v, ax_ax, ax_err)
    peaks = []
    for k, (colour, width, (label, result)) in enumerate(zip(
        _COLOURS, _ACTUAL_WIDTHS, results.items(), strict=False
    )):
        ts = result.timeseries
        t = ts["time"]
        actual = {"color": colour, "lw": width, "alpha": 0.6}
        ref = {"color": colour, "lw": 1.1, "ls": (0, (4, 2)), "zorder": 3}
        for ax, (ref_col, ego_col) in (
            (ax_yt, ("ref_y", "ego_y")),
            (ax_ay, ("ref_ay", "ego_ay")),
            (ax_v, ("ref_speed", "ego_speed")),
            (ax_ax, ("ref_ax", "ego_ax")),
        ):
            ax.plot(t, ts[ego_col], **actual)
            ax.plot(t, ts[ref_col], **ref)
        ax_xy.plot(ts["ego_x"], ts["ego_y"], **actual)
        periods = (t.to_numpy(float) - float(t.iloc[0])) / _MARKER_PERIOD_S
        every = np.abs(periods - np.round(periods)) < 1e-6
        ax_xy.plot(ts["ego_x"][every], ts["ego_y"][every], ls="none", zorder=4 + k,
                   **_marker_style(k, colour))
        ax_xy.plot(ts["ref_x"], ts["ref_y"], **ref)
        ax_err.plot(t, 100.0 * ts["lateral_error"], **actual)
        peaks.append((label, colour, float(ts["ego_ay"].abs().max()),
                      float(ts["ref_ay"].abs().max())))
        if label in joints:
            for ax in time_axes:
                ax.axvline(joints[label], color=colour, lw=0.8, ls=":", alpha=0.8)
    text = "peak |a_y|, actual (plan):\n" + "\n".join(
        f"{label}: {got:.2f} ({planned:.2f}) m/s$^2$" for label, _, got, planned in peaks)
    ax_ay.text(0.98, 0.97, text, transform=ax_ay.transAxes, ha="right", va="top",
               fontsize="small", bbox={"boxstyle": "round", "fc": "white", "alpha": 0.85})
    if lane_width_m is not None:
        for ax in (ax_xy, ax_yt):
            ax.axhline(lane_width_m, color="0.5", lw=0.8, ls="-.", zorder=0)
            ax.text(0.01, lane_width_m, " target-lane centre", transform=ax.get_yaxis_transform(),
                    va="bottom", ha="left", fontsize="x-small", color="0.35")
    panels = (
        (ax_xy, "(a) path (ego frame at the trigger)", "X, forward [m]",
         "Y, towards the target lane [m]"),
        (ax_yt, "(b) lateral position", _TIME_LABEL, "Y [m]"),
        (ax_ay, "(c) lateral acceleration (+: towards the target lane)", _TIME_LABEL,
         "a_y [m/s$^2$]"),
        (ax_v, "(d) speed", _TIME_LABEL, "v [m/s]"),
        (ax_ax, "(e) longitudinal acceleration", _TIME_LABEL, "a_x [m/s$^2$]"),
        (ax_err, "(f) cross-track error, actual - reference (+: left)", _TIME_LABEL,
         "e_lat [cm]"),
    )
    for ax, name, xlabel, ylabel in panels:
        ax.set_title(name, loc="left", fontsize="medium")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    kmh = ax_v.secondary_yaxis(
        "right", functions=(lambda v: v * _MPS_TO_KMH, lambda v: v / _MPS_TO_KMH))
    kmh.set_ylabel("v [km/h]")
    ax_v.ticklabel_format(axis="y", useOffset=False)
    handles = [Line2D([], [], color=c, lw=2.0, label=label, **_marker_style(k, c))
               for k, (c, label) in enumerate(zip(_COLOURS, results, strict=False))]
    handles += [Line2D([], [], color="k", lw=1.8, alpha=0.6, label="actual (plant, MPC)"),
                Line2D([], [], color="k", lw=1.0, ls=(0, (4, 2)), label="reference (plan)")]
    if joints:
        handles.append(Line2D([], [], color="k", lw=0.8, ls=":", label="P1 | P2 joint"))
    if lane_width_m is not None:
        handles.append(Line2D([], [], color="0.5", lw=0.8, ls="-.", label="target-lane centre"))
    handles.append(Line2D([], [], ls="none", label=f"(a): a marker every {_MARKER_PERIOD_S:g} s"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize="small",
               frameon=False)
    if title:
        fig.suptitle(title)
    return fig
