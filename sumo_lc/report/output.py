"""Writing a report: ``summary.csv``, ``paired.csv``, ``summary.md``, ``plots/*.png`` and
``report.html``.

Only tables and text come in (:class:`~sumo_lc.report.frames.Report`, command lines,
scenario TOML texts): where they were read from is the caller's business (``sumo-lc report``
reads a sweep folder). Every file is written atomically (a temporary file in the same
folder, then ``os.replace``), so a report is never left half-written over an older one.

``report.html`` is one self-contained page: the summary table, the paired differences with
their intervals, every plot (embedded as a base64 PNG), the command lines and the resolved
scenarios; inline CSS, no script, nothing fetched from anywhere.
"""

from __future__ import annotations

import base64
import contextlib
import html
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from sumo_lc.kpi.labels import axis_label, doc, label
from sumo_lc.report.frames import Report, main_kpis
from sumo_lc.report.markdown import fmt, kpi_cell, rate_cell, summary_markdown
from sumo_lc.report.plots import write_plots
from sumo_lc.report.tables import INDICATORS

SUMMARY_CSV = "summary.csv"
PAIRED_CSV = "paired.csv"
SUMMARY_MD = "summary.md"
REPORT_HTML = "report.html"
PLOTS_DIR = "plots"
PLOT_CAPTIONS = {
    "collision_rate": "Collision rate per controller and case, with its 95 % Wilson interval.",
    "kpi_boxplots": "The main KPIs per controller and case: box p25-p75, whiskers 1.5 IQR, "
                    "every run a dot.",
    "min_ttc_cdf": "Empirical CDF of the minimum TTC to the leader (from 0; a run that never "
                   "closed in keeps its curve below 1).",
}
"""Captions of the report's figures by file stem (``kpi_vs_<key>`` get theirs from the key)."""
_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 78em; color: #222;
       line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
pre { background: #f6f6f6; padding: 0.75em; overflow-x: auto; font-size: 0.85em; }
details { margin: 0.3em 0; } summary { cursor: pointer; }
"""


def _write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temporary file, flush, ``os.replace``)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600: the report reads like any file
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def _table(header: Sequence[str], rows: Sequence[Sequence[str]],
           numeric: Sequence[bool] | None = None) -> str:
    numeric = numeric or [False] * len(header)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f'<td class="num">{html.escape(c)}</td>' if n
                         else f"<td>{html.escape(c)}</td>" for c, n in zip(r, numeric,
                                                                           strict=True))
        + "</tr>" for r in rows)
    return f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody>' \
           "</table></div>"


def _figure(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    stem = path.stem
    caption = PLOT_CAPTIONS.get(stem)
    if caption is None and stem.startswith("kpi_vs_"):
        caption = "The main KPIs (median, p5-p95) and the collision rate against a swept key."
    alt = html.escape(caption or stem)
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{alt}">'
            f"<figcaption>{html.escape(path.name)}: {html.escape(caption or '')}"
            "</figcaption></figure>")


def report_html(
    report: Report,
    *,
    title: str = "Sweep report",
    description: Sequence[str] = (),
    command_lines: Sequence[str] = (),
    scenarios: Mapping[str, str] | None = None,
    plot_files: Sequence[Path] = (),
) -> str:
    """The report as one self-contained HTML page (``plot_files``: PNGs to embed)."""
    kpis = main_kpis(report)
    parts = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             '<link rel="icon" href="data:,">',  # no favicon request
             f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style>", "</head>",
             "<body>", f"<h1>{html.escape(title)}</h1>"]
    parts += [f"<p>{html.escape(p)}</p>" for p in description]
    n_failed = int(report.summary["n_failed"].sum()) if not report.summary.empty else 0
    parts.append(f"<p>{len(report.runs)} runs, {n_failed} failed jobs (left out of rates and "
                 "KPIs). Rates with 95 % Wilson intervals; KPIs as mean ± std, median "
                 "[p5, p95].</p>")
    header = ["scenario", "grid point", "controller", "n ok", "collision rate [95 % CI]",
              "completion rate [95 % CI]", *(axis_label(k) for k in kpis)]
    rows = [[str(r["scenario"]), str(r["grid_id"]), str(r["controller"]),
             f"{r['n_ok']}/{r['n']}", rate_cell(r, "collision"), rate_cell(r, "completion"),
             *(kpi_cell(r, k) for k in kpis)] for _, r in report.summary.iterrows()]
    parts += ["<h2>Per scenario, grid point and controller</h2>",
              _table(header, rows, [False] * 3 + [True] * (len(header) - 3))]
    notes = [f"{label(k)}: {doc(k)}" for k in kpis if doc(k)]
    if notes:
        parts.append("<p>" + "; ".join(html.escape(n) for n in notes) + ".</p>")
    parts.append("<h2>Paired differences on the same seeds (mean, 95 % bootstrap interval)"
                 "</h2>")
    if report.unpaired:
        parts.append("<p>Missing pairs:</p><ul>" + "".join(
            f"<li>{html.escape(line)}</li>" for line in report.unpaired) + "</ul>")
    if report.paired.empty:
        parts.append("<p>No pairs.</p>")
    else:
        shown = report.paired[report.paired["kpi"].isin([*INDICATORS, *kpis])]
        rows = [[str(r["scenario"]), str(r["grid_id"]),
                 f"{r['controller_a']} − {r['controller_b']}",
                 str(r["kpi"]) if r["kpi"] in INDICATORS else axis_label(str(r["kpi"])),
                 str(r["n_pairs"]), fmt(r["mean_diff"]),
                 f"[{fmt(r['diff_low'])}, {fmt(r['diff_high'])}]"]
                for _, r in shown.iterrows()]
        parts.append(_table(["scenario", "grid point", "a − b", "KPI", "pairs",
                             "mean difference", "95 % interval"], rows,
                            [False] * 4 + [True] * 3))
    parts.append("<h2>Plots</h2>")
    if plot_files:
        parts += [_figure(p) for p in plot_files]
    else:
        parts.append("<p>No plots (drawn without them, or nothing to plot).</p>")
    if command_lines:
        parts += ["<h2>Commands</h2>",
                  f"<pre>{html.escape(chr(10).join(command_lines))}</pre>"]
    if scenarios:
        parts.append("<h2>Resolved scenarios</h2>")
        parts += [f"<details><summary>{html.escape(name)}</summary>"
                  f"<pre>{html.escape(text.rstrip())}</pre></details>"
                  for name, text in scenarios.items()]
    parts += ["</body>", "</html>"]
    return "\n".join(parts) + "\n"


def write_report(
    report: Report,
    out_dir: Path,
    *,
    title: str = "Sweep report",
    description: Sequence[str] = (),
    command_lines: Sequence[str] = (),
    scenarios: Mapping[str, str] | None = None,
    plots: bool = True,
) -> list[Path]:
    """Write the report's files into ``out_dir`` (created if needed); returns them.

    ``title``, ``description``, ``command_lines`` and ``scenarios`` (name -> TOML text) go
    into ``summary.md`` (see :func:`~sumo_lc.report.markdown.summary_markdown`) and
    ``report.html`` (:func:`report_html`); ``plots`` also draws the figures of
    :func:`~sumo_lc.report.plots.write_plots`, which the page embeds.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_write_text(out / SUMMARY_CSV, report.summary.to_csv(index=False)),
               _write_text(out / PAIRED_CSV, report.paired.to_csv(index=False))]
    markdown = summary_markdown(report, title=title, description=description,
                                command_lines=command_lines, scenarios=scenarios)
    written.append(_write_text(out / SUMMARY_MD, markdown + "\n"))
    figures = write_plots(report, main_kpis(report), out / PLOTS_DIR) if plots else []
    written += figures
    page = report_html(report, title=title, description=description,
                       command_lines=command_lines, scenarios=scenarios, plot_files=figures)
    written.append(_write_text(out / REPORT_HTML, page))
    return written
