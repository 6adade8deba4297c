"""The runs table as the report reads it: its columns, its order, and the :class:`Report`.

A *runs* table has one row per sweep job: the key columns (:data:`GROUP_KEYS`, ``seed``), the
swept scenario keys (columns named ``section.key``), ``status`` (a
:class:`~sumo_lc.kpi.outcomes.RowStatus` value), ``outcome`` (an
:class:`~sumo_lc.kpi.outcomes.Outcome` value, empty for a failed job), bookkeeping
(:data:`NON_KPI_COLUMNS`) and every numeric KPI (``RunKpis`` fields, SI units in their names).

Shared by :mod:`sumo_lc.report.tables` (which computes the tables) and
:mod:`sumo_lc.report.plots` (which draws them); this module imports neither.
"""

from __future__ import annotations

import dataclasses

import pandas as pd

from sumo_lc.controllers.registry import controller_order
from sumo_lc.kpi.outcomes import RowStatus

CASE_KEYS = ("scenario", "grid_id")
"""A *case*: one scenario at one grid point."""
GROUP_KEYS = (*CASE_KEYS, "controller")
"""The summary's groups: scenario x grid point x controller."""
NON_KPI_COLUMNS = ("job_id", "seed", "status", "outcome", "error", "job_wall_time_s", "worker",
                   "finished_at_utc", "world", "collision_partner", "collision_check",
                   "outcome_detail")
"""Numeric or text columns that are keys or bookkeeping, never summarised as KPIs (a text
column empty in every row reads back as all-NaN floats: it is still no KPI)."""
MAIN_KPIS = ("min_ttc_leader_s", "max_abs_ay_r79_mps2", "lane_change_duration_s",
             "max_abs_lateral_jerk_r79_mps3", "min_ttc_target_lane_s")
"""``RunKpis`` fields that tables and plots show first, in this order. Comfort is shown as UN
R79 measures it (a_y low-passed at 0.5 Hz, jerk averaged over 500 ms): physical for every
controller, where the raw second difference of positions reads SUMO's lane-change jumps
(LC2013 moves the ego by whole lane widths, SL2015 by sublane steps) as 10-16 m/s^2."""
MACHINE_KPIS = ("wall_time_s",)
"""KPIs that measure the machine: never among the main KPIs shown by default."""


@dataclasses.dataclass(frozen=True)
class Report:
    """The tables of a report.

    Attributes:
        runs: the runs table, in reading order (:func:`in_reading_order`), one row per job.
        summary: one row per scenario x grid point x controller.
        paired: one row per scenario x grid point x controller pair x KPI.
        kpis: the numeric KPI columns summarised.
        grid_keys: the swept scenario keys (columns of ``runs``).
        unpaired: why a comparison is missing from ``paired``, one line each.
    """

    runs: pd.DataFrame
    summary: pd.DataFrame
    paired: pd.DataFrame
    kpis: tuple[str, ...]
    grid_keys: tuple[str, ...]
    unpaired: tuple[str, ...] = ()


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


def ok_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """The rows whose job produced a run (status ``ok``), whatever the run's outcome."""
    return runs[runs["status"] == RowStatus.OK]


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


def sort_groups(frame: pd.DataFrame, controller_col: str = "controller") -> pd.DataFrame:
    """A per-group table (summary, paired) sorted by scenario, grid values and controller."""
    order = {c: i for i, c in enumerate(controller_order(frame[controller_col].unique()))}
    frame = frame.assign(_c=frame[controller_col].map(order))
    keys = ["scenario", *grid_keys_of(frame), "grid_id", "_c"]
    return frame.sort_values(keys, kind="stable").drop(columns="_c").reset_index(drop=True)


def main_kpis(report: Report, limit: int = 3) -> tuple[str, ...]:
    """The KPIs tables and plots show first: :data:`MAIN_KPIS` present, then the others
    (machine measures aside), at most ``limit``."""
    found = tuple(k for k in MAIN_KPIS if k in report.kpis)
    others = tuple(k for k in report.kpis if k not in found and k not in MACHINE_KPIS)
    return (found + others)[:limit]
