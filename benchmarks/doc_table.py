"""Tables of measured numbers for the documentation, written by the script that measured them.

Every table of numbers in ``docs/`` comes from a run of a script in ``benchmarks/``; the script
calls :func:`write_table`, which writes ``docs/results/<name>.md`` headed by the exact command,
the date and the machine, so that a page can include the file and a stale figure is one rerun
away from fixed. Nothing in ``docs/results/`` is typed by hand.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

DOCS_RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table of ``rows`` (cells printed with ``str``)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(name: str, header: Sequence[str], rows: Sequence[Sequence[object]],
                *, notes: str = "", argv: Sequence[str] | None = None) -> Path:
    """Write ``docs/results/<name>.md``: the command that made it, the date, the table, notes.

    ``argv`` defaults to this process's command line (the script as run from the repository's
    root). Returns the file written; the table is printed too.
    """
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0])
    if script.is_absolute():
        try:
            script = script.relative_to(Path.cwd())
        except ValueError:
            script = Path(script.name)
    command = shlex.join(["python", str(script), *argv[1:]])
    table = markdown_table(header, rows)
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d")
    text = (f"<!-- Written by {command}; do not edit by hand. -->\n"
            f"Measured by `{command}` on {stamp} ({os.cpu_count()} cores, "
            f"Python {platform.python_version()}).\n\n{table}")
    if notes:
        text += f"\n{notes.strip()}\n"
    DOCS_RESULTS.mkdir(parents=True, exist_ok=True)
    path = DOCS_RESULTS / f"{name}.md"
    path.write_text(text, encoding="utf-8")
    print(table, end="")
    return path
