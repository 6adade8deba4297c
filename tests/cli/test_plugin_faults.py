"""A user's controller that fails, run through the installed ``sumo-lc`` console script: one
``sumo-lc:`` line naming the controller and what went wrong, a non-zero exit, no traceback
(``sys.exit`` inside ``step()`` and infinite recursion included)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

CONSOLE_SCRIPT = Path(sys.executable).parent / "sumo-lc"
PLUGINS = '''
import sys
from sumo_lc.controllers import Action, ControllerSummary, EgoModel


class Base:
    ego_model = EgoModel.SUMO_SL2015

    def reset(self, setup):
        pass

    def step(self, obs):
        return Action.watch()

    def summary(self):
        return ControllerSummary()


class StepNone(Base):
    def step(self, obs):
        return None


class StepText(Base):
    def step(self, obs):
        return "left"


class SummaryNone(Base):
    def summary(self):
        return None


class ResetRaises(Base):
    def reset(self, setup):
        raise ValueError("no lane")


class StepRaises(Base):
    def step(self, obs):
        return 1 / 0


class SummaryRaises(Base):
    def summary(self):
        raise KeyError("plan")


class Recursion(Base):
    def step(self, obs):
        return self.step(obs)


class Exits(Base):
    def step(self, obs):
        sys.exit(0)
'''

CASES = [
    ("broken:Base", "controller 'broken:Base': importing module 'broken' raised "
                    "RuntimeError: broken at import"),
    ("plugins:StepNone", "controller 'plugins:StepNone': step() returned NoneType"),
    ("plugins:Exits", "controller 'plugins:Exits': step() raised SystemExit (sys.exit(0))"),
    pytest.param("plugins:StepText", "step() returned str ('left')", marks=pytest.mark.slow),
    pytest.param("plugins:SummaryNone", "summary() returned NoneType", marks=pytest.mark.slow),
    pytest.param("plugins:ResetRaises", "reset() raised ValueError: no lane",
                 marks=pytest.mark.slow),
    pytest.param("plugins:StepRaises", "step() raised ZeroDivisionError: division by zero",
                 marks=pytest.mark.slow),
    pytest.param("plugins:SummaryRaises", "summary() raised KeyError: 'plan'",
                 marks=pytest.mark.slow),
    pytest.param("plugins:Recursion", "step() raised RecursionError (infinite recursion)",
                 marks=pytest.mark.slow),
]


@pytest.mark.parametrize("controller, said", CASES)
def test_a_failing_plugin_is_one_line_naming_it(tmp_path: Path, controller: str,
                                                said: str) -> None:
    (tmp_path / "plugins.py").write_text(PLUGINS)
    (tmp_path / "broken.py").write_text("raise RuntimeError('broken at import')\n")
    done = subprocess.run(
        [str(CONSOLE_SCRIPT), "run", "--scenario", "case2_36kmh", "--controller", controller,
         "--out", "run", "--no-figures", "--set", "simulation.fcd=false",
         "--set", "simulation.duration=2"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith("sumo-lc:")]
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert len(lines) == 1 and said in lines[0], done.stderr


@pytest.mark.slow  # a Dask LocalCluster
def test_sys_exit_in_a_dask_sweep_is_a_failed_row_without_noise(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    (tmp_path / "plugins.py").write_text(PLUGINS)
    done = subprocess.run(
        [str(CONSOLE_SCRIPT), "sweep", "--scenario", "case2_36kmh", "--seeds", "0-1",
         "--controller", "plugins:Exits", "--executor", "dask", "--jobs", "1", "--out", "./sw",
         "--progress", "off", "--set", "simulation.fcd=false", "--set", "simulation.duration=1"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.splitlines()) <= 4, done.stderr
    runs = (tmp_path / "sw" / "runs.csv").read_text()
    assert runs.count("step() raised SystemExit (sys.exit(0))") == 2
