"""The report's tables, computed from a runs table (a DataFrame; nothing is read from disk).

Groups are scenario x grid point x controller. Rates count only ``ok`` rows (a failed job has
no outcome); their 95 % intervals are Wilson score intervals. Numeric KPIs are summarised over
the ok rows with a finite value (an infinite TTC, "never closing in", is counted in
``<kpi>_n_inf`` and left out of the moments): mean, std (ddof = 1), median, p5, p95 (linear
interpolation, as ``numpy.percentile``).

Paired differences compare two controllers on the same seeds within a scenario x grid
point: ``a - b`` per seed where both runs are ok and both values finite, its mean and a
seeded percentile-bootstrap interval (:func:`sumo_lc.report.stats.bootstrap_mean_interval`).
``collision`` and ``completed`` (0/1 per run) are compared the same way.

:func:`build_report` makes the :class:`~sumo_lc.report.frames.Report`;
:func:`sumo_lc.report.output.write_report` writes it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.kpi.run import WALL_CLOCK_FIELDS
from sumo_lc.report.frames import (
    CASE_KEYS,
    GROUP_KEYS,
    Report,
    controller_order,
    grid_keys_of,
    in_reading_order,
    kpi_columns,
    ok_runs,
    sort_groups,
)
from sumo_lc.report.stats import bootstrap_mean_interval, wilson_interval

RATES = {"collision": Outcome.COLLISION, "completion": Outcome.COMPLETED,
         "cancellation": Outcome.CANCELLED, "abort": Outcome.ABORTED,
         "emergency_stop": Outcome.EMERGENCY_STOP, "off_road": Outcome.OFF_ROAD,
         "off_lane_end": Outcome.OFF_LANE_END}
"""Summary rate prefix -> the outcome it counts (``collision_rate``, ``completion_rate``)."""
INDICATORS = {"collision": Outcome.COLLISION, "completed": Outcome.COMPLETED}
"""Paired 0/1 indicator name -> the outcome it marks with 1."""
DEFAULT_BOOTSTRAP_SEED = 20190101
DEFAULT_RESAMPLES = 2000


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


def _outcomes(ok: pd.DataFrame) -> pd.Series:
    """The ``outcome`` column as text (a CSV read may have made an empty one numeric)."""
    return ok["outcome"].astype(str)


def seed_invariant(ok: pd.DataFrame, kpis: Sequence[str]) -> bool:
    """Whether several ok runs (seeds) gave one and the same run: every KPI that measures
    the simulation (not the machine) and the outcome equal. Their intervals then count one
    run many times: the report marks the group."""
    if len(ok) < 2:
        return False
    measured = [k for k in kpis if k not in WALL_CLOCK_FIELDS and k != "seed"]
    same = ok[[*measured, "outcome"]].astype(str).nunique(dropna=False)
    return bool((same <= 1).all())


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per scenario x grid point x controller: counts (``n``, ``n_ok``,
    ``n_failed``), collision and completion rates with Wilson intervals, and
    mean/std/median/p5/p95 of every numeric KPI over the ok runs."""
    grid = list(grid_keys_of(runs))
    kpis = kpi_columns(runs)
    records = []
    for (scenario, grid_id, controller), group in runs.groupby(list(GROUP_KEYS), sort=False):
        ok = ok_runs(group)
        outcome = _outcomes(ok)
        record: dict[str, object] = {"scenario": scenario, "grid_id": grid_id,
                                     **{k: group[k].iloc[0] for k in grid},
                                     "controller": controller, "n": len(group),
                                     "n_ok": len(ok), "n_failed": len(group) - len(ok)}
        for prefix, counted in RATES.items():
            record.update(_rate_columns(prefix, int((outcome == counted).sum()), len(ok)))
        for kpi in kpis:
            record.update(_kpi_columns(kpi, ok[kpi]))
        record["seed_invariant"] = seed_invariant(ok, kpis)
        records.append(record)
    summary = pd.DataFrame.from_records(records)
    if summary.empty:
        return summary
    return sort_groups(summary)


def paired(
    runs: pd.DataFrame,
    *,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
    n_resamples: int = DEFAULT_RESAMPLES,
) -> pd.DataFrame:
    """Paired differences ``a - b`` between every two controllers on the same seeds.

    ``a`` comes first in :func:`~sumo_lc.report.frames.controller_order` (so bezier-variable
    minus sumo-lc2013). Every comparison's bootstrap uses ``seed``: the table is reproducible.
    """
    grid = list(grid_keys_of(runs))
    ok = ok_runs(runs).copy()
    outcome = _outcomes(ok)
    for column, marked in INDICATORS.items():
        ok[column] = (outcome == marked).astype(float)
    kpis = [*INDICATORS, *kpi_columns(runs)]
    records = []
    for (scenario, grid_id), case in ok.groupby(list(CASE_KEYS), sort=False):
        controllers = controller_order(case["controller"].unique())
        by_controller = {c: case[case["controller"] == c].set_index("seed") for c in controllers}
        for a, b in itertools.combinations(controllers, 2):
            left, right = by_controller[a], by_controller[b]
            if not _same_world(left, right):
                continue  # another traffic world (LC2013): no pairing on seeds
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
    return sort_groups(frame, controller_col="controller_a")


def unpaired(runs: pd.DataFrame) -> tuple[str, ...]:
    """Why a comparison is missing from :func:`paired`, one line per case and missing pair:
    a case with one controller, two controllers that ran in different traffic worlds, or no
    seed that both ran ``ok``."""
    ok = ok_runs(runs)
    lines: list[str] = []
    for (scenario, grid_id), case in runs.groupby(list(CASE_KEYS), sort=False):
        where = f"{scenario}" + ("" if str(grid_id) in ("", "nan", "-") else f" at {grid_id}")
        controllers = controller_order(case["controller"].unique())
        if len(controllers) == 1:
            lines.append(f"{where}: only {controllers[0]} ran: nothing to pair with")
            continue
        good = ok[(ok["scenario"] == scenario) & (ok["grid_id"] == grid_id)]
        for a, b in itertools.combinations(controllers, 2):
            left = good[good["controller"] == a].set_index("seed")
            right = good[good["controller"] == b].set_index("seed")
            if not _same_world(case[case["controller"] == a], case[case["controller"] == b]):
                worlds = [", ".join(sorted(map(str, case.loc[case["controller"] == c,
                                                                "world"].dropna().unique())))
                          for c in (a, b)]
                lines.append(f"{where}: {a} ran in {worlds[0]}, {b} in {worlds[1]}: different "
                             "traffic on every seed, not paired (NAME@WORLD runs a controller "
                             "in WORLD)")
            elif left.index.intersection(right.index).empty:
                lines.append(f"{where}: {a} and {b}: no seed that both ran ok "
                             f"({len(left)} and {len(right)} ok runs)")
    return tuple(lines)


def _same_world(left: pd.DataFrame, right: pd.DataFrame) -> bool:
    """Whether two controllers' runs share one traffic world (rows without a ``world``
    column, from older sweeps, are taken to)."""
    if "world" not in left.columns or "world" not in right.columns:
        return True
    return set(left["world"].dropna()) == set(right["world"].dropna())


def build_report(
    runs: pd.DataFrame,
    *,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
    n_resamples: int = DEFAULT_RESAMPLES,
) -> Report:
    """The report of a runs table (one row per job, as a sweep's ``runs.csv``).

    ``seed`` and ``n_resamples`` are those of the paired bootstrap.
    """
    runs = in_reading_order(runs)
    return Report(runs, summarize(runs), paired(runs, seed=seed, n_resamples=n_resamples),
                  kpi_columns(runs), grid_keys_of(runs), unpaired(runs))
