"""Test helper: the children of a process that are forks of it (its figure worker), not a
solver compiling in the background (another command line)."""

from __future__ import annotations

from pathlib import Path


def forks_of(pid: int) -> list[str]:
    """The children of ``pid`` with its command line."""
    command = Path(f"/proc/{pid}/cmdline").read_bytes()
    forks = []
    for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split():
        try:
            if Path(f"/proc/{child}/cmdline").read_bytes() == command:
                forks.append(child)
        except OSError:  # it ended meanwhile
            pass
    return forks
