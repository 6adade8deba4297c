"""Drawing several figures at once: one in this process, each other one in a forked child.

A run's figures are independent and matplotlib draws on one core, so on a machine with more
than one the user waits for the slowest figure instead of their sum. The children are
forked, not spawned: a fork shares the imported matplotlib and the run's data, a spawned
process would import pandas, scipy and matplotlib again (longer than drawing the figure).
A child only draws and writes its file, sends back how it went through a pipe (an
:class:`OSError`, a full disk, is raised again in this process, as if it had drawn the
figure itself) and leaves at once (``os._exit``: no buffered output of the parent is flushed
twice, no exit handler of the parent runs in it). It ignores SIGINT (Ctrl-C is the parent's
to handle; a parent leaving with an error kills its children) and dies of SIGTERM. Where
there is one core, or not Linux (a fork without exec is unsafe on macOS once numpy's BLAS
runs), the figures are drawn one after the other.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import NoReturn

from sumo_lc.errors import SumoLcError


class FigureError(SumoLcError):
    """A figure drawn in a child process failed (its traceback went to stderr)."""

    exit_code = 1


def draw_all(figures: Sequence[tuple[Path, Callable[[], object]]]) -> list[Path]:
    """Call each figure's drawing function (it writes the file at its path); the first in
    this process, the others in forked children at the same time when there is more than
    one core. Returns the paths in order; after every child has ended, an :class:`OSError`
    of a child is raised again here, any other failure is a :class:`FigureError` naming the
    figure."""
    if (len(figures) < 2 or not sys.platform.startswith("linux")
            or (os.cpu_count() or 1) < 2):
        for _, draw in figures:
            draw()
        return [path for path, _ in figures]
    sys.stdout.flush()
    sys.stderr.flush()
    children: list[tuple[Path, int, int]] = []  # path, pid, the read end of its answer
    try:
        for path, draw in figures[1:]:
            children.append((path, *_fork(draw)))
        figures[0][1]()
    except BaseException:
        for _, pid, answer in children:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
            os.close(answer)
            os.waitpid(pid, 0)
        raise
    failed, error = [], None
    for path, pid, answer in children:
        with open(answer, "rb") as pipe:
            told = pipe.read()
        status = os.waitpid(pid, 0)[1]
        outcome = pickle.loads(told) if told else None
        if isinstance(outcome, OSError):
            error = error or outcome
        elif status != 0 or outcome is None:
            failed.append(path)
    if error is not None:
        raise error
    if failed:
        raise FigureError(f"drawing {', '.join(str(p) for p in failed)} failed (the error "
                          "is printed above)")
    return [path for path, _ in figures]


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM blocked in this thread for the block (delivered after it): around a
    fork, so that neither interrupts it half done, on either side."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def quiet_fork() -> int:
    """``os.fork()`` for a child that draws (call it within :func:`signals_held`): in the
    child SIGINT is ignored (Ctrl-C is the parent's to handle) and SIGTERM ends it. Returns
    what ``os.fork`` does (0 in the child); OSError when no process can be had."""
    with warnings.catch_warnings():
        # Python 3.12 warns of a fork with threads: numpy's BLAS pools, which re-create
        # themselves in the child; the child starts none of its own
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return pid


def _fork(draw: Callable[[], object]) -> tuple[int, int]:
    """A child that calls ``draw``; (its pid, the read end of the pipe of its answer)."""
    answer, told = os.pipe()
    try:
        with signals_held():
            pid = quiet_fork()
    except OSError:
        os.close(answer)
        os.close(told)
        raise
    if pid == 0:
        try:
            os.close(answer)
            _draw_and_leave(draw, told)
        finally:
            os._exit(1)
    os.close(told)
    return pid, answer


def _draw_and_leave(draw: Callable[[], object], told: int) -> NoReturn:
    """The child's life: draw, say how it went (True, or the OSError), leave."""
    code = 0
    try:
        try:
            draw()
            outcome: bool | OSError = True
        except OSError as err:
            outcome = err
        with open(told, "wb") as pipe:
            pickle.dump(outcome, pipe)
    except BrokenPipeError:  # the parent is gone (interrupted): nobody to tell
        code = 1
    except BaseException:  # reported by the parent, from the exit code
        traceback.print_exc()
        code = 1
    finally:
        sys.stderr.flush()
        os._exit(code)
