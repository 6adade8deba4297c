"""`sumo-lc sweep` without --out resumes in a folder named by its content; a scenario whose
seeds cannot differ is warned about."""

from pathlib import Path

import pytest

from sumo_lc.cli.main import main
from sumo_lc.cli.sweep import sweep_folder
from sumo_lc.sweep.spec import SweepSpec, parse_seeds


def _spec(**changes) -> SweepSpec:
    base = dict(scenarios=("traffic_dense",), seeds=parse_seeds("0-9"),
                controllers=("bezier-variable",), grid=(), overrides=())
    return SweepSpec(**{**base, **changes})


def test_the_default_folder_is_named_by_the_sweeps_content():
    assert sweep_folder(None, _spec()) == sweep_folder(None, _spec())
    assert sweep_folder(None, _spec()).name.startswith("traffic_dense_")
    for other in (_spec(seeds=parse_seeds("0-8")), _spec(controllers=("quintic",)),
                  _spec(overrides=("simulation.duration=5",))):
        assert sweep_folder(None, other) != sweep_folder(None, _spec())
    assert sweep_folder("mine", _spec()) == Path("results/sweeps/mine")


@pytest.mark.slow
def test_a_seed_invariant_scenario_is_warned_about(results_dir: Path,
                                                   capsys: pytest.CaptureFixture[str]):
    argv = ["sweep", "--scenario", "closing_follower", "--seeds", "0-1", "--set",
            "simulation.fcd=false", "--set", "simulation.duration=2", "--progress", "off",
            "--jobs", "1"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "note: scenario closing_follower (base) has no random element: its 2 seeds" in err
    assert main(argv) == 0  # the same command, no --out: the same folder, nothing to run
    assert "0 run, 2 already done" in capsys.readouterr().out
    assert len(list((results_dir / "sweeps").iterdir())) == 1


@pytest.mark.slow  # a real one-job sweep
def test_more_jobs_than_cores_is_said_and_no_more_workers_than_jobs_start(
        tmp_path, sweep_cli, capsys) -> None:
    import os

    assert sweep_cli(tmp_path / "sw", seeds="0", jobs=1000) == 0
    err = capsys.readouterr().err
    cores = os.cpu_count() or 1
    assert (f"sumo-lc: note: --jobs 1000 is more than the {cores} core(s): workers beyond the "
            "cores share them") in err
    assert "this sweep starts 1" in err and "on local with 1 worker(s)" in err
