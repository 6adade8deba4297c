"""Running a sweep: execute one job in a worker, run the pending jobs on an executor.

:func:`run_sweep` runs the jobs of a :class:`~sumo_lc.sweep.spec.SweepPlan` that are not done
yet on an :class:`Executor` and writes each finished row durably to a
:class:`~sumo_lc.sweep.store.SweepStore` as soon as it arrives. A job that raises, or whose
worker process dies, becomes a ``failed`` row with its error text; the sweep goes on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import os
import socket
import sys
import time
import traceback
from collections.abc import Iterator, Sequence
from typing import Any, Protocol

from tqdm import tqdm

from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.kpi.outcomes import RowStatus
from sumo_lc.sweep.spec import SEED_KEY, Job, SweepPlan
from sumo_lc.sweep.store import SweepStore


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

    Closing the returned iterator (normally, or on KeyboardInterrupt) stops every worker and
    drops the jobs not yet finished.
    """

    def run(self, jobs: Sequence[Job]) -> Iterator[JobResult]:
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
    """

    total: int
    skipped: int
    ran: int
    failed: int
    interrupted: bool
    wall_time_s: float

    @property
    def missing(self) -> int:
        """Jobs neither done before nor finished now."""
        return self.total - self.skipped - self.ran


def pending_jobs(plan: SweepPlan, store: SweepStore, retry_failed: bool) -> tuple[Job, ...]:
    """The plan's jobs without a row in ``store`` (or whose row failed, with ``retry_failed``)."""
    done = store.statuses()
    return tuple(job for job in plan.jobs
                 if job.job_id not in done
                 or (retry_failed and done[job.job_id] != RowStatus.OK))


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
    returns with ``interrupted=True``.
    """
    start = time.perf_counter()
    started_ns = time.time_ns()
    todo = pending_jobs(plan, store, retry_failed)
    by_id = {job.job_id: job for job in todo}
    skipped = len(plan.jobs) - len(todo)
    failed = 0
    interrupted = False
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=len(plan.jobs), initial=skipped, unit="run", disable=not show,
               dynamic_ncols=True, smoothing=0.1)
    try:
        if todo:
            with contextlib.closing(executor.run(todo)) as results:
                for result in results:
                    store.write_row(result.to_row(by_id[result.job_id]))
                    failed += result.status != RowStatus.OK
                    bar.update(1)
                    bar.set_postfix(failed=failed, refresh=False)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        store.merge()
    # Count from the disk, not from the loop: an interrupt between a row's durable write
    # and the loop's bookkeeping must not make the summary disagree with the folder.
    written = {k: v for k, v in store.statuses_since(started_ns).items() if k in by_id}
    return SweepOutcome(len(plan.jobs), skipped, len(written),
                        sum(v != RowStatus.OK for v in written.values()), interrupted,
                        time.perf_counter() - start)
