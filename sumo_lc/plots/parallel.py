"""Drawing several figures at once: one in this process, each other one in a forked child.

A run's figures are independent and matplotlib draws on one core, so on a machine with more
than one the user waits for the slowest figure instead of their sum. The children are
forked, not spawned: a fork shares the imported matplotlib and the run's data, a spawned
process would import pandas, scipy and matplotlib again (longer than drawing the figure).
A child only draws and writes its file, then leaves at once (``os._exit``: no buffered output
of the parent is flushed twice, no exit handler of the parent runs in it). Where ``os.fork``
does not exist or there is one core, the figures are drawn one after the other.
"""

from __future__ import annotations

import os
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path


class FigureError(RuntimeError):
    """A figure drawn in a child process failed (its traceback went to stderr)."""


def draw_all(figures: Sequence[tuple[Path, Callable[[], object]]]) -> list[Path]:
    """Call each figure's drawing function (it writes the file at its path); the first in
    this process, the others in forked children at the same time when there is more than
    one core. Returns the paths in order; :class:`FigureError` names a figure whose child
    failed, after every child has ended."""
    if len(figures) < 2 or not hasattr(os, "fork") or (os.cpu_count() or 1) < 2:
        for _, draw in figures:
            draw()
        return [path for path, _ in figures]
    sys.stdout.flush()
    sys.stderr.flush()
    children: list[tuple[Path, int]] = []
    try:
        for path, draw in figures[1:]:
            pid = os.fork()
            if pid == 0:  # the child: draw, then leave without the parent's exit handlers
                code = 0
                try:
                    draw()
                except BaseException:  # reported by the parent, from the exit code
                    traceback.print_exc()
                    code = 1
                finally:
                    sys.stderr.flush()
                    os._exit(code)
            children.append((path, pid))
        figures[0][1]()
    finally:
        failed = [path for path, pid in children if os.waitpid(pid, 0)[1] != 0]
    if failed:
        raise FigureError(f"drawing {', '.join(str(p) for p in failed)} failed (the error "
                          "is printed above)")
    return [path for path, _ in figures]
