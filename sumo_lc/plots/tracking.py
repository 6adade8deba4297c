"""Figures of closed-loop tracking: the paper's Fig. 10 / 11 (a)-(e).

One figure per case, from one or two :class:`~sumo_lc.tracking.TrackingResult` (typically the
constant- and variable-speed plans of one case): (a) Y over X, (b) Y over time, reference
dashed and actual solid; (c) lateral acceleration; (d) speed, reference and actual;
(e) longitudinal acceleration. Drawn with matplotlib's Agg backend into a PNG file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from sumo_lc.tracking import TrackingResult

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot_tracking(
    results: Mapping[str, TrackingResult] | TrackingResult,
    path: str | Path,
    *,
    title: str | None = None,
) -> Path:
    """Draw Fig. 10/11 (a)-(e) for ``results`` (label -> result, at most 4) into ``path``.

    Returns the PNG's path. A single result is labelled ``"plan"``.
    """
    if isinstance(results, TrackingResult):
        results = {"plan": results}
    if not 1 <= len(results) <= len(_COLOURS):
        raise ValueError(f"plot_tracking takes 1 to {len(_COLOURS)} results, got {len(results)}")
    fig, axes = plt.subplots(3, 2, figsize=(11, 10), constrained_layout=True)
    ax_xy, ax_yt, ax_ay, ax_v, ax_ax, ax_err = axes.ravel()
    for colour, (label, result) in zip(_COLOURS, results.items(), strict=False):
        ts = result.timeseries
        t = ts["time"]
        ax_xy.plot(ts["ref_x"], ts["ref_y"], "--", color=colour, lw=1, label=f"{label}: reference")
        ax_xy.plot(ts["ego_x"], ts["ego_y"], "-", color=colour, lw=1.5, label=f"{label}: actual")
        ax_yt.plot(t, ts["ref_y"], "--", color=colour, lw=1)
        ax_yt.plot(t, ts["ego_y"], "-", color=colour, lw=1.5, label=label)
        ax_ay.plot(t, ts["ref_ay"], "--", color=colour, lw=1)
        ax_ay.plot(t, ts["ego_ay"], "-", color=colour, lw=1.5, label=label)
        ax_v.plot(t, ts["ref_speed"], "--", color=colour, lw=1)
        ax_v.plot(t, ts["ego_speed"], "-", color=colour, lw=1.5, label=label)
        ax_ax.plot(t, ts["ref_ax"], "--", color=colour, lw=1)
        ax_ax.plot(t, ts["ego_ax"], "-", color=colour, lw=1.5, label=label)
        ax_err.plot(t, 100.0 * ts["lateral_error"], "-", color=colour, lw=1.5, label=label)
    panels = (
        (ax_xy, "(a) path", "X [m]", "Y [m]"),
        (ax_yt, "(b) lateral position", "time [s]", "Y [m]"),
        (ax_ay, "(c) lateral acceleration", "time [s]", "a_y [m/s$^2$]"),
        (ax_v, "(d) speed", "time [s]", "v [m/s]"),
        (ax_ax, "(e) longitudinal acceleration", "time [s]", "a_x [m/s$^2$]"),
        (ax_err, "cross-track error", "time [s]", "e_lat [cm]"),
    )
    for ax, name, xlabel, ylabel in panels:
        ax.set_title(name, loc="left")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    ax_xy.legend(fontsize="small")
    ax_yt.legend(fontsize="small", title="dashed: reference", title_fontsize="small")
    if title:
        fig.suptitle(title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
