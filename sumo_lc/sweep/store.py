"""The on-disk record of a sweep, written so that no finished job is ever lost.

Layout of a sweep folder (``results/sweeps/<name>/``)::

    sweep.json          the latest job spec (scenarios, seeds, controllers, grid, overrides)
    command.txt         every command line that ran in this folder, one per line, timestamped
    scenarios/*.toml    the resolved scenario of every scenario x grid point (seed not applied)
    rows/<job_id>.json  one file per finished job (ok or failed), the durable record
    runs.csv            all rows merged: rebuilt from rows/ at the end of a sweep and on report

Durability: each row file is written to a temporary file in ``rows/``, flushed and fsync'ed,
then moved over its final name with ``os.replace`` (atomic on POSIX) and the directory is
fsync'ed. A crash, a kill -9 or a Ctrl-C at any instant leaves either the whole row or no
row, never half of one, and rows never interleave (which an append-only CSV shared by
several writers cannot promise without locking, and whose columns would have to be known
before the first row). Only one process writes rows: the sweep's client. ``runs.csv`` is
derived data, rebuilt (atomically too) from ``rows/`` whenever it is needed.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import re
import shlex
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sumo_lc.kpi.outcomes import RowStatus
from sumo_lc.sweep.spec import BASE_GRID_ID, GridCase, SweepError, SweepPlan

ROWS_DIR = "rows"
SCENARIOS_DIR = "scenarios"
RUNS_CSV = "runs.csv"
SWEEP_JSON = "sweep.json"
COMMAND_TXT = "command.txt"
_LEADING = ("job_id", "scenario", "grid_id")
_AFTER_GRID = ("controller", "seed", "status", "outcome", "error")
_TRAILING = ("job_wall_time_s", "worker", "finished_at_utc")
_CSV_EXCLUDED = ("traceback",)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically and durably (temp file, fsync, os.replace)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def case_file_name(case: GridCase) -> str:
    """``<scenario>__<grid id, made file-safe>.toml``."""
    slug = re.sub(r"[^A-Za-z0-9._=-]+", "_", case.grid.grid_id)
    return f"{case.scenario_name}__{slug}.toml"


class SweepStore:
    """A sweep folder: its row files, resolved scenarios, spec and merged ``runs.csv``."""

    def __init__(self, root: Path) -> None:
        """Open (not create) the folder at ``root``; :meth:`prepare` creates it."""
        self.root = Path(root)

    @property
    def rows_dir(self) -> Path:
        """Folder of the per-job row files."""
        return self.root / ROWS_DIR

    @property
    def runs_csv(self) -> Path:
        """The merged table."""
        return self.root / RUNS_CSV

    def prepare(self, plan: SweepPlan, command: Sequence[str]) -> None:
        """Create the folder, write the resolved scenarios, the spec and the command line.

        On an existing folder, refuses (:class:`SweepError`) if a scenario x grid point
        resolves differently from the one already recorded: its old rows would not be
        comparable with new ones.
        """
        (self.root / SCENARIOS_DIR).mkdir(parents=True, exist_ok=True)
        self.rows_dir.mkdir(exist_ok=True)
        for case in plan.cases:
            path = self.root / SCENARIOS_DIR / case_file_name(case)
            text = case.scenario.to_toml() + "\n"
            if path.exists() and path.read_text(encoding="utf-8") != text:
                raise SweepError(
                    f"{path}: scenario {case.scenario_name} at grid point {case.grid.grid_id} "
                    "resolves differently from the one this sweep folder was made with; "
                    "use another --out (or remove the folder)")
            if not path.exists():
                atomic_write_text(path, text)
        spec = {**plan.spec.to_json(), "n_jobs": len(plan.jobs),
                "cases": [{"scenario": c.scenario_name, "grid_id": c.grid.grid_id,
                           "file": f"{SCENARIOS_DIR}/{case_file_name(c)}"} for c in plan.cases]}
        atomic_write_text(self.root / SWEEP_JSON, json.dumps(spec, indent=2) + "\n")
        stamp = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        with open(self.root / COMMAND_TXT, "a", encoding="utf-8") as f:
            f.write(f"{stamp}  {shlex.join(command)}\n")
            f.flush()
            os.fsync(f.fileno())

    def write_row(self, row: dict[str, Any]) -> None:
        """Durably record one finished job's row (replacing an older row of the same job)."""
        text = json.dumps(row, allow_nan=True, default=str)
        atomic_write_text(self.rows_dir / f"{row['job_id']}.json", text)

    def rows(self) -> list[dict[str, Any]]:
        """Every recorded row (temporary files of interrupted writes are ignored)."""
        if not self.rows_dir.is_dir():
            return []
        out = []
        for path in sorted(self.rows_dir.glob("*.json")):
            out.append(json.loads(path.read_text(encoding="utf-8")))
        return out

    def statuses_since(self, time_ns: int) -> dict[str, RowStatus]:
        """``job_id -> status`` of the rows written at or after ``time_ns`` (``time.time_ns``)."""
        if not self.rows_dir.is_dir():
            return {}
        out = {}
        for path in self.rows_dir.glob("*.json"):
            if path.stat().st_mtime_ns >= time_ns:
                out[path.stem] = RowStatus(json.loads(path.read_text(encoding="utf-8"))["status"])
        return out

    def statuses(self) -> dict[str, RowStatus]:
        """``job_id -> status`` of every recorded row."""
        return {row["job_id"]: RowStatus(row["status"]) for row in self.rows()}

    def merge(self) -> Path | None:
        """Rebuild ``runs.csv`` from the row files (atomically); ``None`` if there are none."""
        frame = rows_frame(self.rows())
        if frame.empty:
            return None
        atomic_write_text(self.runs_csv, frame.to_csv(index=False))
        return self.runs_csv

    def load_runs(self) -> pd.DataFrame:
        """The merged table, freshly rebuilt from ``rows/`` (or read from ``runs.csv`` alone)."""
        if self.rows_dir.is_dir():
            self.merge()
        if not self.runs_csv.is_file():
            raise SweepError(f"{self.root}: no runs.csv and no rows/: not a sweep folder, "
                             "or no job has finished yet")
        return pd.read_csv(self.runs_csv, keep_default_na=True)


def rows_frame(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """Rows as one table: key columns first, grid keys, KPIs, bookkeeping; sorted by key."""
    if not rows:
        return pd.DataFrame()
    frame = pd.DataFrame.from_records(list(rows))
    frame = frame.drop(columns=[c for c in _CSV_EXCLUDED if c in frame.columns])
    grid_keys = sorted({k for row in rows for k in _grid_keys(row)})
    fixed = [*_LEADING, *grid_keys, *_AFTER_GRID]
    rest = [c for c in frame.columns if c not in fixed and c not in _TRAILING]
    order = [c for c in (*fixed, *rest, *_TRAILING) if c in frame.columns]
    frame = frame[order].sort_values(["scenario", "grid_id", "controller", "seed"],
                                     kind="stable")
    return frame.reset_index(drop=True)


def _grid_keys(row: dict[str, Any]) -> list[str]:
    grid_id = row.get("grid_id", "")
    if not isinstance(grid_id, str) or grid_id == BASE_GRID_ID:
        return []
    return [part.partition("=")[0] for part in grid_id.split(";")]

