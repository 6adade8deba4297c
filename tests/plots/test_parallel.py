"""Figures drawn at once: every file written, a child's failure named after all have ended,
a child's OSError (a full disk) raised again in the parent."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from sumo_lc.plots.parallel import FigureError, draw_all

MANY_CORES = (os.cpu_count() or 1) > 1


def _writer(path: Path, text: str):
    def draw() -> None:
        path.write_text(f"{text} by {os.getpid()}")
    return draw


def test_every_figure_is_written_and_the_paths_come_back_in_order(tmp_path: Path) -> None:
    paths = [tmp_path / f"f{k}.txt" for k in range(3)]
    assert draw_all([(p, _writer(p, p.stem)) for p in paths]) == paths
    assert [p.read_text().split(" by ")[0] for p in paths] == ["f0", "f1", "f2"]
    # the first in this process, the others in children where there is more than one core
    pids = {int(p.read_text().split(" by ")[1]) for p in paths}
    assert (os.getpid() in pids) and len(pids) == (3 if MANY_CORES else 1)


@pytest.mark.skipif(not MANY_CORES, reason="one core: the figures are drawn in this process")
def test_a_failing_child_is_named_and_the_others_are_still_written(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.txt", tmp_path / "bad.png"

    def fail() -> None:
        raise ValueError("no data")

    with pytest.raises(FigureError, match=r"bad\.png"):
        draw_all([(good, _writer(good, "good")), (bad, fail)])
    assert good.read_text().startswith("good")


@pytest.mark.skipif(not MANY_CORES, reason="one core: the figures are drawn in this process")
def test_a_full_disk_in_a_child_is_the_same_oserror_here(tmp_path: Path) -> None:
    good, full = tmp_path / "good.txt", tmp_path / "plan.png"

    def disk_full() -> None:
        raise OSError(errno.ENOSPC, "No space left on device", str(full))

    with pytest.raises(OSError, match="No space left on device") as caught:
        draw_all([(good, _writer(good, "good")), (full, disk_full)])
    assert caught.value.errno == errno.ENOSPC and caught.value.filename == str(full)


def test_an_error_here_ends_the_children(tmp_path: Path) -> None:
    slow = tmp_path / "slow.txt"

    def sleep_then_write() -> None:
        import time

        time.sleep(30)
        slow.write_text("late")

    def fail() -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        draw_all([(tmp_path / "here.png", fail), (slow, sleep_then_write)])
    assert not slow.exists()  # killed, not left to write after the parent gave up
