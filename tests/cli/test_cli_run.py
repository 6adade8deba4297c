"""`sumo-lc run` through the real entry point: the folder it writes and its one-line errors."""

import argparse
import errno
import os
import shutil
import subprocess
import sys

import pandas as pd
import pytest

import sumo_lc.plots.run
from sumo_lc.cli.main import main


@pytest.fixture(autouse=True)
def _in_a_temporary_folder(results_dir):
    """Every test runs in its own temporary folder: a run refused after its folder is made
    (``results/<scenario>/<stamp>/`` with its INCOMPLETE marker) lands there, not in the
    checkout."""


def test_run_writes_the_folder_and_prints_a_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--scenario", "case1_72kmh", "--seed", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "outcome" in text and "completed" in text and str(out) in text
    kpis = pd.read_csv(out / "kpis.csv")
    for col in ("scenario", "seed", "controller", "outcome", "lane_change_start_s",
                "lane_change_end_s", "lane_change_duration_s", "max_abs_ay_mps2",
                "max_abs_ax_mps2", "rms_lateral_error_m", "max_lateral_error_m",
                "min_ttc_leader_s", "min_gap_m", "real_time_factor"):
        assert col in kpis.columns, col
    assert kpis["seed"].iloc[0] == 3 and kpis["controller"].iloc[0] == "bezier-variable"
    assert (out / "run.png").is_file() and (out / "plan.png").is_file()
    # the numbers are printed before the figures are drawn
    assert text.index("run written to") < text.index("figures: run.png, plan.png")


def test_a_plugin_controller_runs_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "plugin"
    assert main(["run", "--scenario", "case1_72kmh", "--controller",
                 "tests.controllers.example_planner:ChangeAtOnce", "--out", str(out)]) == 0
    kpis = pd.read_csv(out / "kpis.csv")
    assert kpis["controller"].iloc[0] == "tests.controllers.example_planner:ChangeAtOnce"
    assert kpis["outcome"].iloc[0] == "completed"


@pytest.mark.parametrize("name, message", [
    ("bezier-varaible", "unknown controller 'bezier-varaible': one of bezier-variable"),
    ("nosuchpkg.mod:Planner", "cannot import module 'nosuchpkg.mod'"),
    ("tests.controllers.example_planner:Nope", "has no 'Nope'"),
    ("tests.controllers.example_planner:NOT_A_CLASS", "is not a class"),
    ("tests.controllers.example_planner:NoEgoModel", "ego_model must be an EgoModel"),
])
def test_a_bad_controller_is_one_line(name, message, capsys):
    assert main(["run", "--scenario", "case1_72kmh", "--controller", name]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["run", "--scenario", "nope"], "Available: case1_72kmh"),
    (["run", "--scenario", "case1_72kmh", "--set", "leader.gapp=3"], "Did you mean 'gap'"),
    (["run", "--scenario", "case1_72kmh", "--set", "road.network=missing.net.xml"],
     "missing.net.xml"),
    (["run", "--scenario", "case1_72kmh", "--set", "road.lane_width=3.2"], "3.2"),
])
def test_bad_input_is_one_line_and_non_zero(argv, message, capsys):
    assert main(argv) != 0
    err = capsys.readouterr().err
    assert err.startswith("sumo-lc: error:") and err.count("\n") == 1 and message in err
    assert "Traceback" not in err


def test_sumo_failing_to_start_is_one_line(tmp_path, capsys):
    broken = tmp_path / "broken.net.xml"
    broken.write_text("not xml at all")
    assert main(["run", "--scenario", "case1_72kmh", "--set",
                 f'road.network="{broken}"', "--out", str(tmp_path / "o")]) != 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "broken.net.xml" in err


@pytest.mark.slow  # sumo-gui in a virtual X server
@pytest.mark.skipif(shutil.which("xvfb-run") is None and not os.environ.get("DISPLAY"),
                    reason="needs a display or xvfb-run for sumo-gui")
def test_gui_run_in_sumo_gui(tmp_path):
    """--gui drives sumo-gui through TraCI (under a virtual X server when there is none)."""
    cmd = [sys.executable, "-m", "sumo_lc.cli.main", "run", "--scenario", "case1_72kmh", "--gui",
           "--out", str(tmp_path / "gui")]
    if not os.environ.get("DISPLAY"):
        cmd = ["xvfb-run", "-a", *cmd]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    kpis = pd.read_csv(tmp_path / "gui" / "kpis.csv")
    assert kpis["outcome"].iloc[0] == "completed"
    assert kpis["max_pose_discrepancy_m"].iloc[0] < 1e-9


def test_an_infeasible_plan_writes_the_folder_says_why_and_exits_3(tmp_path, capsys):
    out = tmp_path / "infeasible"
    assert main(["run", "--scenario", "case1_72kmh", "--set", "leader.gap=10",
                 "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert err.startswith("sumo-lc: infeasible_plan: infeasible plan (Eq. 13")
    kpis = pd.read_csv(out / "kpis.csv")
    assert kpis["outcome"].iloc[0] == "infeasible_plan"
    assert kpis["outcome_detail"].iloc[0].startswith("infeasible plan (Eq. 13")


@pytest.mark.parametrize("argv, message", [
    (["--set", "planner.velocity_mode=constant"],
     "planner.velocity_mode = 'constant' contradicts the controller bezier-variable"),
    (["--set", "planner.velocity_mode=variable", "--controller", "bezier-constant"],
     "contradicts the controller bezier-constant"),
    (["--set", "simulation.controller=quintic", "--controller", "sumo-lc2013"],
     "--controller sumo-lc2013 contradicts simulation.controller = 'quintic'"),
])
def test_a_key_the_controller_would_override_is_refused(argv, message, capsys):
    assert main(["run", "--scenario", "case1_72kmh", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_the_written_scenario_repeats_the_run_controller_and_name_included(tmp_path):
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["run", "--scenario", "case1_72kmh", "--controller", "bezier-constant",
                 "--set", "simulation.fcd=false", "--out", str(first)]) == 0
    written = (first / "scenario.toml").read_text()
    assert 'controller = "bezier-constant"' in written and 'velocity_mode = "constant"' in written
    assert main(["run", "--scenario", str(first / "scenario.toml"), "--out", str(again)]) == 0
    a, b = (pd.read_csv(d / "timeseries.csv").drop(columns=["solve_time_s"])
            for d in (first, again))
    pd.testing.assert_frame_equal(a, b)
    k = pd.read_csv(again / "kpis.csv")
    assert k["controller"].iloc[0] == "bezier-constant" and k["scenario"].iloc[0] == "case1_72kmh"


def test_a_run_folder_that_cannot_be_finished_stays_marked_incomplete(tmp_path, capsys,
                                                                       monkeypatch):
    def disk_full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "x" / "run.png"))

    monkeypatch.setattr(sumo_lc.plots.run, "write_run_figures", disk_full)
    out = tmp_path / "x"
    assert main(["run", "--scenario", "case1_72kmh", "--set", "simulation.fcd=false",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "INCOMPLETE" in err
    assert (out / "INCOMPLETE").is_file() and (out / "kpis.csv").is_file()
    # a run that finishes leaves no marker
    assert main(["run", "--scenario", "case1_72kmh", "--set", "simulation.fcd=false",
                 "--no-figures", "--out", str(out)]) == 0
    assert not (out / "INCOMPLETE").exists()


@pytest.mark.parametrize("command", ["run", "plan", "plot-family", "list", "keys", "sweep",
                                     "report", "animate", "track"])
def test_every_command_describes_itself_in_help(command: str) -> None:
    from sumo_lc.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.choices[command]
    assert p.description and len(p.description) > 40, command
    for action in p._actions:
        if action.option_strings and action.dest != "help":
            assert action.help, f"{command} {action.option_strings[0]} has no help"


def test_plot_family_out_states_its_default() -> None:
    from sumo_lc.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = next(a for a in sub.choices["plot-family"]._actions if a.dest == "out")
    assert "default plan_family.png" in out.help
