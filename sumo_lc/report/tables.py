"""KPI reports of a sweep folder: aggregation, paired comparisons, tables and plots.

Input is the sweep's ``runs.csv`` (rebuilt from ``rows/`` first). Groups are
scenario x grid point x controller. Rates count only ``ok`` rows (a failed job has no
outcome); their 95 % intervals are Wilson score intervals. Numeric KPIs are summarised over
the ok rows with a finite value (an infinite TTC, "never closing in", is counted in
``<kpi>_n_inf`` and left out of the moments): mean, std (ddof = 1), median, p5, p95 (linear
interpolation, as ``numpy.percentile``).

Paired differences compare two controllers on the same seeds within a scenario x grid
point: ``a - b`` per seed where both runs are ok and both values finite, its mean and a
seeded percentile-bootstrap interval (:func:`sumo_lc.report.stats.bootstrap_mean_interval`).
``collision`` and ``completed`` (0/1 per run) are compared the same way.

Outputs (:func:`write_report`): ``summary.csv``, ``summary.md``, ``paired.csv`` and
``plots/*.png`` (see :mod:`sumo_lc.report.plots`).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_lc.report.stats import bootstrap_mean_interval, wilson_interval
from sumo_lc.sweep.runner import STATUS_OK
from sumo_lc.sweep.store import SWEEP_JSON, SweepStore, atomic_write_text

GROUP_KEYS = ("scenario", "grid_id", "controller")
NON_KPI_COLUMNS = ("job_id", "seed", "status", "outcome", "error", "job_wall_time_s", "worker",
                   "finished_at_utc")
MAIN_KPIS = ("min_ttc_leader_s", "max_abs_ay_mps2", "lane_change_duration_s",
             "max_abs_jerk_y_mps3", "min_ttc_s")
INDICATORS = {"collision": "collision", "completed": "completed"}
DEFAULT_BOOTSTRAP_SEED = 20190101
DEFAULT_RESAMPLES = 2000
CONTROLLER_ORDER = ("bezier-variable", "bezier-constant", "sumo-lc2013", "sumo-sl2015")


@dataclasses.dataclass(frozen=True)
class Report:
    """The tables of a report.

    Attributes:
        runs: ``runs.csv`` as read (one row per job).
        summary: one row per scenario x grid point x controller.
        paired: one row per scenario x grid point x controller pair x KPI.
        kpis: the numeric KPI columns summarised.
        grid_keys: the swept scenario keys (columns of ``runs``).
    """

    runs: pd.DataFrame
    summary: pd.DataFrame
    paired: pd.DataFrame
    kpis: tuple[str, ...]
    grid_keys: tuple[str, ...]


def grid_keys_of(runs: pd.DataFrame) -> tuple[str, ...]:
    """The swept keys: columns named like ``section.key`` (the grid's columns)."""
    return tuple(c for c in runs.columns if "." in c)


def kpi_columns(runs: pd.DataFrame) -> tuple[str, ...]:
    """Numeric columns that are KPIs (not keys, grid values or bookkeeping)."""
    grid = set(grid_keys_of(runs))
    return tuple(c for c in runs.columns
                 if c not in grid and c not in NON_KPI_COLUMNS and c not in GROUP_KEYS
                 and pd.api.types.is_numeric_dtype(runs[c])
                 and not pd.api.types.is_bool_dtype(runs[c]))


def controller_order(names: Sequence[str]) -> list[str]:
    """Controllers in the project's order (bezier-variable first), unknown ones after, sorted."""
    known = {c: i for i, c in enumerate(CONTROLLER_ORDER)}
    return sorted(dict.fromkeys(names), key=lambda c: (known.get(c, len(known)), c))


def _rate_columns(prefix: str, k: int, n: int) -> dict[str, float | int]:
    ci = wilson_interval(k, n)
    return {f"n_{prefix}": k, f"{prefix}_rate": ci.estimate,
            f"{prefix}_rate_low": ci.low, f"{prefix}_rate_high": ci.high}


def _kpi_columns(kpi: str, values: pd.Series) -> dict[str, float | int]:
    x = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    finite = x[np.isfinite(x)]
    n_inf = int(np.isinf(x).sum())
    if finite.size:
        p5, median, p95 = np.percentile(finite, [5.0, 50.0, 95.0])
        mean = float(finite.mean())
        std = float(finite.std(ddof=1)) if finite.size > 1 else math.nan
    else:
        p5 = median = p95 = mean = std = math.nan
    return {f"{kpi}_n": int(finite.size), f"{kpi}_n_inf": n_inf, f"{kpi}_mean": mean,
            f"{kpi}_std": std, f"{kpi}_median": float(median), f"{kpi}_p5": float(p5),
            f"{kpi}_p95": float(p95)}


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per scenario x grid point x controller: counts, rates with Wilson intervals,
    and mean/std/median/p5/p95 of every numeric KPI over the ok runs."""
    grid = list(grid_keys_of(runs))
    kpis = kpi_columns(runs)
    records = []
    for (scenario, grid_id, controller), group in runs.groupby(list(GROUP_KEYS), sort=False):
        ok = group[group["status"] == STATUS_OK]
        outcome = ok["outcome"].astype(str)
        record: dict[str, object] = {"scenario": scenario, "grid_id": grid_id,
                                     **{k: group[k].iloc[0] for k in grid},
                                     "controller": controller, "n": len(group),
                                     "n_ok": len(ok), "n_failed": len(group) - len(ok)}
        record.update(_rate_columns("collision", int((outcome == "collision").sum()), len(ok)))
        record.update(_rate_columns("completion", int((outcome == "completed").sum()), len(ok)))
        for kpi in kpis:
            record.update(_kpi_columns(kpi, ok[kpi]))
        records.append(record)
    summary = pd.DataFrame.from_records(records)
    if summary.empty:
        return summary
    return _sort(summary)


def _sort(frame: pd.DataFrame, controller_col: str = "controller") -> pd.DataFrame:
    order = {c: i for i, c in enumerate(controller_order(frame[controller_col].unique()))}
    frame = frame.assign(_c=frame[controller_col].map(order))
    keys = ["scenario", *grid_keys_of(frame), "grid_id", "_c"]
    return frame.sort_values(keys, kind="stable").drop(columns="_c").reset_index(drop=True)


def paired(
    runs: pd.DataFrame,
    *,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
    n_resamples: int = DEFAULT_RESAMPLES,
) -> pd.DataFrame:
    """Paired differences ``a - b`` between every two controllers on the same seeds.

    ``a`` comes first in :func:`controller_order` (so bezier-variable minus sumo-lc2013).
    Every comparison's bootstrap uses ``seed``: the table is reproducible.
    """
    grid = list(grid_keys_of(runs))
    ok = runs[runs["status"] == STATUS_OK].copy()
    outcome = ok["outcome"].astype(str)
    for column, value in INDICATORS.items():
        ok[column] = (outcome == value).astype(float)
    kpis = [*INDICATORS, *kpi_columns(runs)]
    records = []
    for (scenario, grid_id), case in ok.groupby(["scenario", "grid_id"], sort=False):
        controllers = controller_order(case["controller"].unique())
        by_controller = {c: case[case["controller"] == c].set_index("seed") for c in controllers}
        for a, b in itertools.combinations(controllers, 2):
            left, right = by_controller[a], by_controller[b]
            seeds = left.index.intersection(right.index).sort_values()
            for kpi in kpis:
                va = pd.to_numeric(left.loc[seeds, kpi], errors="coerce").to_numpy(dtype=float)
                vb = pd.to_numeric(right.loc[seeds, kpi], errors="coerce").to_numpy(dtype=float)
                keep = np.isfinite(va) & np.isfinite(vb)
                diff = va[keep] - vb[keep]
                ci = bootstrap_mean_interval(diff, seed=seed, n_resamples=n_resamples)
                records.append({
                    "scenario": scenario, "grid_id": grid_id,
                    **{k: case[k].iloc[0] for k in grid},
                    "controller_a": a, "controller_b": b, "kpi": kpi,
                    "n_pairs": int(keep.sum()),
                    "mean_a": float(va[keep].mean()) if keep.any() else math.nan,
                    "mean_b": float(vb[keep].mean()) if keep.any() else math.nan,
                    "mean_diff": ci.estimate, "diff_low": ci.low, "diff_high": ci.high,
                    "median_diff": float(np.median(diff)) if diff.size else math.nan,
                })
    frame = pd.DataFrame.from_records(records)
    if frame.empty:
        return frame
    return _sort(frame, controller_col="controller_a")


def build_report(
    sweep_dir: Path,
    *,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
    n_resamples: int = DEFAULT_RESAMPLES,
) -> Report:
    """Read the sweep folder (merging ``rows/`` first) and compute the tables."""
    runs = in_reading_order(SweepStore(Path(sweep_dir)).load_runs())
    return Report(runs, summarize(runs), paired(runs, seed=seed, n_resamples=n_resamples),
                  kpi_columns(runs), grid_keys_of(runs))


def in_reading_order(runs: pd.DataFrame) -> pd.DataFrame:
    """Rows sorted by scenario, grid values (numerically where numeric), controller (project
    order) and seed, so that tables and plots list grid points 0, 600, 1200, not 0, 1200, 600."""
    if runs.empty:
        return runs
    rank = {c: i for i, c in enumerate(controller_order(runs["controller"].unique()))}
    keys = [k for k in ("scenario", *grid_keys_of(runs)) if k in runs.columns]
    frame = runs.assign(_controller_rank=runs["controller"].map(rank))
    by = [*keys, "_controller_rank", *(["seed"] if "seed" in runs.columns else [])]
    return (frame.sort_values(by, kind="stable", na_position="last")
            .drop(columns="_controller_rank").reset_index(drop=True))


def main_kpis(report: Report, limit: int = 3) -> tuple[str, ...]:
    """The KPIs tables and plots show first: :data:`MAIN_KPIS` present, else the first few."""
    found = tuple(k for k in MAIN_KPIS if k in report.kpis)
    others = tuple(k for k in report.kpis if k not in found and k != "wall_time_s")
    return (found + others)[:limit]


# ---------------------------------------------------------------------------- markdown


def _fmt(x: object, digits: int = 3) -> str:
    if isinstance(x, float | np.floating):
        if math.isnan(x):
            return "–"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return f"{x:.{digits}g}"
    return str(x)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _rate(row: pd.Series, prefix: str) -> str:
    return (f"{_fmt(row[f'{prefix}_rate'])} "
            f"[{_fmt(row[f'{prefix}_rate_low'])}, {_fmt(row[f'{prefix}_rate_high'])}]")


def summary_markdown(report: Report, sweep_dir: Path | None = None) -> str:
    """A readable ``summary.md``: the summary table and the main paired differences."""
    kpis = main_kpis(report)
    title = f"# Sweep report: {sweep_dir.name}" if sweep_dir is not None else "# Sweep report"
    parts = [title, ""]
    if sweep_dir is not None and (sweep_dir / SWEEP_JSON).is_file():
        spec = json.loads((sweep_dir / SWEEP_JSON).read_text(encoding="utf-8"))
        parts += [f"Scenarios {', '.join(spec['scenarios'])}; seeds {spec['seeds']} "
                  f"({spec['n_seeds']}); controllers {', '.join(spec['controllers'])}; "
                  f"{spec['n_jobs']} jobs.", ""]
    n_failed = int(report.summary["n_failed"].sum()) if not report.summary.empty else 0
    parts += [f"{len(report.runs)} runs, {n_failed} failed jobs (left out of rates and KPIs). "
              "Rates with 95 % Wilson intervals; KPIs as mean ± std and median [p5, p95].", ""]
    header = ["scenario", "grid point", "controller", "n ok", "collision rate",
              "completion rate", *kpis]
    rows = []
    for _, r in report.summary.iterrows():
        cells = [str(r["scenario"]), str(r["grid_id"]), str(r["controller"]),
                 f"{r['n_ok']}/{r['n']}", _rate(r, "collision"), _rate(r, "completion")]
        for k in kpis:
            std = r[f"{k}_std"]
            if std <= 1e-9 * max(1.0, abs(r[f"{k}_mean"])):  # float noise of equal values
                std = 0.0
            cells.append(f"{_fmt(r[f'{k}_mean'])} ± {_fmt(std)}, "
                         f"{_fmt(r[f'{k}_median'])} [{_fmt(r[f'{k}_p5'])}, "
                         f"{_fmt(r[f'{k}_p95'])}]")
        rows.append(cells)
    parts += ["## Per scenario, grid point and controller", "", _md_table(header, rows), ""]
    if not report.paired.empty:
        shown = report.paired[report.paired["kpi"].isin([*INDICATORS, *kpis])]
        rows = [[str(r["scenario"]), str(r["grid_id"]),
                 f"{r['controller_a']} − {r['controller_b']}", str(r["kpi"]),
                 str(r["n_pairs"]), f"{_fmt(r['mean_diff'])} "
                 f"[{_fmt(r['diff_low'])}, {_fmt(r['diff_high'])}]"]
                for _, r in shown.iterrows()]
        parts += ["## Paired differences on the same seeds (mean, 95 % bootstrap interval)", "",
                  _md_table(["scenario", "grid point", "a − b", "KPI", "pairs", "mean diff"],
                            rows), ""]
    return "\n".join(parts)


def write_report(
    sweep_dir: Path,
    out_dir: Path | None = None,
    *,
    plots: bool = True,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
    n_resamples: int = DEFAULT_RESAMPLES,
) -> list[Path]:
    """Compute the report of ``sweep_dir`` and write its files to ``out_dir`` (default: the
    sweep folder). Returns the files written."""
    sweep_dir = Path(sweep_dir)
    out = Path(out_dir) if out_dir is not None else sweep_dir
    out.mkdir(parents=True, exist_ok=True)
    report = build_report(sweep_dir, seed=seed, n_resamples=n_resamples)
    written = []
    for name, frame in (("summary.csv", report.summary), ("paired.csv", report.paired)):
        atomic_write_text(out / name, frame.to_csv(index=False))
        written.append(out / name)
    atomic_write_text(out / "summary.md", summary_markdown(report, sweep_dir) + "\n")
    written.append(out / "summary.md")
    if plots:
        from sumo_lc.report.plots import write_plots

        written += write_plots(report, main_kpis(report), out / "plots")
    return written
