"""The on-disk record of a sweep, written so that no finished job is ever lost.

Layout of a sweep folder (``results/sweeps/<name>/``)::

    sweep.json          the latest job spec (scenarios, seeds, controllers, grid, overrides)
    command.txt         every command line that ran in this folder, one per line, timestamped
    scenarios/*.toml    the resolved scenario of every scenario x grid point (seed not applied)
    rows/<job_id>.json  one file per finished job (ok or failed), the durable record
    rows/<job_id>.json.corrupt   a row file found damaged, set aside (its job counts as missing)
    runs.csv            all rows merged: rebuilt from rows/ at the end of a sweep and on report
    sweep.lock          held (``flock``) by the sweep running in the folder: pid, host, start

Durability: each row file is written to a temporary file in ``rows/``, flushed and fsync'ed,
then moved over its final name with ``os.replace`` (atomic on POSIX) and the directory is
fsync'ed. A crash, a kill -9 or a Ctrl-C at any instant leaves either the whole row or no
row, never half of one, and rows never interleave (which an append-only CSV shared by
several writers cannot promise without locking, and whose columns would have to be known
before the first row). Only one process writes rows: the sweep's client. ``runs.csv`` is
derived data, rebuilt (atomically too) from ``rows/`` whenever it is needed.

A row file that is not a JSON object naming its own job and a valid status (truncated by a
crash of the disk or the machine, or edited by hand) is never trusted and never deleted: it is
renamed to ``<job_id>.json.corrupt``, reported once in one line, and its job counts as missing,
so that the next sweep runs it again. A full disk or a folder that cannot be written ends with
one :class:`SweepStorageError` naming the file and the cause; the rows written before stay.

One sweep at a time per folder: :meth:`SweepStore.locked` holds an exclusive ``flock`` on
``sweep.lock`` while a sweep runs (the kernel drops it when the process ends, however it
ends); a second sweep is refused with :class:`SweepLockedError` naming the holder.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import fcntl
import io
import itertools
import json
import os
import re
import shlex
import socket
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

import pandas as pd

from sumo_lc.controllers.registry import resolve
from sumo_lc.errors import SumoLcError
from sumo_lc.kpi.outcomes import RowStatus
from sumo_lc.kpi.run import RunKpis
from sumo_lc.sweep.spec import BASE_GRID_ID, GridCase, SweepError, SweepPlan

ROWS_DIR = "rows"
SCENARIOS_DIR = "scenarios"
RUNS_CSV = "runs.csv"
SWEEP_JSON = "sweep.json"
COMMAND_TXT = "command.txt"
LOCK_FILE = "sweep.lock"
ROW_SUFFIX = ".json"
CORRUPT_SUFFIX = ".corrupt"
_STATUSES = frozenset(s.value for s in RowStatus)
_LEADING = ("job_id", "scenario", "grid_id")
_AFTER_GRID = ("controller", "seed", "status", "outcome", "error")
_TRAILING = ("job_wall_time_s", "worker", "finished_at_utc")
_CSV_EXCLUDED = ("traceback",)
MERGE_CHUNK_ROWS = 5000
"""Rows read into one DataFrame at a time when merging: the dicts of the rows (about 3 KB
each) never exist all at once, only the table's columns (a few hundred bytes a row)."""


class SweepStorageError(SumoLcError):
    """The sweep folder cannot be written or read (disk full, read-only, removed): one line
    naming the file and the cause. Rows written before it stay; rerunning resumes. Exit 1."""

    exit_code = 1


class SweepLockedError(SweepError):
    """Another sweep holds the folder's lock (it is running in the same folder)."""


@dataclasses.dataclass(frozen=True)
class CorruptRow:
    """A damaged row file found in ``rows/`` and set aside.

    Attributes:
        path: the row file as found (``rows/<job_id>.json``).
        reason: what is wrong with it, e.g. ``'not valid JSON (Expecting value, line 1)'``.
        moved_to: where it was renamed to, ``None`` if the folder could not be written.
    """

    path: Path
    reason: str
    moved_to: Path | None

    def message(self) -> str:
        """One line for the user."""
        where = (f"set aside as {self.moved_to.name}" if self.moved_to is not None
                 else "left in place (the folder cannot be written), skipped")
        return f"{self.path}: corrupt row file, {self.reason}; {where}; its job counts as missing"


def warn_on_stderr(corrupt: CorruptRow) -> None:
    """The default report of a corrupt row: one ``sumo-lc: warning:`` line on stderr."""
    print(f"sumo-lc: warning: {corrupt.message()}", file=sys.stderr, flush=True)


def _os_error(err: OSError, what: str, path: Path) -> SweepStorageError:
    """``err`` as one line: ``<file>: cannot <what>: <cause>`` (the file the error names, else
    ``path``)."""
    where = err.filename if isinstance(err.filename, str) and err.filename else path
    return SweepStorageError(f"{where}: cannot {what}: {err.strerror or err}; the rows written "
                             "so far are kept, rerun the same command to resume")


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def file_mode() -> int:
    """The mode a new file gets under the process's umask (0644 under umask 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically and durably (temp file, fsync, os.replace)."""
    atomic_write(path, lambda f: f.write(text))


def atomic_write(path: Path, write: Callable[[TextIO], object]) -> None:
    """Atomically and durably replace ``path`` with what ``write`` writes into the text file
    it is given (temp file in the same folder, fsync, os.replace, fsync of the folder): a
    large table is written as it is formatted, never held as one string."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, file_mode())  # mkstemp makes 0600: a sweep's files read like any other
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def case_file_name(case: GridCase, controller: str) -> str:
    """``<scenario>__<grid id>__<controller>.toml``, made file-safe."""
    slug = re.sub(r"[^A-Za-z0-9._=-]+", "_", f"{case.grid.grid_id}__{controller}")
    return f"{case.scenario_name}__{slug}.toml"


class SweepStore:
    """A sweep folder: its row files, resolved scenarios, spec and merged ``runs.csv``."""

    def __init__(self, root: Path,
                 on_corrupt: Callable[[CorruptRow], None] = warn_on_stderr) -> None:
        """Open (not create) the folder at ``root``; :meth:`prepare` creates it.

        ``on_corrupt`` is called once for every damaged row file set aside (default: one
        warning line on stderr).
        """
        self.root = Path(root)
        self.on_corrupt = on_corrupt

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
        comparable with new ones. A folder that cannot be written raises
        :class:`SweepStorageError`.
        """
        try:
            self._prepare(plan, command)
        except OSError as err:
            raise _os_error(err, "write the sweep folder", self.root) from None

    def _prepare(self, plan: SweepPlan, command: Sequence[str]) -> None:
        (self.root / SCENARIOS_DIR).mkdir(parents=True, exist_ok=True)
        self.rows_dir.mkdir(exist_ok=True)
        for case, controller in itertools.product(plan.cases, plan.spec.controllers):
            path = self.root / SCENARIOS_DIR / case_file_name(case, controller)
            # what the runs of this case and controller ran: resolved as run_scenario does
            text = resolve(case.scenario, controller)[1].to_toml() + "\n"
            if path.exists() and _read_or_empty(path) != text:
                raise SweepError(
                    f"{path}: scenario {case.scenario_name} at grid point {case.grid.grid_id} "
                    "resolves differently from the one this sweep folder was made with; "
                    "use another --out (or remove the folder)")
            if not path.exists():
                atomic_write_text(path, text)
        spec = {**plan.spec.to_json(), "n_jobs": len(plan.jobs),
                "cases": [{"scenario": c.scenario_name, "grid_id": c.grid.grid_id,
                           "files": {k: f"{SCENARIOS_DIR}/{case_file_name(c, k)}"
                                     for k in plan.spec.controllers}} for c in plan.cases]}
        atomic_write_text(self.root / SWEEP_JSON, json.dumps(spec, indent=2) + "\n")
        stamp = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        with open(self.root / COMMAND_TXT, "a", encoding="utf-8") as f:
            f.write(f"{stamp}  {shlex.join(command)}\n")
            f.flush()
            os.fsync(f.fileno())

    @contextlib.contextmanager
    def locked(self, command: Sequence[str]) -> Iterator[None]:
        """Hold the folder's lock (``flock`` on ``sweep.lock``) while the block runs.

        The lock file records this process (pid, host, start time, command) for whoever finds
        it held; the kernel releases the lock when the process ends, also by ``kill -9``, so a
        stale file never blocks. The folder must exist. Raises :class:`SweepLockedError` if
        another process holds it, :class:`SweepStorageError` if it cannot be created.
        """
        path = self.root / LOCK_FILE
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as err:
            raise _os_error(err, "create the sweep's lock file", path) from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise SweepLockedError(
                    f"{self.root}: another sweep is running in this folder "
                    f"({_holder(fd)}); wait for it to end or use another --out") from None
            info = {"pid": os.getpid(), "host": socket.gethostname(),
                    "started_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                    "command": shlex.join(command)}
            with contextlib.suppress(OSError):  # the record is for people; the lock is held
                os.ftruncate(fd, 0)
                os.pwrite(fd, (json.dumps(info) + "\n").encode("utf-8"), 0)
            yield
        finally:
            os.close(fd)  # releases the lock

    def running(self) -> bool:
        """Whether a sweep holds this folder's lock now (is writing rows into it)."""
        try:
            fd = os.open(self.root / LOCK_FILE, os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        except OSError:
            return False
        finally:
            os.close(fd)
        return False

    def write_row(self, row: dict[str, Any]) -> None:
        """Durably record one finished job's row (replacing an older row of the same job).

        Raises :class:`SweepStorageError` (disk full...): the row is then not written, not
        half-written, and every earlier row stays.
        """
        text = json.dumps(row, allow_nan=True, default=str)
        try:
            atomic_write_text(self.row_path(row["job_id"]), text)
        except OSError as err:
            raise _os_error(err, "write the row", self.row_path(row["job_id"])) from None

    def row_path(self, job_id: str) -> Path:
        """The row file of a job: ``rows/<job_id>.json``."""
        return self.rows_dir / f"{job_id}{ROW_SUFFIX}"

    def read_row(self, path: Path) -> dict[str, Any] | None:
        """The row in ``path``; ``None`` if there is none, or if it is damaged (then it is set
        aside as ``<name>.corrupt`` and reported through ``on_corrupt``)."""
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as err:
            raise _os_error(err, "read the row", path) from None
        row, reason = _parse_row(data, path.name.removesuffix(ROW_SUFFIX))
        if row is not None:
            return row
        self.on_corrupt(CorruptRow(path, reason, self._set_aside(path)))
        return None

    def status_of(self, job_id: str) -> RowStatus | None:
        """The status of a job's row, ``None`` if it has none (or only a damaged one)."""
        row = self.read_row(self.row_path(job_id))
        return None if row is None else RowStatus(row["status"])

    def has_rows(self) -> bool:
        """Whether ``rows/`` holds any row file (without listing them all)."""
        if not self.rows_dir.is_dir():
            return False
        with os.scandir(self.rows_dir) as entries:
            return any(e.name.endswith(ROW_SUFFIX) and not e.name.startswith(".")
                       for e in entries)

    def _set_aside(self, path: Path) -> Path | None:
        """Rename a damaged row file to ``<name>.corrupt`` (``.corrupt.2``... if taken)."""
        target = path.with_name(path.name + CORRUPT_SUFFIX)
        n = 1
        while target.exists():
            n += 1
            target = path.with_name(f"{path.name}{CORRUPT_SUFFIX}.{n}")
        try:
            os.rename(path, target)
        except OSError:
            return None
        return target

    def rows(self) -> list[dict[str, Any]]:
        """Every recorded row (temporary files of interrupted writes are ignored, damaged
        row files set aside)."""
        if not self.rows_dir.is_dir():
            return []
        out = []
        for path in sorted(self.rows_dir.glob(f"*{ROW_SUFFIX}")):
            row = self.read_row(path)
            if row is not None:
                out.append(row)
        return out

    def row_chunks(self, size: int = MERGE_CHUNK_ROWS) -> Iterator[list[dict[str, Any]]]:
        """Every recorded row, ``size`` at a time, in no particular order (damaged row files
        are set aside)."""
        if not self.rows_dir.is_dir():
            return
        chunk: list[dict[str, Any]] = []
        with os.scandir(self.rows_dir) as entries:
            for entry in entries:
                if not entry.name.endswith(ROW_SUFFIX) or entry.name.startswith("."):
                    continue
                row = self.read_row(Path(entry.path))
                if row is not None:
                    chunk.append(row)
                if len(chunk) >= size:
                    yield chunk
                    chunk = []
        if chunk:
            yield chunk

    def statuses(self) -> dict[str, RowStatus]:
        """``job_id -> status`` of every recorded row (small sweeps and tests: it holds them
        all; :func:`~sumo_lc.sweep.runner.pending_jobs` looks job by job)."""
        return {row["job_id"]: RowStatus(row["status"]) for row in self.rows()}

    def clock_ns(self) -> int:
        """The file system's clock now [ns], as the mtime it gives a file touched now.

        Rows written later have an mtime at or after it. ``time.time_ns()`` does not promise
        that: the kernel stamps files with a coarser clock that may lag it by a tick.
        """
        try:
            os.utime(self.rows_dir)
            return self.rows_dir.stat().st_mtime_ns
        except OSError as err:
            raise _os_error(err, "use the rows folder", self.rows_dir) from None

    def merge(self) -> Path | None:
        """Rebuild ``runs.csv`` from the row files (atomically); ``None`` if there are none.

        Raises :class:`SweepStorageError` if it cannot be written (the old ``runs.csv``, if
        any, and every row file stay as they were).
        """
        frame = frame_of_chunks(self.row_chunks())
        if frame.empty:
            return None
        try:
            atomic_write(self.runs_csv, lambda f: frame.to_csv(f, index=False))
        except OSError as err:
            raise _os_error(err, "write the merged table", self.runs_csv) from None
        return self.runs_csv

    def load_runs(self) -> pd.DataFrame:
        """The merged table, freshly rebuilt from ``rows/`` (or read from ``runs.csv`` alone).

        In a folder that cannot be written (read-only), the table is built from the rows in
        memory without rewriting ``runs.csv``.
        """
        if self.rows_dir.is_dir():
            if not os.access(self.root, os.W_OK):
                frame = frame_of_chunks(self.row_chunks())
                if not frame.empty:  # the same table runs.csv would hold, read back alike
                    return pd.read_csv(io.StringIO(frame.to_csv(index=False)),
                                       keep_default_na=True)
            else:
                self.merge()
        if not self.runs_csv.is_file():
            raise SweepError(f"{self.root}: no runs.csv and no rows/: not a sweep folder, "
                             "or no job has finished yet")
        try:
            return pd.read_csv(self.runs_csv, keep_default_na=True)
        except (OSError, UnicodeDecodeError, pd.errors.ParserError) as err:
            raise SweepError(f"{self.runs_csv}: cannot read: {err}") from None


def _read_or_empty(path: Path) -> str:
    """A recorded scenario's text; ``''`` if it is not UTF-8 (damaged: never equal to one)."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return ""


def _holder(fd: int) -> str:
    """Who holds the lock, from the lock file's record (``'unknown'`` if unreadable)."""
    try:
        info = json.loads(os.pread(fd, 64 * 1024, 0) or b"null")
        return (f"pid {info['pid']} on {info['host']}, started {info['started_utc']}: "
                f"{info['command']}")
    except (OSError, ValueError, TypeError, KeyError):
        return "holder unknown"


def _parse_row(data: bytes, job_id: str) -> tuple[dict[str, Any] | None, str]:
    """``(row, '')`` if ``data`` is a row of ``job_id``, else ``(None, what is wrong)``."""
    try:
        row = json.loads(data)
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    except json.JSONDecodeError as err:
        return None, f"not valid JSON ({err.msg} at line {err.lineno} column {err.colno})"
    if not isinstance(row, dict):
        return None, f"holds a JSON {type(row).__name__}, not a row object"
    if row.get("job_id") != job_id:
        return None, f"its job_id is {row.get('job_id')!r}, not the file's {job_id!r}"
    status = row.get("status")
    if not isinstance(status, str) or status not in _STATUSES:
        return None, (f"its status is {status!r}, not one of "
                      f"{', '.join(sorted(_STATUSES))}")
    for key in _NUMERIC_KPIS.intersection(row):
        value = row[key]
        if value is not None and (isinstance(value, bool)
                                  or not isinstance(value, int | float)):
            return None, f"its {key} is {value!r}, not a number"
    return row, ""


_NUMERIC_KPIS = frozenset(f.name for f in dataclasses.fields(RunKpis)
                          if f.type in ("float", "int"))
"""The numeric KPI columns of a row: a row file holding anything else there is damaged."""


def rows_frame(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """Rows as one table: key columns first, grid keys, KPIs, bookkeeping; sorted by key."""
    return frame_of_chunks([list(rows)] if rows else [])


def frame_of_chunks(chunks: Iterable[list[dict[str, Any]]]) -> pd.DataFrame:
    """:func:`rows_frame` of rows given a chunk at a time (each chunk becomes columns before
    the next is read); the columns are the union, in order of first appearance."""
    frames = []
    for chunk in chunks:
        part = pd.DataFrame.from_records(chunk)
        frames.append(part.drop(columns=[c for c in _CSV_EXCLUDED if c in part.columns]))
    if not frames:
        return pd.DataFrame()
    if len(frames) == 1:
        frame = frames[0]
    else:
        with warnings.catch_warnings():  # all-NA columns of a chunk: the union is intended
            warnings.simplefilter("ignore", FutureWarning)
            frame = pd.concat(frames, ignore_index=True, sort=False)
    del frames
    grid_ids = frame["grid_id"].dropna().unique() if "grid_id" in frame.columns else []
    grid_keys = sorted({k for grid_id in grid_ids for k in _grid_keys({"grid_id": grid_id})})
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

