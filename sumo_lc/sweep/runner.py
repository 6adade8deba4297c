"""Running a sweep: execute one job in a worker, run the pending jobs on an executor.

:func:`run_sweep` runs the jobs of a :class:`~sumo_lc.sweep.spec.SweepPlan` that are not done
yet on an :class:`Executor` and writes each finished row durably to a
:class:`~sumo_lc.sweep.store.SweepStore` as soon as it arrives. A job that raises, or whose
worker process dies, becomes a ``failed`` row with its error text; the sweep goes on.

Memory does not grow with the sweep: the plan's jobs are computed from their index
(:class:`~sumo_lc.sweep.spec.JobGrid`), :func:`pending_jobs` looks at the row files job by
job and keeps one byte per job, and the executors pull jobs one at a time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import os
import re
import socket
import sys
import time
import traceback
from collections.abc import Generator, Iterable, Iterator, Sequence
from typing import Any, Protocol

from tqdm import tqdm

from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.kpi.outcomes import RowStatus
from sumo_lc.sweep.spec import SEED_KEY, Job, SweepPlan
from sumo_lc.sweep.store import SweepStorageError, SweepStore


@dataclasses.dataclass(frozen=True)
class JobResult:
    """What a worker sends back for one job (the job itself stays with the caller).

    Attributes:
        job_id: the :attr:`Job.job_id` it answers.
        status: :attr:`RowStatus.OK` (the run finished, whatever its outcome) or
            :attr:`RowStatus.FAILED` (the job raised, or its worker died).
        kpis: ``RunResult.kpi_row()`` (the flat KPI row, the CSV boundary); empty if failed.
        error: ``'Type: message'`` of a failed job, else ``''``.
        traceback: the failed job's traceback (kept in the row file, not in runs.csv).
        job_wall_time_s: wall time of the job inside the worker [s].
        worker: ``host:pid`` of the worker process.
    """

    job_id: str
    status: RowStatus
    kpis: dict[str, Any]
    error: str = ""
    traceback: str = ""
    job_wall_time_s: float = 0.0
    worker: str = ""

    def to_row(self, job: Job) -> dict[str, Any]:
        """The full row: job keys, status, outcome, KPIs, bookkeeping."""
        if job.job_id != self.job_id:
            raise ValueError(f"result {self.job_id} does not belong to job {job.job_id}")
        keys = job.key_row()
        kpis = {k: v for k, v in self.kpis.items() if k not in keys}
        return {**keys, "status": self.status, "outcome": kpis.pop("outcome", ""),
                "error": self.error, **kpis, "job_wall_time_s": self.job_wall_time_s,
                "worker": self.worker,
                "finished_at_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                "traceback": self.traceback}


def worker_name() -> str:
    """``host:pid`` of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


def failed_result(job: Job, error: str, job_wall_time_s: float = 0.0,
                  worker: str = "") -> JobResult:
    """A ``failed`` result for a job that never reported (its worker died, it was lost)."""
    return JobResult(job.job_id, RowStatus.FAILED, {}, error=error,
                     job_wall_time_s=job_wall_time_s, worker=worker)


def execute_job(job: Job, cache: ControllerCache) -> JobResult:
    """Run one job in this process; any exception becomes a ``failed`` result."""
    start = time.perf_counter()
    try:
        scenario = job.scenario.with_overrides({SEED_KEY: job.seed})
        result = run_scenario(scenario, controller=job.controller, out_dir=None, cache=cache)
        kpis = dict(result.kpi_row())
    except Exception as err:  # a failed job is a row, never the end of the sweep
        return JobResult(job.job_id, RowStatus.FAILED, {},
                         error=f"{type(err).__name__}: {err}",
                         traceback=traceback.format_exc(),
                         job_wall_time_s=time.perf_counter() - start, worker=worker_name())
    return JobResult(job.job_id, RowStatus.OK, kpis,
                     job_wall_time_s=time.perf_counter() - start, worker=worker_name())


class Executor(Protocol):
    """Runs jobs somewhere and yields their results as they complete.

    ``jobs`` is consumed lazily, a job when a worker is free (it may be a
    :class:`PendingJobs` of a million jobs; ``len(jobs)`` works on it). Closing the returned
    iterator (normally, or on KeyboardInterrupt) stops every worker and drops the jobs not
    yet finished.
    """

    def run(self, jobs: Iterable[Job]) -> Generator[JobResult, None, None]:
        """Results of ``jobs``, in completion order."""
        ...


@dataclasses.dataclass(frozen=True)
class SweepOutcome:
    """How a :func:`run_sweep` call ended.

    Attributes:
        total: jobs in the plan.
        skipped: jobs already done before this call (not rerun).
        ran: jobs finished in this call (ok or failed).
        failed: of those, how many failed.
        interrupted: whether Ctrl-C / SIGINT stopped the sweep early.
        wall_time_s: wall time of this call [s].
        failed_kept: of the ``skipped``, how many have a ``failed`` row (not rerun without
            ``retry_failed``).
        storage_error: why rows could not be written (disk full...), ``''`` if they could;
            the sweep stopped there and every row written before is kept.
    """

    total: int
    skipped: int
    ran: int
    failed: int
    interrupted: bool
    wall_time_s: float
    failed_kept: int = 0
    storage_error: str = ""

    @property
    def missing(self) -> int:
        """Jobs neither done before nor finished now."""
        return self.total - self.skipped - self.ran

    @property
    def failed_rows(self) -> int:
        """Rows of the plan that say ``failed`` after this call (kept ones and new ones)."""
        return self.failed_kept + self.failed


_MISSING = 1
"""Mark of a pending job without a row."""
_RETRY = 2
"""Mark of a pending job whose ``failed`` row is rerun (``retry_failed``)."""
_PENDING_MARK = re.compile(bytes([ord("["), _MISSING, _RETRY, ord("]")]))


@dataclasses.dataclass(frozen=True, eq=False)
class PendingJobs(Iterable[Job]):
    """The jobs of a plan still to run, one byte per plan job (1 MB per million jobs).

    Attributes:
        jobs: the plan's jobs.
        marks: for each of them, 0 (done, not rerun), :data:`_MISSING` or :data:`_RETRY`.
        count: how many are pending.
        failed_kept: done jobs whose row says ``failed`` (kept, not rerun).
    """

    jobs: Sequence[Job]
    marks: bytes
    count: int
    failed_kept: int

    def __len__(self) -> int:
        return self.count

    def indices(self) -> Iterator[int]:
        """Plan indices of the pending jobs, in plan order."""
        return (m.start() for m in _PENDING_MARK.finditer(self.marks))

    def __iter__(self) -> Iterator[Job]:
        jobs = self.jobs
        return (jobs[i] for i in self.indices())


def pending_jobs(plan: SweepPlan, store: SweepStore, retry_failed: bool) -> PendingJobs:
    """The plan's jobs without a row in ``store`` (or whose row failed, with ``retry_failed``).

    Looks job by job (a damaged row file is set aside and its job counted as missing); a
    folder without any row file costs no look-up at all.
    """
    n = len(plan.jobs)
    if not store.has_rows():
        return PendingJobs(plan.jobs, bytes([_MISSING]) * n, n, 0)
    marks = bytearray(n)
    count = failed_kept = 0
    for i, job in enumerate(plan.jobs):
        status = store.status_of(job.job_id)
        if status is None:
            marks[i] = _MISSING
            count += 1
        elif status != RowStatus.OK:
            if retry_failed:
                marks[i] = _RETRY
                count += 1
            else:
                failed_kept += 1
    return PendingJobs(plan.jobs, bytes(marks), count, failed_kept)


def run_sweep(
    plan: SweepPlan,
    executor: Executor,
    store: SweepStore,
    *,
    retry_failed: bool = False,
    progress: bool | None = None,
) -> SweepOutcome:
    """Run the plan's pending jobs, writing each row durably as it arrives; merge at the end.

    ``progress``: show a tqdm bar (done/total, failures, runs/s, ETA); ``None`` = only when
    stderr is a terminal. KeyboardInterrupt stops the executor, merges the finished rows and
    returns with ``interrupted=True``. A row that cannot be written (disk full) stops the
    executor too and returns with ``storage_error`` set; every row written before is kept.
    """
    start = time.perf_counter()
    todo = pending_jobs(plan, store, retry_failed)
    started_ns = store.clock_ns() if len(todo) else 0
    skipped = len(plan.jobs) - len(todo)
    failed = 0
    interrupted = False
    storage_error = ""
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=len(plan.jobs), initial=skipped, unit="run", disable=not show,
               dynamic_ncols=True, smoothing=0.1)
    try:
        if len(todo):
            feed = _Dispatched(todo)
            with contextlib.closing(executor.run(feed)) as results:
                for result in results:
                    store.write_row(result.to_row(feed.answered(result.job_id)))
                    failed += result.status != RowStatus.OK
                    bar.update(1)
                    bar.set_postfix(failed=failed, refresh=False)
    except KeyboardInterrupt:
        interrupted = True
    except SweepStorageError as err:
        storage_error = str(err)
    finally:
        bar.close()
        try:
            store.merge()
        except SweepStorageError as err:
            storage_error = storage_error or str(err)
    # Count from the disk, not from the loop: an interrupt between a row's durable write
    # and the loop's bookkeeping must not make the summary disagree with the folder.
    ran, failed = _count_written(todo, store, started_ns)
    return SweepOutcome(len(plan.jobs), skipped, ran, failed, interrupted,
                        time.perf_counter() - start, todo.failed_kept, storage_error)


class _Dispatched(Iterable[Job]):
    """The pending jobs as handed to an executor, remembering the ones it has taken and not
    answered yet (a handful: one per worker), so that a result finds its job without a table
    of every job."""

    def __init__(self, todo: PendingJobs) -> None:
        self._todo = todo
        self._taken: dict[str, Job] = {}

    def __len__(self) -> int:
        return len(self._todo)

    def __iter__(self) -> Iterator[Job]:
        for job in self._todo:
            self._taken[job.job_id] = job
            yield job

    def answered(self, job_id: str) -> Job:
        """The job a result answers (forgotten from now on)."""
        try:
            return self._taken.pop(job_id)
        except KeyError:
            raise ValueError(f"result {job_id} answers no job handed out") from None


def _count_written(todo: PendingJobs, store: SweepStore, started_ns: int) -> tuple[int, int]:
    """(rows written by this call, of which failed) among the pending jobs: a missing job
    ran if it has a row now, a retried one if its row is newer than ``started_ns``."""
    ran = failed = 0
    for i in todo.indices():
        job = todo.jobs[i]
        path = store.row_path(job.job_id)
        if todo.marks[i] == _RETRY:
            try:
                if path.stat().st_mtime_ns < started_ns:
                    continue
            except FileNotFoundError:
                continue
        status = store.status_of(job.job_id)
        if status is not None:
            ran += 1
            failed += status != RowStatus.OK
    return ran, failed
