"""Writing a report: ``summary.csv``, ``paired.csv``, ``summary.md`` and ``plots/*.png``.

Only tables and text come in (:class:`~sumo_lc.report.frames.Report`, command lines,
scenario TOML texts): where they were read from is the caller's business (``sumo-lc report``
reads a sweep folder). Every file is written atomically (a temporary file in the same
folder, then ``os.replace``), so a report is never left half-written over an older one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from sumo_lc.report.frames import Report, main_kpis
from sumo_lc.report.markdown import summary_markdown
from sumo_lc.report.plots import write_plots

SUMMARY_CSV = "summary.csv"
PAIRED_CSV = "paired.csv"
SUMMARY_MD = "summary.md"
PLOTS_DIR = "plots"


def _write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temporary file, flush, ``os.replace``)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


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
    into ``summary.md`` (see :func:`~sumo_lc.report.markdown.summary_markdown`); ``plots``
    also draws the figures of :func:`~sumo_lc.report.plots.write_plots`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_write_text(out / SUMMARY_CSV, report.summary.to_csv(index=False)),
               _write_text(out / PAIRED_CSV, report.paired.to_csv(index=False))]
    markdown = summary_markdown(report, title=title, description=description,
                                command_lines=command_lines, scenarios=scenarios)
    written.append(_write_text(out / SUMMARY_MD, markdown + "\n"))
    if plots:
        written += write_plots(report, main_kpis(report), out / PLOTS_DIR)
    return written
