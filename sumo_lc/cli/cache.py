"""The ``sumo-lc cache`` subcommands: what the MPC solver cache holds, and emptying it.

The parser is :func:`sumo_lc.cli.main.build_parser`'s:

* ``sumo-lc cache info``: folder, number of entries and size of
  :mod:`sumo_lc.control.solver_cache` (``$SUMO_LC_CACHE_DIR/mpc`` or ``~/.cache/sumo-lc/mpc``);
* ``sumo-lc cache clear``: remove its files (the next controller is built, and compiled, anew).

Light on import: the cache module needs neither CasADi nor SUMO.
"""

from __future__ import annotations

import argparse

from sumo_lc.control.solver_cache import cache_info, clear_cache


def _size(n_bytes: int) -> str:
    """``n_bytes`` in B, KiB, MiB or GiB."""
    size = float(n_bytes)
    for unit in ("B", "KiB", "MiB"):
        if size < 1024.0:
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024.0
    return f"{size:.1f} GiB"


def cmd_cache_info(args: argparse.Namespace) -> int:
    """Print the cache's folder, entries and size."""
    info = cache_info()
    state = "" if info.folder.is_dir() else " (does not exist yet)"
    print(f"MPC solver cache: {info.folder}{state}")
    print(f"  {info.entries} entr{'y' if info.entries == 1 else 'ies'}, {_size(info.bytes)}")
    return 0


def cmd_cache_clear(args: argparse.Namespace) -> int:
    """Remove the cache's files; print how many."""
    folder = cache_info().folder
    removed = clear_cache()
    print(f"removed {removed} file{'' if removed == 1 else 's'} from {folder}")
    return 0
