"""The process that draws ``sumo-lc run``'s figures, forked before the run.

Importing matplotlib takes a third of a second and drawing the figures half a second more,
all after the run's numbers. The worker is forked before the run starts and imports
matplotlib (:mod:`sumo_lc.plots.run`) on another core while SUMO runs; once the numbers are
written, the run's scenario, KPIs, time series and plan reach it through a pipe (pickled,
a few milliseconds) and it draws them (:func:`~sumo_lc.plots.run.write_run_figures`,
which draws the two figures at once), so the user waits only for the drawing.

The worker runs in its own process group and ignores SIGINT (the parent's Ctrl-C ends the
run; the worker ends with it: it sees the pipe close and leaves, or, drawing, is killed with
the child it draws with), dies of SIGTERM without a
word (the parent says it), writes nothing to stdout, and leaves with ``os._exit`` (no exit
handler or buffered output of the parent's runs twice); the signals are blocked across the
fork, so that nothing of the child returns into the parent's code. An :class:`OSError` of
the drawing (a full disk) comes back through the pipe and is raised again in the parent: the
run folder's one-line error. Only on Linux (a fork without exec is unsafe on macOS once
numpy's BLAS runs), and where a process cannot be had, the figures are drawn in this
process, after the numbers.
"""

from __future__ import annotations

import contextlib
import gc
import os
import pickle
import signal
import sys
import traceback
from pathlib import Path
from typing import NoReturn

import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.errors import SumoLcError
from sumo_lc.kpi.run import RunKpis
from sumo_lc.plots.parallel import quiet_fork, signals_held


class FigureWorkerError(SumoLcError):
    """The worker failed to draw the figures (its traceback went to stderr)."""

    exit_code = 1


class FigureWorker:
    """Draws a run's figures in a process forked now; :meth:`draw` hands it the run,
    :meth:`close` (or leaving the ``with`` block) ends it if it was never handed one. An
    :class:`OSError` of the drawing (a full disk) is raised again in this process."""

    def __init__(self) -> None:
        self._pid: int | None = None
        self._job = self._result = -1
        if not sys.platform.startswith("linux"):
            return
        try:
            job_read, self._job = os.pipe()
        except OSError:  # no file descriptors to be had: draw here, after the numbers
            return
        try:
            self._result, result_write = os.pipe()
        except OSError:
            os.close(job_read)
            os.close(self._job)
            self._job = -1
            return
        sys.stdout.flush()
        sys.stderr.flush()
        try:
            with signals_held():
                pid = quiet_fork()
                # its own group, killing it kills the child it draws with; both sides set
                # it, whichever runs first, before a signal can reach either
                with contextlib.suppress(OSError):
                    os.setpgid(pid or 0, pid or 0)
        except OSError:  # no process to be had: draw here, after the numbers
            for fd in (job_read, self._job, self._result, result_write):
                os.close(fd)
            self._job = self._result = -1
            return
        if pid == 0:  # the worker: nothing of it returns into the parent's code
            try:
                os.close(self._job)
                os.close(self._result)
                _serve(job_read, result_write)
            finally:
                os._exit(1)
        os.close(job_read)
        os.close(result_write)
        self._pid = pid

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def draw(self, folder: Path, scenario: Scenario, kpis: RunKpis, timeseries: pd.DataFrame,
             plan: object | None) -> list[Path]:
        """The run's figures in ``folder`` (drawn by the worker, or here without one); their
        paths."""
        job = (folder, scenario, kpis, timeseries, plan)
        if self._pid is None:
            return _draw(*job)
        job_fd, self._job = self._job, -1  # the file objects own the fds from here on
        result_fd, self._result = self._result, -1
        try:
            try:
                with open(job_fd, "wb") as pipe:
                    pickle.dump(job, pipe, protocol=pickle.HIGHEST_PROTOCOL)
            except BrokenPipeError:
                pass  # the worker is gone: its exit code says so
            with open(result_fd, "rb") as pipe:
                answer = pipe.read()
        except BaseException:  # Ctrl-C, SIGTERM, an unpicklable plan: the drawing stops too
            self._kill()
            raise
        failed = self._wait()
        if failed or not answer:
            raise FigureWorkerError("drawing the figures failed (the error is printed above)")
        drawn = pickle.loads(answer)
        if isinstance(drawn, OSError):  # a full disk...: the run folder's own error
            raise drawn
        return list(drawn)

    def close(self) -> None:
        """End the worker without drawing (a run that failed or was interrupted)."""
        for fd in (self._job, self._result):
            if fd >= 0:
                os.close(fd)
        self._job = self._result = -1
        if self._pid is not None:
            self._wait()

    def _kill(self) -> None:
        """End the worker and the child it draws with now, and reap the worker."""
        if self._pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self._pid, signal.SIGKILL)
            self._wait()

    def _wait(self) -> bool:
        """Wait for the worker to end; whether it failed."""
        if self._pid is None:
            return False
        status = os.waitpid(self._pid, 0)[1]
        self._pid = None
        return status != 0


def _draw(folder: Path, scenario: Scenario, kpis: RunKpis, timeseries: pd.DataFrame,
          plan: object | None) -> list[Path]:
    """The figures, with the objects alive now (the run's tables, what the process imported)
    left out of the garbage collector's passes (:func:`gc.freeze`): matplotlib makes tens of
    thousands of small objects, which would set off full passes over them."""
    # matplotlib only here: the worker imports it while the run runs
    from sumo_lc.plots.run import write_run_figures

    gc.freeze()
    try:
        return write_run_figures(folder, scenario, kpis, timeseries, plan)
    finally:
        gc.unfreeze()


def _serve(job_read: int, result_write: int) -> NoReturn:
    """The worker's life: import matplotlib, wait for the run, draw it, leave."""
    code = 0
    try:
        import sumo_lc.plots.run  # noqa: F401 (the import is the point: before the job)

        with os.fdopen(job_read, "rb") as pipe:
            job = pipe.read()
        if job:  # nothing: the run failed or was interrupted
            try:
                drawn: list[Path] | OSError = _draw(*pickle.loads(job))
            except OSError as err:  # the parent reports it as it reports its own
                drawn = err
            with os.fdopen(result_write, "wb") as pipe:
                pickle.dump(drawn, pipe)
    except BaseException:  # reported by the parent, from the exit code
        traceback.print_exc()
        code = 1
    finally:
        sys.stderr.flush()
        os._exit(code)
