"""Plots of a sweep report (matplotlib, Agg backend): one function per figure.

* ``kpi_boxplots.png``: box plots of the main KPIs per controller, for each case
  (scenario x grid point);
* ``min_ttc_cdf.png``: empirical CDF of the minimum TTC per controller and case;
* ``collision_rate.png``: collision rate with its 95 % Wilson interval per controller and case;
* ``kpi_vs_<key>.png``: for every numeric swept key, the main KPIs' median and p5-p95 band and
  the collision rate against the key's value, one line per controller (and per value of the
  other swept keys).

Axis labels and units come from :mod:`sumo_lc.kpi.labels` (KPIs, rates and swept scenario
keys alike); each figure has one legend, outside the data; cases are in the report's reading
order (grid values numerically: 0, 600, 1200).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.container import Container
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from sumo_lc.kpi.labels import axis_label, label, unit
from sumo_lc.report.frames import GROUP_KEYS, Report, controller_order, ok_runs

TTC_KPI = "min_ttc_leader_s"
"""The ``RunKpis`` field of the TTC CDF: the minimum TTC to the leader [s]."""
CRITICAL_TTC_S = 1.5
"""The TTC marked on the CDF as critical [s]."""


def _case_label(scenario: str, grid_id: str) -> str:
    return scenario if grid_id == "base" else f"{scenario}\n{grid_id.replace(';', chr(10))}"


def _controllers(report: Report) -> list[str]:
    return controller_order(report.runs["controller"].unique())


def _ok_runs(report: Report) -> pd.DataFrame:
    return ok_runs(report.runs)


def _colours() -> list[str]:
    return plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _figure_legend(fig: plt.Figure, handles: Sequence[Artist | Container], title: str | None = None,
                   below: bool = False) -> None:
    """The figure's one legend, outside every panel: to their right, or ``below`` them."""
    fig.legend(handles=list(handles), loc="outside lower center" if below else
               "outside right upper", ncols=2 if below else 1, fontsize=8, title=title,
               title_fontsize=8, frameon=False)


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _cases(report: Report) -> list[tuple[str, str]]:
    """(scenario, grid_id) in the summary's reading order."""
    s = report.summary
    return list(dict.fromkeys(zip(s["scenario"], s["grid_id"], strict=True)))


def plot_kpi_boxplots(report: Report, kpis: Sequence[str], path: Path) -> Path:
    """Write :func:`kpi_boxplots_figure` to ``path``; returns it."""
    return _save(kpi_boxplots_figure(report, kpis), path)


def kpi_boxplots_figure(report: Report, kpis: Sequence[str]) -> plt.Figure:
    """Box plots of ``kpis`` (finite values of ok runs): boxes per controller within each case,
    every run drawn as a dot on its box (a box of equal values is a line with its dots)."""
    ok = _ok_runs(report)
    controllers = _controllers(report)
    cases = [c for c in _cases(report)
             if ((ok["scenario"] == c[0]) & (ok["grid_id"] == c[1])).any()]
    fig, axes = plt.subplots(len(kpis), 1, figsize=(max(6.0, 1.6 * len(cases) * len(controllers)
                                                        ** 0.5 + 3), 2.8 * len(kpis)),
                             squeeze=False, layout="constrained")
    width = 0.8 / max(1, len(controllers))
    colors = _colours()
    for ax, kpi in zip(axes[:, 0], kpis, strict=True):
        for j, controller in enumerate(controllers):
            colour = colors[j % len(colors)]
            for i, (scenario, grid_id) in enumerate(cases):
                sel = ok[(ok["scenario"] == scenario) & (ok["grid_id"] == grid_id)
                         & (ok["controller"] == controller)]
                x = pd.to_numeric(sel[kpi], errors="coerce").to_numpy(dtype=float)
                x = x[np.isfinite(x)]
                if not x.size:
                    continue
                centre = i + (j - (len(controllers) - 1) / 2) * width
                box = ax.boxplot([x], positions=[centre], widths=width * 0.85,
                                 patch_artist=True, showfliers=False,
                                 medianprops={"color": "k", "lw": 1.8})
                for patch in box["boxes"]:
                    patch.set_facecolor(colour)
                    patch.set_alpha(0.45)
                spread = np.linspace(-0.3, 0.3, x.size) * width if x.size > 1 else np.zeros(1)
                ax.plot(centre + spread, x, "o", ms=3, color=colour, mec="k", mew=0.4,
                        alpha=0.9, zorder=3)
        ax.set_xticks(range(len(cases)), [_case_label(*c) for c in cases], fontsize=8)
        ax.set_xlim(-0.5, len(cases) - 0.5)
        ax.set_ylabel(axis_label(kpi), fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    handles: list[Artist] = [
        Patch(facecolor=colors[j % len(colors)], alpha=0.45, edgecolor="k", label=c)
               for j, c in enumerate(controllers)]
    handles += [Line2D([], [], color="k", lw=1.8, label="median"),
                Line2D([], [], ls="none", marker="o", ms=3, color="0.5", mec="k", mew=0.4,
                       label="one run")]
    # below the panels: a legend beside them meets the figure's title when the title is long
    _figure_legend(fig, handles, title="box: p25-p75, whiskers 1.5 IQR", below=True)
    fig.suptitle("KPIs per controller (ok runs, finite values)")
    return fig


def plot_ttc_cdf(report: Report, path: Path, kpi: str = TTC_KPI) -> Path:
    """Write :func:`ttc_cdf_figure` to ``path``; returns it."""
    return _save(ttc_cdf_figure(report, kpi), path)


def ttc_cdf_figure(report: Report, kpi: str = TTC_KPI) -> plt.Figure:
    """Empirical CDF of ``kpi`` (min TTC to the leader) per controller and case, from 0 at
    TTC = 0; a run that never closed in (infinite TTC) keeps its curve below 1."""
    ok = _ok_runs(report)
    fig, ax = plt.subplots(figsize=(7.5, 5.0), layout="constrained")
    groups = {key: g for key, g in ok.groupby(list(GROUP_KEYS), sort=False)}
    order: list[Hashable] = list(zip(report.summary["scenario"], report.summary["grid_id"],
                                     report.summary["controller"], strict=True))
    order += [k for k in groups if k not in order]
    x_max = CRITICAL_TTC_S
    handles = []
    for key in order:
        if key not in groups:
            continue
        scenario, grid_id, controller = key
        x = np.sort(pd.to_numeric(groups[key][kpi], errors="coerce").dropna()
                    .to_numpy(dtype=float))
        if not x.size:
            continue
        y = np.arange(1, x.size + 1) / x.size
        name = controller if grid_id == "base" else f"{controller}, {grid_id}"
        if ok["scenario"].nunique() > 1:
            name = f"{scenario}: {name}"
        finite = np.isfinite(x)
        xs, ys = np.r_[0.0, x[finite]], np.r_[0.0, y[finite]]
        if finite.any():
            x_max = max(x_max, float(x[finite].max()))
        (line,) = ax.step(xs, ys, where="post", label=name)
        handles.append(line)
    x_right = 1.08 * x_max
    for line in handles:  # hold each curve's last level to the right edge
        xs, ys = (np.asarray(v) for v in line.get_data())
        line.set_data(np.r_[xs, x_right], np.r_[ys, ys[-1]])
    handles.append(ax.axvline(CRITICAL_TTC_S, color="red", ls="--", lw=1,
                              label=f"{CRITICAL_TTC_S:g} s (critical TTC)"))
    ax.set_xlabel(axis_label(kpi))
    ax.set_ylabel(axis_label("cdf"))
    ax.set_xlim(0.0, x_right)
    ax.set_ylim(0.0, 1.02)
    ax.grid(alpha=0.3)
    _figure_legend(fig, handles, below=True)
    fig.suptitle(f"CDF of the {label(kpi)} (infinite TTC: the curve ends below 1)",
                 fontsize=11)
    return fig


def plot_collision_rate(report: Report, path: Path) -> Path:
    """Write :func:`collision_rate_figure` to ``path``; returns it."""
    return _save(collision_rate_figure(report), path)


def collision_rate_figure(report: Report) -> plt.Figure:
    """Collision rate and its 95 % Wilson interval per controller and case."""
    s = report.summary
    controllers = _controllers(report)
    cases = _cases(report)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(cases) + 3), 4.0), layout="constrained")
    width = 0.8 / max(1, len(controllers))
    handles = []
    for j, controller in enumerate(controllers):
        sel = s[s["controller"] == controller]
        index = [cases.index(c) for c in zip(sel["scenario"], sel["grid_id"], strict=True)]
        x = np.array(index) + (j - (len(controllers) - 1) / 2) * width
        rate = sel["collision_rate"].to_numpy(dtype=float)
        err = np.vstack([rate - sel["collision_rate_low"].to_numpy(dtype=float),
                         sel["collision_rate_high"].to_numpy(dtype=float) - rate])
        bars = ax.errorbar(x, rate, yerr=err, fmt="o", capsize=4, label=controller)
        for artist in bars.get_children():
            artist.set_clip_on(False)  # a rate of 0 or 1 sits on the frame, whole
        handles.append(bars)
    ax.set_xticks(range(len(cases)), [_case_label(*c) for c in cases], fontsize=8)
    ax.set_xlim(-0.5, len(cases) - 0.5)
    ax.set_ylabel(axis_label("collision_rate"))
    ax.set_ylim(-0.04, 1.04)
    ax.grid(axis="y", alpha=0.3)
    _figure_legend(fig, handles)
    ax.set_title("Collision rate, 95 % Wilson interval")
    return fig


def plot_kpi_vs_grid(report: Report, key: str, kpis: Sequence[str], path: Path) -> Path:
    """Write :func:`kpi_vs_grid_figure` to ``path``; returns it."""
    return _save(kpi_vs_grid_figure(report, key, kpis), path)


def kpi_vs_grid_figure(report: Report, key: str, kpis: Sequence[str]) -> plt.Figure:
    """Main KPIs (median, p5-p95 band) and collision rate against the swept ``key``."""
    s = report.summary
    others = [k for k in report.grid_keys if k != key]
    panels = [*kpis, "collision_rate"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 2.6 * len(panels)), sharex=True,
                             squeeze=False, layout="constrained")
    handles = []
    groups = list(s.groupby(["controller", *others], sort=False))
    values = pd.to_numeric(s[key], errors="coerce").to_numpy(dtype=float)
    finite = values[np.isfinite(values)]
    span = float(np.ptp(finite)) if finite.size > 1 else 1.0
    # lines of equal values would hide each other: each its marker, style and a small shift
    dodge = 0.012 * (span or 1.0)
    markers, styles = "osD^vP*X", ("-", "--", "-.", ":")
    thin = False
    for g, ((controller, *rest), group) in enumerate(groups):
        group = group.sort_values(key)
        x = (pd.to_numeric(group[key], errors="coerce").to_numpy(dtype=float)
             + (g - (len(groups) - 1) / 2) * dodge)
        n_ok = group["n_ok"].to_numpy(dtype=float)
        name = str(controller) + "".join(f", {k}={v}" for k, v in zip(others, rest, strict=True))
        for k, (ax, panel) in enumerate(zip(axes[:, 0], panels, strict=True)):
            if panel == "collision_rate":
                mid, low, high = (group[f"collision_rate{sfx}"].to_numpy(dtype=float)
                                  for sfx in ("", "_low", "_high"))
            else:
                mid, low, high = (group[f"{panel}_{sfx}"].to_numpy(dtype=float)
                                  for sfx in ("median", "p5", "p95"))
            (line,) = ax.plot(x, mid, marker=markers[g % len(markers)],
                              ls=styles[g % len(styles)], label=name, clip_on=False, zorder=3,
                              ms=5, mfc="none" if g % 2 else None)
            # a band from fewer than 2 runs says nothing (p5 = p95; a Wilson interval of one
            # run spans 0-0.8): drawn only where a point has 2 or more
            enough = n_ok >= 2
            thin |= bool((~enough).any())
            ax.fill_between(x, low, high, where=enough, color=line.get_color(), alpha=0.15,
                            lw=0)
            if k == 0:
                handles.append(line)
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        ax.set_ylabel(axis_label(panel) if panel == "collision_rate"
                      else f"{label(panel)}\n(median, p5-p95) [{unit(panel)}]", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_ylim(-0.04, 1.04)
    handles.append(Patch(color="0.5", alpha=0.3, label="band: p5-p95 (rate: 95 % Wilson)"
                         + ("; none where a point has one run" if thin else "")))
    _figure_legend(fig, handles, below=True)
    axes[-1, 0].set_xlabel(axis_label(key))
    fig.suptitle(f"KPIs against {label(key)}")
    return fig


def write_plots(report: Report, kpis: Sequence[str], out_dir: Path) -> list[Path]:
    """Every figure of the report into ``out_dir``; returns the files written."""
    if report.summary.empty:
        return []
    written = [plot_collision_rate(report, out_dir / "collision_rate.png")]
    if kpis:
        written.append(plot_kpi_boxplots(report, kpis, out_dir / "kpi_boxplots.png"))
    if TTC_KPI in report.kpis:
        written.append(plot_ttc_cdf(report, out_dir / "min_ttc_cdf.png"))
    for key in report.grid_keys:
        if pd.api.types.is_numeric_dtype(report.summary[key]) and report.summary[key].nunique() > 1:
            name = key.replace(".", "_")
            written.append(plot_kpi_vs_grid(report, key, kpis, out_dir / f"kpi_vs_{name}.png"))
    return written
