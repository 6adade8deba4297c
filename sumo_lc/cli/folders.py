"""Output folders of the commands (``--out``): checked, and created, before any work starts.

A folder that cannot be used (a file in its place or in its path, a read-only file system, a
place where nothing can be created such as ``/proc``) is refused with one
:class:`OutputFolderError` line naming the path and the cause, before a run or a sweep spends
any time.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from sumo_lc.errors import SumoLcError


class OutputFolderError(SumoLcError):
    """An output folder (``--out``) that cannot be created or written."""


def _first_file_on_the_way(path: Path) -> Path | None:
    """The first existing non-folder among ``path`` and its parents, if any."""
    for candidate in (*reversed(path.parents), path):
        if candidate.exists() and not candidate.is_dir():
            return candidate
    return None


def prepare_out_folder(path: Path, option: str = "--out", *, keep: bool = True) -> Path:
    """Make sure ``path`` is a folder this process can write into; return it.

    Missing folders are created; a probe file is written and removed. With ``keep=False``
    the folders created for the check are removed again (the caller creates the folder
    itself later, e.g. as the rename of a temporary one). Raises :class:`OutputFolderError`
    naming ``option``, the path and the cause.
    """
    path = Path(path)
    blocking = _first_file_on_the_way(path)
    if blocking is not None:
        what = "is a file" if blocking == path else f"is under {blocking}, a file"
        raise OutputFolderError(f"{option} {path}: {what}; expected a folder (existing or new)")
    created = [p for p in (*reversed(path.parents), path) if not p.exists()]
    ok = False
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".sumo-lc-probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
        ok = True
    except OSError as err:
        raise OutputFolderError(
            f"{option} {path}: cannot create or write the folder: {err.strerror or err}"
            ) from None
    finally:
        if not (ok and keep):  # leave nothing behind that the command did not make
            for folder in reversed(created):
                with contextlib.suppress(OSError):
                    folder.rmdir()
    return path
