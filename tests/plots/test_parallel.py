"""Figures drawn at once: every file written, a child's failure named after all have ended."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sumo_lc.plots.parallel import FigureError, draw_all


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
    assert (os.getpid() in pids) and len(pids) == (3 if (os.cpu_count() or 1) > 1 else 1)


def test_a_failing_child_is_named_and_the_others_are_still_written(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.txt", tmp_path / "bad.png"

    def fail() -> None:
        raise ValueError("no data")

    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: the figures are drawn in this process")
    with pytest.raises(FigureError, match=r"bad\.png"):
        draw_all([(good, _writer(good, "good")), (bad, fail)])
    assert good.read_text().startswith("good")
