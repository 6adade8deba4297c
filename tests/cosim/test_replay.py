"""The run folder's replay: ``sumo -c replay.sumocfg`` (and sumo-gui) plays the FCD trace back
without warnings or phantom collisions, where the trace has the vehicles, and stops where the
trace stops."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import sumo

from sumo_lc.cosim.outputs import REPLAY_CONFIG

pytestmark = pytest.mark.slow  # SUMO replays of whole runs: pytest -m slow

RUNS = {"case1_72kmh": (), "traffic_dense": ("simulation.seed=3",), "curve_left_case1": (),
        "curve_left_case1 right": ("road.ego_lane=1", "road.target_lane=0")}
"""A run without traffic, the one whose replay had a phantom collision of the ego, a run on
the curve (a road of four edges) and one changing to the right there (the mirrored lane
frame): key, the scenario name before a space."""
SUMO_MESSAGE = re.compile(r"^(Warning|Error)", re.MULTILINE)
"""How SUMO starts a warning or an error line (sumo-gui under Xvfb may add the system's
fontconfig complaints, which are not SUMO's)."""


@pytest.fixture(scope="module")
def run_dirs(run_case, tmp_path_factory) -> dict[str, Path]:
    """Both runs with their folders (FCD on, as ``sumo-lc run`` writes it)."""
    dirs = {}
    for name, overrides in RUNS.items():
        out = tmp_path_factory.mktemp(name.replace(" ", "_"))
        result = run_case(name.split()[0], *overrides, out_dir=out)
        assert result.kpis.outcome == "completed" and result.kpis.collision_partner == ""
        dirs[name] = out
    return dirs


def _sumo_env() -> dict[str, str]:
    # the eclipse-sumo console script sets SUMO_HOME; calling the binary directly, we do
    return {**os.environ, "SUMO_HOME": sumo.SUMO_HOME}


def _replay(folder: Path, binary: str, *extra: str) -> subprocess.CompletedProcess[str]:
    cmd = [os.path.join(sumo.SUMO_HOME, "bin", binary), "-c", REPLAY_CONFIG,
           "--collision-output", "replay_collisions.xml", "--fcd-output", "replay_fcd.xml",
           *extra]
    if binary == "sumo-gui" and not os.environ.get("DISPLAY"):
        cmd = ["xvfb-run", "-a", *cmd]
    return subprocess.run(cmd, cwd=folder, env=_sumo_env(), capture_output=True, text=True,
                          timeout=120, check=False)


def _trace(path: Path) -> dict[float, dict[str, tuple[float, float]]]:
    """time -> vehicle -> (x, y) of an FCD file."""
    out: dict[float, dict[str, tuple[float, float]]] = {}
    for step in ET.parse(path).getroot().iter("timestep"):
        out[round(float(step.get("time")), 6)] = {
            v.get("id"): (float(v.get("x")), float(v.get("y"))) for v in step.iter("vehicle")}
    return out


def _check_replay(folder: Path, done: subprocess.CompletedProcess[str]) -> None:
    assert done.returncode == 0, done.stderr
    assert not SUMO_MESSAGE.search(done.stderr), done.stderr
    collisions = ET.parse(folder / "replay_collisions.xml").getroot()
    assert list(collisions) == [], [c.attrib for c in collisions]
    run, replay = _trace(folder / "fcd.xml"), _trace(folder / "replay_fcd.xml")
    assert max(replay) == max(run)  # it ends when the trace ends
    for time, vehicles in run.items():
        if time == min(run):
            continue  # the insertion step: the device places vehicles from the next step on
        assert set(replay[time]) == set(vehicles), time
        for vid, (x, y) in vehicles.items():
            rx, ry = replay[time][vid]
            assert abs(rx - x) <= 0.011 and abs(ry - y) <= 0.011, (time, vid)


@pytest.mark.parametrize("name", list(RUNS))
def test_replay_plays_the_trace_cleanly_and_stops_with_it(run_dirs, name):
    folder = run_dirs[name]
    _check_replay(folder, _replay(folder, "sumo"))


@pytest.mark.skipif(shutil.which("xvfb-run") is None and not os.environ.get("DISPLAY"),
                    reason="needs a display or xvfb-run for sumo-gui")
def test_replay_in_sumo_gui(run_dirs):
    folder = run_dirs["traffic_dense"]
    _check_replay(folder, _replay(folder, "sumo-gui", "--start", "--quit-on-end"))
