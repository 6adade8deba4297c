"""A user's controller in the folder they work in (``mypkg/planner.py``, the README's example)
loads through the installed ``sumo-lc`` console script, in ``run`` and in ``sweep``: the
console script does not put the current folder on ``sys.path`` as ``python -m`` does."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "controllers" / "example_planner.py"
CONSOLE_SCRIPT = Path(sys.executable).parent / "sumo-lc"


@pytest.fixture
def user_folder(tmp_path: Path) -> Path:
    (tmp_path / "mypkg").mkdir()
    (tmp_path / "mypkg" / "__init__.py").write_text("")
    shutil.copy(EXAMPLE, tmp_path / "mypkg" / "planner.py")
    return tmp_path


def _sumo_lc(folder: Path, *args: str) -> subprocess.CompletedProcess[str]:
    assert CONSOLE_SCRIPT.exists(), "the package is not installed in this environment"
    return subprocess.run([str(CONSOLE_SCRIPT), *args], cwd=folder, capture_output=True,
                          text=True, timeout=300, check=False)


def test_run_loads_a_controller_from_the_current_folder(user_folder: Path) -> None:
    done = _sumo_lc(user_folder, "run", "--scenario", "case2_36kmh", "--controller",
                    "mypkg.planner:ChangeAtOnce", "--out", "run", "--no-figures",
                    "--set", "simulation.fcd=false", "--set", "simulation.duration=6")
    assert done.returncode == 0, done.stderr
    kpis = pd.read_csv(user_folder / "run" / "kpis.csv")
    assert kpis["controller"].iloc[0] == "mypkg.planner:ChangeAtOnce"


@pytest.mark.slow  # a sweep through the console script (run's case is the fast one)
def test_sweep_loads_a_controller_from_the_current_folder(user_folder: Path) -> None:
    done = _sumo_lc(user_folder, "sweep", "--scenario", "case2_36kmh", "--seeds", "0",
                    "--controller", "mypkg.planner:ChangeAtOnce", "--jobs", "1", "--out",
                    "./sw", "--progress", "off", "--set", "simulation.fcd=false",
                    "--set", "simulation.duration=6")
    assert done.returncode == 0, done.stderr
    runs = pd.read_csv(user_folder / "sw" / "runs.csv")
    assert list(runs["status"]) == ["ok"], runs.get("error")


def test_a_module_not_in_the_folder_is_still_one_line(user_folder: Path) -> None:
    done = _sumo_lc(user_folder, "run", "--scenario", "case2_36kmh", "--controller",
                    "otherpkg.planner:ChangeAtOnce", "--no-figures")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "cannot import module 'otherpkg.planner': No module named 'otherpkg'" in done.stderr
