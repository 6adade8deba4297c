"""Local executor: N worker processes, each running one simulation at a time.

libsumo keeps one simulation per process in global state and threads do not help, so a
sweep uses processes. This is a small purpose-built pool rather than
``concurrent.futures.ProcessPoolExecutor`` for three reasons:

* every worker runs exactly one job at a time and the parent knows which one, so a worker
  that dies (segfault in SUMO, OOM kill) fails *that* job only, with its exit code; the
  worker is replaced and the sweep goes on (a ``ProcessPoolExecutor`` breaks as a whole,
  ``BrokenProcessPool``, without saying which job killed it);
* each worker builds one :class:`~sumo_lc.cosim.run.ControllerCache` when it starts and
  keeps it for all its jobs (CasADi solvers do not pickle and are slow to build), held in a
  local variable of the worker's loop: no module-level state;
* stopping (Ctrl-C) terminates the workers at once, without private APIs (Python 3.11 has no
  ``ProcessPoolExecutor.terminate_workers``).

Workers are started with the ``spawn`` method (a fresh interpreter: no libsumo or CasADi
state inherited from the parent) and ignore SIGINT: a Ctrl-C in the terminal reaches the
whole process group, and only the parent decides what to stop. A worker whose parent is gone
(killed with ``kill -9``: its pipe is closed) exits quietly at its next send or receive.

Jobs are pulled from the iterable one at a time, when a worker is free: a sweep of a million
jobs never has more than one job per worker in hand.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import signal
import traceback
from collections.abc import Generator, Iterable, Iterator, Sized
from multiprocessing.connection import Connection, wait
from typing import Any

from sumo_lc.cosim.run import ControllerCache
from sumo_lc.sweep.runner import JobResult, execute_job, failed_result
from sumo_lc.sweep.spec import Job, SweepError

_READY = "ready"
_START_TIMEOUT_S = 300.0
_PARENT_GONE = (BrokenPipeError, ConnectionResetError, EOFError)
"""What the pipe raises in a worker once the parent has died (``kill -9``)."""


def _worker_main(conn: Connection) -> None:
    """Worker process: build one ControllerCache, then run jobs until told to stop.

    Exits quietly (no traceback) when the parent is gone: its pipe raises one of
    :data:`_PARENT_GONE` on the next send or receive.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        try:
            cache = ControllerCache()
        except BaseException as err:  # report why the worker cannot start, then exit
            conn.send(("error", f"{type(err).__name__}: {err}\n{traceback.format_exc()}"))
            return
        conn.send((_READY, None))
        while True:
            job = conn.recv()
            if job is None:
                return
            conn.send(execute_job(job, cache))
    except _PARENT_GONE:  # the parent went away: nobody to answer, nothing to report
        return


@dataclasses.dataclass
class _Worker:
    """Parent-side handle of one worker process (mutable: it changes jobs)."""

    process: Any
    conn: Connection
    job: Job | None = None

    def stop(self, *, terminate: bool) -> None:
        if not terminate and self.process.is_alive():
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                terminate = True
        if terminate and self.process.is_alive():
            self.process.terminate()
        self.process.join(timeout=10.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _spawn(ctx: Any) -> _Worker:
    parent_conn, child_conn = ctx.Pipe(duplex=True)
    process = ctx.Process(target=_worker_main, args=(child_conn,), daemon=True,
                          name="sumo-lc-worker")
    process.start()
    child_conn.close()
    return _Worker(process, parent_conn)


def _await_ready(worker: _Worker) -> None:
    process, conn = worker.process, worker.conn
    if not conn.poll(_START_TIMEOUT_S):
        raise SweepError(f"a worker process did not start within {_START_TIMEOUT_S:g} s")
    try:
        kind, detail = conn.recv()
    except EOFError:
        process.join()
        raise SweepError(
            f"a worker process died while starting (exit code {process.exitcode})") from None
    if kind != _READY:
        raise SweepError(f"a worker process cannot start: {detail}")


def start_workers(ctx: Any, n: int) -> list[_Worker]:
    """Start ``n`` workers at once and wait until each has imported and built its cache."""
    workers = [_spawn(ctx) for _ in range(n)]
    try:
        for w in workers:
            _await_ready(w)
    except BaseException:
        for w in workers:
            w.stop(terminate=True)
        raise
    return workers


class LocalExecutor:
    """Runs jobs in ``n_workers`` local worker processes (see the module docstring)."""

    def __init__(self, n_workers: int) -> None:
        """``n_workers`` >= 1 processes (at most one per job is started)."""
        if n_workers < 1:
            raise SweepError(f"--jobs {n_workers}: expected at least 1")
        self.n_workers = n_workers

    def run(self, jobs: Iterable[Job]) -> Generator[JobResult, None, None]:
        """Results of ``jobs`` in completion order; closing the iterator stops the workers.

        ``jobs`` is pulled one job at a time, as workers become free; with ``len()`` (a
        sequence, :class:`~sumo_lc.sweep.runner.PendingJobs`) no more workers than jobs
        are started.
        """
        ctx = mp.get_context("spawn")
        n_jobs = len(jobs) if isinstance(jobs, Sized) else self.n_workers
        queue = iter(jobs)
        workers: list[_Worker] = []
        clean = False
        try:
            if n_jobs == 0:
                return
            workers = start_workers(ctx, min(self.n_workers, n_jobs))
            for w in workers:
                _assign(w, queue)
            while any(w.job is not None for w in workers):
                busy = [w for w in workers if w.job is not None]
                wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
                for w in busy:
                    result = _collect(w)
                    if result is None:
                        continue
                    yield result
                    if not w.process.is_alive():  # it died: replace it before its next job
                        w.stop(terminate=True)
                        workers[workers.index(w)] = w = start_workers(ctx, 1)[0]
                    _assign(w, queue)
            clean = True
        finally:
            for w in workers:
                w.stop(terminate=not clean)


def _assign(worker: _Worker, queue: Iterator[Job]) -> None:
    worker.job = next(queue, None)
    if worker.job is not None:
        worker.conn.send(worker.job)


def _collect(worker: _Worker) -> JobResult | None:
    """The worker's result if it has one, a failed result if it died, else ``None``."""
    job = worker.job
    assert job is not None
    if worker.conn.poll():
        try:
            result: JobResult = worker.conn.recv()
        except (EOFError, OSError):
            pass
        else:
            worker.job = None
            return result
    if worker.process.is_alive():
        return None
    worker.process.join()
    worker.job = None
    code = worker.process.exitcode
    how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
    return failed_result(job, f"WorkerDied: the worker process running this job died ({how})",
                         worker=f"pid {worker.process.pid}")
