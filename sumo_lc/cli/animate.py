"""``sumo-lc animate RUN_DIR``: an MP4 (and a GIF, and a still) of a run, from its folder."""

from __future__ import annotations

import argparse
import time

from sumo_lc.plots.animation import animate_run


def cmd_animate(args: argparse.Namespace) -> int:
    """Write ``run.mp4`` (``--gif``: also ``run.gif``; ``--still T``: ``still-<T>s.png``) into
    the run folder and print what was written."""
    start = time.perf_counter()
    written = animate_run(args.run_dir, gif=args.gif, fps=args.fps, speed=args.speed,
                          still_at_s=args.still)
    for path in written:
        print(path)
    print(f"animated in {time.perf_counter() - start:.1f} s")
    return 0
