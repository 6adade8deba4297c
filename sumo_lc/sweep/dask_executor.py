"""Dask executor: the same jobs on a Dask distributed cluster (one or many machines).

Needs the optional extra ``sumo-lc[dask]`` (dask, distributed): this module is imported only
when ``--executor dask`` is asked for, and :func:`require_distributed` turns a missing
install into one clear :class:`~sumo_lc.sweep.spec.SweepError`.

Workers must run one simulation at a time (libsumo: one simulation per process): start them
as processes with one thread each, ``dask worker tcp://HOST:8786 --nworkers N --nthreads 1``.
:class:`DaskExecutor` checks every worker's thread count when it connects and refuses
workers with more than one thread.

Each worker process keeps one :class:`~sumo_lc.cosim.run.ControllerCache` for all its jobs:
the :class:`ControllerCachePlugin` (a ``distributed.WorkerPlugin``) builds it in the worker's
``setup`` and the task reads it from ``get_worker().plugins``. The cache thus lives and dies
with its worker and is never pickled (CasADi solvers do not pickle), and there is no
module-level state.

The client process (the machine running ``sumo-lc sweep``) receives every result and writes
the rows to the sweep folder itself, so workers need neither a shared file system nor write
access to it: only sumo_lc, SUMO and the network files installed on every node.
"""

from __future__ import annotations

import itertools
import uuid
from collections.abc import Generator, Iterable
from typing import Any

from sumo_lc.cosim.run import ControllerCache
from sumo_lc.sweep.runner import JobResult, execute_job, failed_result
from sumo_lc.sweep.spec import Job, SweepError

PLUGIN_NAME = "sumo-lc-controller-cache"
_WORKER_WAIT_S = 60.0
IN_FLIGHT_PER_WORKER = 4
"""Jobs submitted ahead per worker thread: enough to keep every worker busy, few enough that
a sweep of a million jobs never has a million futures (and pickled jobs) in the client."""


def require_distributed() -> Any:
    """The ``distributed`` module, or a :class:`SweepError` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise SweepError("--executor dask needs dask and distributed: "
                         "pip install 'sumo-lc[dask]'") from None
    return distributed


def _plugin_base() -> type:
    return require_distributed().WorkerPlugin


class ControllerCachePlugin(_plugin_base()):  # type: ignore[misc]
    """Gives each Dask worker process one ControllerCache, built when the worker starts."""

    name = PLUGIN_NAME

    def setup(self, worker: Any) -> None:
        """Build this worker's cache (runs on the worker)."""
        self.cache = ControllerCache()


def run_job_on_worker(job: Job) -> JobResult:
    """The Dask task: run one job with this worker's ControllerCache."""
    plugin = require_distributed().get_worker().plugins[PLUGIN_NAME]
    return execute_job(job, plugin.cache)


class DaskExecutor:
    """Runs jobs on a Dask cluster at ``scheduler``, or on a LocalCluster of ``n_workers``
    single-threaded worker processes when ``scheduler`` is ``None``."""

    def __init__(self, scheduler: str | None, n_workers: int) -> None:
        """Checks that distributed is installed; connects only in :meth:`run`."""
        require_distributed()
        if n_workers < 1:
            raise SweepError(f"--jobs {n_workers}: expected at least 1")
        self.scheduler = scheduler
        self.n_workers = n_workers

    def run(self, jobs: Iterable[Job]) -> Generator[JobResult, None, None]:
        """Results of ``jobs`` in completion order; closing the iterator cancels the rest.

        Jobs are submitted :data:`IN_FLIGHT_PER_WORKER` per worker thread ahead, the next one
        as each finishes."""
        distributed = require_distributed()
        cluster = None
        if self.scheduler is None:
            cluster = distributed.LocalCluster(
                n_workers=self.n_workers, threads_per_worker=1, processes=True,
                dashboard_address=":0")
        try:
            client = distributed.Client(cluster if cluster is not None else self.scheduler,
                                        timeout=_WORKER_WAIT_S)
        except OSError as err:
            if cluster is not None:
                cluster.close()
            raise SweepError(f"--scheduler {self.scheduler}: cannot connect: {err}") from None
        by_key: dict[str, tuple[Any, Job]] = {}  # the futures in flight and their jobs
        try:
            n_threads = _check_workers(client)
            client.register_plugin(ControllerCachePlugin(), name=PLUGIN_NAME)
            token = uuid.uuid4().hex[:8]
            queue = iter(jobs)

            def submit(job: Job) -> Any:
                future = client.submit(run_job_on_worker, job, pure=False,
                                       key=f"sumo-lc-{job.job_id}-{token}")
                by_key[future.key] = (future, job)
                return future

            first = [submit(job) for job in
                     itertools.islice(queue, IN_FLIGHT_PER_WORKER * max(n_threads, 1))]
            running = distributed.as_completed(first)
            for future in running:
                _, job = by_key.pop(future.key)
                try:
                    result = future.result()
                except Exception as err:  # KilledWorker, lost data: a failed job, not a crash
                    result = failed_result(job, f"{type(err).__name__}: {err}")
                future.release()
                following = next(queue, None)
                if following is not None:
                    running.add(submit(following))
                yield result
        finally:
            if by_key:
                client.cancel([future for future, _ in by_key.values()])
            client.close()
            if cluster is not None:
                cluster.close()


def _check_workers(client: Any) -> int:
    """Wait for a worker; refuse workers with several threads; the cluster's thread count."""
    try:
        client.wait_for_workers(1, timeout=_WORKER_WAIT_S)
    except TimeoutError:
        raise SweepError(f"the Dask scheduler has no worker after {_WORKER_WAIT_S:g} s: "
                         "start some with 'dask worker ADDRESS --nthreads 1'") from None
    workers = client.scheduler_info(n_workers=-1)["workers"]
    threaded = sorted(addr for addr, info in workers.items() if info.get("nthreads", 1) > 1)
    if threaded:
        raise SweepError(
            f"Dask worker(s) {', '.join(threaded)} run several threads: libsumo runs one "
            "simulation per process, start workers with 'dask worker ADDRESS --nthreads 1'")
    return sum(info.get("nthreads", 1) for info in workers.values())
