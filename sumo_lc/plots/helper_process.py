"""A second process that draws a figure beside the main one, warmed up while a run simulates.

``sumo-lc run`` starts a :class:`FigureProcess` before the co-simulation. While SUMO steps on
one core, the process imports matplotlib and the figure code on the other (what the main
process would otherwise pay after the numbers); when the run's numbers are written it draws
``run.png`` while the main process draws ``plan.png``. The figures then follow the numbers
after the slower of the two instead of after matplotlib's import and both figures in a row
(``benchmarks/bench_startup.py`` times ``sumo-lc run`` with and without figures).

The process is ``python -m sumo_lc.plots.helper_process``: it reads one pickled call
``(function, args, kwargs)`` at a time on its standard input and writes back the pickled
``(True, result)`` or ``(False, exception)``, each framed by an 8-byte length; it ignores
Ctrl-C (the main process handles it) and ends when its input closes. A process that cannot
start or that dies leaves the figure to the main process (:meth:`FigureProcess.result`):
slower, never lost. This module imports neither matplotlib nor the figure code.
"""

from __future__ import annotations

import contextlib
import importlib
import pickle
import signal
import struct
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import IO, Any, TypeVar

WARM_MODULES = ("sumo_lc.plots.run",)
"""What the process imports before its first call (matplotlib comes with it)."""
_FRAME = struct.Struct("<Q")
T = TypeVar("T")


def _write(stream: IO[bytes], obj: object) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_FRAME.pack(len(data)) + data)
    stream.flush()


def _read(stream: IO[bytes]) -> Any:
    """The next framed object; EOFError at the end of the stream."""
    head = stream.read(_FRAME.size)
    if len(head) < _FRAME.size:
        raise EOFError("the stream ended")
    (size,) = _FRAME.unpack(head)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError("the stream ended inside a frame")
    return pickle.loads(data)


def serve(stdin: IO[bytes], stdout: IO[bytes]) -> None:
    """The process's life: import the figure code, then answer calls until ``stdin`` ends."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in WARM_MODULES:
        importlib.import_module(name)
    while True:
        try:
            fn, args, kwargs = _read(stdin)
        except EOFError:
            return
        try:
            reply: tuple[bool, object] = (True, fn(*args, **kwargs))
        except Exception as err:  # handed back to the caller, raised there
            reply = (False, err)
        _write(stdout, reply)


class FigureProcess:
    """The helper process of one ``sumo-lc run``; :meth:`close` ends it."""

    def __init__(self) -> None:
        self._sender: threading.Thread | None = None
        try:
            self._proc: subprocess.Popen[bytes] | None = subprocess.Popen(
                [sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        except OSError:  # no process can be started: the main process draws
            self._proc = None

    def submit(self, fn: Callable[..., object], /, *args: Any, **kwargs: Any) -> bool:
        """Send ``fn(*args, **kwargs)`` (all picklable) to the process; False when there is
        no process. Sent from a thread: the process may still be importing, and a pipe holds
        only 64 KiB of the arguments until it reads them."""
        if self._proc is None or self._proc.stdin is None:
            return False
        stdin = self._proc.stdin

        def send() -> None:
            with contextlib.suppress(OSError, ValueError):  # died: result() draws here
                _write(stdin, (fn, args, kwargs))

        self._sender = threading.Thread(target=send, daemon=True)
        self._sender.start()
        return True

    def result(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> T:
        """The submitted call's result, or ``fn(*args, **kwargs)`` computed here when the
        process is gone. An exception of ``fn`` itself is raised here, as it would be."""
        reply = None
        if self._proc is not None and self._proc.stdout is not None:
            if self._sender is not None:
                self._sender.join()
            try:
                reply = _read(self._proc.stdout)
            except (OSError, EOFError, pickle.UnpicklingError):
                reply = None
        if reply is None:
            return fn(*args, **kwargs)
        ok, value = reply
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """End the process: its input closes and it exits by itself (its interpreter's
        teardown takes a few tenths of a second, which nobody waits for: a daemon thread
        reaps it)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()
        threading.Thread(target=proc.wait, daemon=True).start()


if __name__ == "__main__":
    serve(sys.stdin.buffer, sys.stdout.buffer)
