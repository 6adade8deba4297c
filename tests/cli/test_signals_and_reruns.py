"""``sumo-lc run`` through the installed console script: SIGTERM ends it with one line and
exit 143 (its folder marked incomplete), Ctrl-C with 130 and its figure worker with it; a run
into an existing run folder leaves nothing of the last run (its stills included)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.cli.main import main
from tests._processes import forks_of

CONSOLE_SCRIPT = Path(sys.executable).parent / "sumo-lc"


def test_sigterm_ends_a_run_with_one_line_and_143(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [str(CONSOLE_SCRIPT), "run", "--scenario", "traffic_dense", "--out", "run",
         "--no-figures", "--set", "simulation.fcd=false", "--set", "simulation.duration=60",
         # no gap is ever accepted: the run lasts its 60 s
         "--set", "simulation.min_time_gap_lead=10", "--set", "simulation.min_time_gap_follow=10"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (tmp_path / "run" / "INCOMPLETE").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # inside the simulation
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    lines = [ln for ln in err.splitlines() if ln.startswith("sumo-lc:")]
    assert lines == ["sumo-lc: terminated (SIGTERM)"], err
    assert "Traceback" not in err
    assert (tmp_path / "run" / "INCOMPLETE").exists()


def test_a_run_into_a_run_folder_leaves_nothing_of_the_last(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "still-1s.png").write_bytes(b"an old still")
    (out / ".run-partial.mp4").write_bytes(b"an unfinished animation")
    assert main(["run", "--scenario", "case2_36kmh", "--out", str(out), "--no-figures",
                 "--set", "simulation.fcd=false", "--set", "simulation.duration=3"]) == 0
    assert not (out / "still-1s.png").exists() and not (out / ".run-partial.mp4").exists()
    assert len(pd.read_csv(out / "kpis.csv")) == 1


@pytest.mark.slow  # a run of seconds in a fresh process
def test_ctrl_c_of_a_run_with_figures_ends_it_and_its_figure_worker(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [str(CONSOLE_SCRIPT), "run", "--scenario", "traffic_dense", "--out", "run",
         "--set", "simulation.fcd=false", "--set", "simulation.duration=60",
         "--set", "simulation.min_time_gap_lead=10", "--set", "simulation.min_time_gap_follow=10"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)  # its own process group: Ctrl-C reaches the worker too
    deadline = time.monotonic() + 60
    while not (tmp_path / "run" / "INCOMPLETE").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # inside the simulation, the worker forked
    children = forks_of(proc.pid)
    assert children, "the figure worker is forked before the run"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert [ln for ln in err.splitlines() if ln.startswith("sumo-lc:")] == [
        "sumo-lc: interrupted"], err
    assert "Traceback" not in err
    assert not any(Path(f"/proc/{pid}").exists() for pid in children), "the worker is gone"
    assert not (tmp_path / "run" / "run.png").exists()

