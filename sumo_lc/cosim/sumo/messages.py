"""SUMO's console messages of a run: kept in the run's ``sumo.log``, and the emergency brakings.

libsumo runs SUMO inside this process, and SUMO writes its warnings (an emergency braking, a
teleport) to the process's standard error. :func:`messages_to` sends that file descriptor to
a log file for the length of a simulation, so that sweeps do not fill the terminal, and
:func:`emergency_brakings` reads SUMO's "performs emergency braking" warnings back.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path

_NUMBER = r"(\d+(?:\.\d+)?)"
_EMERGENCY = re.compile(r"Vehicle '([^']+)' performs emergency braking .*?decel=" + _NUMBER
                        + r".*?time=" + _NUMBER)


@dataclasses.dataclass(frozen=True)
class EmergencyBraking:
    """One emergency braking SUMO reported: who [id], how hard [m/s^2], when [s]."""

    veh_id: str
    decel_mps2: float
    time_s: float


@contextlib.contextmanager
def messages_to(path: Path) -> Iterator[Path]:
    """Standard error (file descriptor 2) goes to ``path`` inside the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(path, "ab") as log:
        os.dup2(log.fileno(), 2)
        try:
            yield path
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)


def emergency_brakings(path: Path) -> tuple[EmergencyBraking, ...]:
    """The emergency brakings in a SUMO log (none if the file is missing)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ()
    return tuple(EmergencyBraking(m[1], float(m[2]), float(m[3]))
                 for m in _EMERGENCY.finditer(text))
