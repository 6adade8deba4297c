"""``summary.md``: the report's tables as markdown, with how the sweep was run.

Numbers are shown with three significant digits (``nan`` as ``–``); a rate as
``estimate [low, high]`` (95 % Wilson interval), a KPI as ``mean ± std, median [p5, p95]``, a
paired difference as ``mean [low, high]`` (95 % bootstrap interval).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from sumo_lc.report.frames import Report, main_kpis
from sumo_lc.report.tables import INDICATORS

MISSING = "–"
"""How a NaN (no value: no run, no finite value) is shown."""


def fmt(x: object, digits: int = 3) -> str:
    """A table cell: floats with ``digits`` significant digits, NaN as ``–``, others as str."""
    if isinstance(x, float | np.floating):
        if math.isnan(x):
            return MISSING
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return f"{x:.{digits}g}"
    return str(x)


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def rate_cell(row: pd.Series, prefix: str) -> str:
    """``rate [low, high]`` of the summary row's ``<prefix>_rate`` columns."""
    return (f"{fmt(row[f'{prefix}_rate'])} "
            f"[{fmt(row[f'{prefix}_rate_low'])}, {fmt(row[f'{prefix}_rate_high'])}]")


def kpi_cell(row: pd.Series, kpi: str) -> str:
    """``mean ± std, median [p5, p95]`` of the summary row's ``<kpi>_*`` columns, and
    ``(n = K)`` when the KPI has fewer values than ok runs (NaN: it did not apply, e.g. no
    lane change was made; infinite values are counted apart)."""
    std = row[f"{kpi}_std"]
    if std <= 1e-9 * max(1.0, abs(row[f"{kpi}_mean"])):  # float noise of equal values
        std = 0.0
    n = int(row[f"{kpi}_n"]) + int(row[f"{kpi}_n_inf"])
    count = f" (n = {n})" if n < int(row["n_ok"]) else ""
    return (f"{fmt(row[f'{kpi}_mean'])} ± {fmt(std)}, "
            f"{fmt(row[f'{kpi}_median'])} [{fmt(row[f'{kpi}_p5'])}, {fmt(row[f'{kpi}_p95'])}]"
            f"{count}")


def summary_markdown(
    report: Report,
    *,
    title: str = "Sweep report",
    description: Sequence[str] = (),
    command_lines: Sequence[str] = (),
    scenarios: Mapping[str, str] | None = None,
) -> str:
    """A readable ``summary.md``.

    Args:
        report: the tables.
        title: the first heading.
        description: paragraphs shown under the title (e.g. what the sweep covered).
        command_lines: the command lines that made the runs, shown verbatim.
        scenarios: resolved scenario name -> its TOML text, shown in collapsed blocks.
    """
    kpis = main_kpis(report)
    parts = [f"# {title}", ""]
    for paragraph in description:
        parts += [paragraph, ""]
    n_failed = int(report.summary["n_failed"].sum()) if not report.summary.empty else 0
    parts += [f"{len(report.runs)} runs, {n_failed} failed jobs (left out of rates and KPIs). "
              "Rates with 95 % Wilson intervals; KPIs as mean ± std and median [p5, p95].", ""]
    header = ["scenario", "grid point", "controller", "n ok", "collision rate",
              "completion rate", *kpis]
    rows = [[str(r["scenario"]), str(r["grid_id"]), str(r["controller"]),
             f"{r['n_ok']}/{r['n']}" + (" (seed-invariant)" if r.get("seed_invariant") else ""),
             rate_cell(r, "collision"), rate_cell(r, "completion"),
             *(kpi_cell(r, k) for k in kpis)]
            for _, r in report.summary.iterrows()]
    parts += ["## Per scenario, grid point and controller", "", md_table(header, rows), ""]
    if not report.paired.empty:
        shown = report.paired[report.paired["kpi"].isin([*INDICATORS, *kpis])]
        rows = [[str(r["scenario"]), str(r["grid_id"]),
                 f"{r['controller_a']} − {r['controller_b']}", str(r["kpi"]),
                 str(r["n_pairs"]),
                 f"{fmt(r['mean_diff'])} [{fmt(r['diff_low'])}, {fmt(r['diff_high'])}]"]
                for _, r in shown.iterrows()]
        parts += ["## Paired differences on the same seeds (mean, 95 % bootstrap interval)", "",
                  md_table(["scenario", "grid point", "a − b", "KPI", "pairs", "mean diff"],
                           rows), ""]
    if report.unpaired:
        parts += ["Missing pairs:", "", *(f"- {line}" for line in report.unpaired), ""]
    if command_lines:
        parts += ["## Commands", "", "```", *command_lines, "```", ""]
    if scenarios:
        parts += ["## Resolved scenarios", ""]
        for name, text in scenarios.items():
            parts += [f"<details><summary>{name}</summary>", "", "```toml", text.rstrip("\n"),
                      "```", "", "</details>", ""]
    return "\n".join(parts)
