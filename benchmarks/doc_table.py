"""Tables of measured numbers for the documentation, written by the script that measured them.

Every table of numbers in ``docs/`` comes from a run of a script in ``benchmarks/``; the script
calls :func:`write_table`, which writes ``docs/results/<name>.md`` headed by the exact command,
the date and the machine, so that a page can include the file and a stale figure is one rerun
away from fixed. Nothing in ``docs/results/`` is typed by hand.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
import platform
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

DOCS_RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table of ``rows`` (cells printed with ``str``)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def load_average() -> str:
    """The machine's load averages over 1, 5 and 15 min, as text ('' where unknown)."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return ""
    return f"{one:.1f} / {five:.1f} / {fifteen:.1f}"


def options_note(parser: argparse.ArgumentParser, args: argparse.Namespace) -> str:
    """One sentence naming the options given other than their defaults ('' when none).

    A table measured with a benchmark's smaller options says so in its notes.
    """
    changed = []
    for action in parser._actions:
        if (action.dest == "help" or not action.option_strings
                or action.help is argparse.SUPPRESS):
            continue
        value = getattr(args, action.dest, action.default)
        if value != action.default:
            changed.append(f"`{action.option_strings[0]} {_plain(value)}` "
                           f"(default {_plain(action.default)})")
    if not changed:
        return ""
    return "Measured with options other than the defaults: " + ", ".join(changed) + "."


def number(value: float | None, digits: int = 2) -> str:
    """A table cell of ``value`` with ``digits`` decimals ('-': none, or not finite)."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def outcome_counts(outcomes: pd.Series, shown: Sequence[str]) -> str:
    """A table cell counting the outcomes not in ``shown`` (their own columns), most
    frequent first ('-': none)."""
    others = outcomes[~outcomes.isin(list(shown))]
    return ", ".join(f"{k} {v}" for k, v in others.value_counts().items()) or "-"


def _plain(value: object) -> str:
    if isinstance(value, list | tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def write_table(name: str, header: Sequence[str], rows: Sequence[Sequence[object]],
                *, notes: str = "", argv: Sequence[str] | None = None) -> Path:
    """Write ``docs/results/<name>.md``: the command that made it, the date, the table, notes.

    ``argv`` defaults to this process's command line (the script as run from the repository's
    root). The header also gives the machine's load averages when the table was written (the
    machine may be shared: a loaded machine measures slower). Returns the file written; the
    table is printed too.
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
    load = load_average()
    load_text = f", load average {load} (1 / 5 / 15 min) when written" if load else ""
    text = (f"<!-- Written by {command}; do not edit by hand. -->\n"
            f"Measured by `{command}` on {stamp} ({os.cpu_count()} cores, "
            f"Python {platform.python_version()}{load_text}).\n\n{table}")
    if notes:
        text += f"\n{notes.strip()}\n"
    DOCS_RESULTS.mkdir(parents=True, exist_ok=True)
    path = DOCS_RESULTS / f"{name}.md"
    path.write_text(text, encoding="utf-8")
    print(table, end="")
    return path
