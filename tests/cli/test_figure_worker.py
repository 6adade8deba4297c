"""The figure worker of ``sumo-lc run``: it draws what it is handed, reports a full disk as
the parent's OSError, ends when its run fails or is interrupted, leaves no process behind."""

from __future__ import annotations

import errno
import os
import signal
import threading
from pathlib import Path

import pytest

import sumo_lc
import sumo_lc.plots.run
from sumo_lc.cli.figure_worker import FigureWorker
from sumo_lc.cosim.run import ControllerCache, run_scenario
from tests._processes import forks_of

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the worker forks")


@pytest.fixture(scope="module")
def case1():
    scenario = sumo_lc.load_scenario("case2_36kmh", ["simulation.fcd=false",
                                                     "simulation.duration=4"])
    return scenario, run_scenario(scenario, cache=ControllerCache())


def _children() -> list[str]:
    return forks_of(os.getpid())


@pytest.mark.slow  # a run in SUMO first
def test_the_worker_draws_the_run_and_leaves(case1, tmp_path: Path) -> None:
    scenario, result = case1
    with FigureWorker() as worker:
        assert _children(), "forked at once"
        drawn = worker.draw(tmp_path, scenario, result.kpis, result.timeseries, result.plan)
    assert [p.name for p in drawn] == ["run.png", "plan.png"]
    assert all(p.stat().st_size > 10_000 for p in drawn)
    assert not _children()


def test_a_worker_never_handed_a_run_ends_with_its_block() -> None:
    with FigureWorker():
        assert _children()
    assert not _children()


@pytest.mark.slow  # a run in SUMO first
def test_a_full_disk_in_the_worker_is_an_oserror_here(case1, tmp_path: Path,
                                                      monkeypatch) -> None:
    def disk_full(folder, *args):
        raise OSError(errno.ENOSPC, "No space left on device", str(Path(folder) / "run.png"))

    monkeypatch.setattr(sumo_lc.plots.run, "write_run_figures", disk_full)
    scenario, result = case1
    with FigureWorker() as worker, pytest.raises(OSError, match="No space left") as caught:
        worker.draw(tmp_path, scenario, result.kpis, result.timeseries, result.plan)
    assert caught.value.errno == errno.ENOSPC
    assert not _children()


@pytest.mark.slow  # a run in SUMO first
def test_ctrl_c_while_the_worker_draws_kills_it(case1, tmp_path: Path, monkeypatch) -> None:
    def slow(folder, *args):
        import time

        time.sleep(30)
        (Path(folder) / "late.png").write_text("late")

    monkeypatch.setattr(sumo_lc.plots.run, "write_run_figures", slow)
    scenario, result = case1
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt), FigureWorker() as worker:
        worker.draw(tmp_path, scenario, result.kpis, result.timeseries, result.plan)
    timer.cancel()
    assert not _children() and not (tmp_path / "late.png").exists()
