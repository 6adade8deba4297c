"""Plots of a sweep report (matplotlib, Agg backend): one function per figure.

* ``kpi_boxplots.png``: box plots of the main KPIs per controller, for each case
  (scenario x grid point);
* ``min_ttc_cdf.png``: empirical CDF of the minimum TTC per controller and case;
* ``collision_rate.png``: collision rate with its 95 % Wilson interval per controller and case;
* ``kpi_vs_<key>.png``: for every numeric swept key, the main KPIs' median and p5-p95 band and
  the collision rate against the key's value, one line per controller (and per value of the
  other swept keys).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from sumo_lc.report.frames import CASE_KEYS, GROUP_KEYS, Report, controller_order, ok_runs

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


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_kpi_boxplots(report: Report, kpis: Sequence[str], path: Path) -> Path:
    """Box plots of ``kpis`` (finite values of ok runs): boxes per controller within each case."""
    ok = _ok_runs(report)
    controllers = _controllers(report)
    cases = list(ok.groupby(list(CASE_KEYS), sort=False).groups)
    fig, axes = plt.subplots(len(kpis), 1, figsize=(max(6.0, 1.6 * len(cases) * len(controllers)
                                                        ** 0.5 + 3), 3.0 * len(kpis)),
                             squeeze=False)
    width = 0.8 / max(1, len(controllers))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, kpi in zip(axes[:, 0], kpis, strict=True):
        for j, controller in enumerate(controllers):
            data, positions = [], []
            for i, (scenario, grid_id) in enumerate(cases):
                sel = ok[(ok["scenario"] == scenario) & (ok["grid_id"] == grid_id)
                         & (ok["controller"] == controller)]
                x = pd.to_numeric(sel[kpi], errors="coerce").to_numpy(dtype=float)
                data.append(x[np.isfinite(x)])
                positions.append(i + (j - (len(controllers) - 1) / 2) * width)
            keep = [k for k, d in enumerate(data) if d.size]
            if not keep:
                continue
            box = ax.boxplot([data[k] for k in keep], positions=[positions[k] for k in keep],
                             widths=width * 0.9, patch_artist=True, showfliers=True)
            for patch in box["boxes"]:
                patch.set_facecolor(colors[j % len(colors)])
                patch.set_alpha(0.6)
            ax.plot([], [], color=colors[j % len(colors)], lw=6, alpha=0.6, label=controller)
        ax.set_xticks(range(len(cases)), [_case_label(*c) for c in cases], fontsize=8)
        ax.set_ylabel(kpi)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("KPIs per controller (ok runs, finite values)")
    return _save(fig, path)


def plot_ttc_cdf(report: Report, path: Path, kpi: str = TTC_KPI) -> Path:
    """Empirical CDF of ``kpi`` (min TTC to the leader) per controller and case."""
    ok = _ok_runs(report)
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    for (scenario, grid_id, controller), group in ok.groupby(list(GROUP_KEYS), sort=True):
        x = np.sort(pd.to_numeric(group[kpi], errors="coerce").dropna().to_numpy(dtype=float))
        if not x.size:
            continue
        y = np.arange(1, x.size + 1) / x.size
        label = controller if grid_id == "base" else f"{controller}, {grid_id}"
        if ok["scenario"].nunique() > 1:
            label = f"{scenario}: {label}"
        finite = np.isfinite(x)
        ax.step(x[finite], y[finite], where="post", label=label)
    ax.axvline(CRITICAL_TTC_S, color="red", ls="--", lw=1,
               label=f"{CRITICAL_TTC_S:g} s (critical TTC)")
    ax.set_xlabel(f"{kpi} [s]")
    ax.set_ylabel("fraction of runs ≤ x")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("CDF of the minimum TTC (infinite TTC: curve ends below 1)")
    return _save(fig, path)


def plot_collision_rate(report: Report, path: Path) -> Path:
    """Collision rate and its 95 % Wilson interval per controller and case."""
    s = report.summary
    controllers = _controllers(report)
    cases = list(dict.fromkeys(zip(s["scenario"], s["grid_id"], strict=True)))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(cases) + 3), 4.0))
    width = 0.8 / max(1, len(controllers))
    for j, controller in enumerate(controllers):
        sel = s[s["controller"] == controller]
        index = [cases.index(c) for c in zip(sel["scenario"], sel["grid_id"], strict=True)]
        x = np.array(index) + (j - (len(controllers) - 1) / 2) * width
        rate = sel["collision_rate"].to_numpy(dtype=float)
        err = np.vstack([rate - sel["collision_rate_low"].to_numpy(dtype=float),
                         sel["collision_rate_high"].to_numpy(dtype=float) - rate])
        ax.errorbar(x, rate, yerr=err, fmt="o", capsize=4, label=controller)
    ax.set_xticks(range(len(cases)), [_case_label(*c) for c in cases], fontsize=8)
    ax.set_ylabel("collision rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Collision rate, 95 % Wilson interval")
    return _save(fig, path)


def plot_kpi_vs_grid(report: Report, key: str, kpis: Sequence[str], path: Path) -> Path:
    """Main KPIs (median, p5-p95 band) and collision rate against the swept ``key``."""
    s = report.summary
    others = [k for k in report.grid_keys if k != key]
    panels = [*kpis, "collision_rate"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 2.8 * len(panels)), sharex=True,
                             squeeze=False)
    for (controller, *rest), group in s.groupby(["controller", *others], sort=False):
        group = group.sort_values(key)
        x = pd.to_numeric(group[key], errors="coerce").to_numpy(dtype=float)
        label = controller + "".join(f", {k}={v}" for k, v in zip(others, rest, strict=True))
        for ax, panel in zip(axes[:, 0], panels, strict=True):
            if panel == "collision_rate":
                mid, low, high = (group[f"collision_rate{sfx}"].to_numpy(dtype=float)
                                  for sfx in ("", "_low", "_high"))
            else:
                mid, low, high = (group[f"{panel}_{sfx}"].to_numpy(dtype=float)
                                  for sfx in ("median", "p5", "p95"))
            (line,) = ax.plot(x, mid, marker="o", label=label)
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.15)
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        ax.set_ylabel(panel if panel == "collision_rate" else f"{panel}\nmedian, p5-p95")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel(key)
    axes[0, 0].set_title(f"KPIs against {key}")
    return _save(fig, path)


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
