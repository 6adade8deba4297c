"""Sweeps: parsing and validation, the durable store, and real sweeps in SUMO through the
``sumo-lc`` entry point (local process pool and Dask), with failures, worker deaths,
SIGINT and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.cli.main import main
from sumo_lc.sweep.local_executor import LocalExecutor
from sumo_lc.sweep.runner import run_sweep
from sumo_lc.sweep.spec import (
    GridAxis,
    GridPoint,
    SweepError,
    SweepSpec,
    grid_points,
    parse_grid_axis,
    parse_seeds,
    plan_sweep,
)
from sumo_lc.sweep.store import SweepStore, atomic_write_text, rows_frame

FAST = ["--set", "simulation.fcd=false"]
"""Every test sweep: no FCD files (nothing here replays runs)."""
WALL_CLOCK = ("wall_time", "solve_time", "plan_time", "real_time", "worker", "finished_at")
"""Columns (by substring) that measure the machine, not the run: left out when comparing."""


def _sweep(out: Path, *extra: str, seeds: str = "0-3", jobs: int = 2) -> int:
    return main(["sweep", "--scenario", "case2_36kmh", "--seeds", seeds, "--jobs", str(jobs),
                 "--out", str(out), "--progress", "off", *FAST, *extra])


def _deterministic(frame: pd.DataFrame) -> pd.DataFrame:
    machine = [c for c in frame.columns if any(w in c for w in WALL_CLOCK)]
    return frame.drop(columns=machine).reset_index(drop=True)


# ------------------------------------------------------------------------ parsing, validation


@pytest.mark.parametrize(("text", "seeds"), [
    ("0-4", (0, 1, 2, 3, 4)), ("1,5,9", (1, 5, 9)), ("0-2,20-21", (0, 1, 2, 20, 21)),
    ("7", (7,)), ("3,1,2-3", (1, 2, 3)), (" 0 - 1 ", (0, 1)),
])
def test_parse_seeds(text: str, seeds: tuple[int, ...]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-2", "1,,2", "-1", "0-", f"0-{2**31}"])
def test_parse_seeds_rejects(text: str) -> None:
    with pytest.raises(SweepError, match="--seeds"):
        parse_seeds(text)


def test_grid_axes_parse_as_toml_values_and_multiply() -> None:
    flow = parse_grid_axis("traffic.flow_lane1_vph=0,600,1200")
    mode = parse_grid_axis("planner.velocity_mode=variable,constant")
    assert flow == GridAxis("traffic.flow_lane1_vph", (0, 600, 1200))
    assert mode.values == ("variable", "constant")
    points = grid_points([flow, mode])
    assert len(points) == 6
    assert points[1].grid_id == "traffic.flow_lane1_vph=0;planner.velocity_mode=constant"
    assert grid_points([]) == (GridPoint(),)
    assert GridPoint().grid_id == "base"
    for bad in ("leader.gap", "leader.gap=", "=1,2"):
        with pytest.raises(SweepError, match="--grid"):
            parse_grid_axis(bad)
    with pytest.raises(SweepError, match="--seeds"):
        parse_grid_axis("simulation.seed=1,2")
    with pytest.raises(SweepError, match="twice"):
        grid_points([flow, flow])


def test_plan_orders_jobs_seed_major_with_stable_distinct_ids() -> None:
    spec = SweepSpec(("case2_36kmh",), (0, 1), ("bezier-variable", "sumo-lc2013"),
                     (parse_grid_axis("leader.gap=25,30"),))
    plan = plan_sweep(spec)
    assert len(plan.jobs) == 8 and len(plan.cases) == 2
    assert [j.seed for j in plan.jobs] == [0] * 4 + [1] * 4
    assert len({j.job_id for j in plan.jobs}) == 8
    assert plan.cases[1].scenario.leader.gap == 30
    assert [j.job_id for j in plan_sweep(spec).jobs] == [j.job_id for j in plan.jobs]


def test_every_problem_is_reported_at_once_before_anything_runs(tmp_path, capsys) -> None:
    out = tmp_path / "never"
    code = main(["sweep", "--scenario", "case2_36kmh", "--scenario", "no_such_case",
                 "--seeds", "0-1", "--controller", "bezier-magic",
                 "--grid", "leader.gap=30,-5", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1, err  # one message
    assert "no_such_case" in err and "bezier-magic" in err and "leader.gap" in err
    assert not out.exists()


def test_scheduler_needs_the_dask_executor(tmp_path, capsys) -> None:
    assert _sweep(tmp_path / "s", "--scheduler", "tcp://127.0.0.1:1") == 2
    assert "--executor dask" in capsys.readouterr().err


# ------------------------------------------------------------------------ store


def test_rows_are_atomic_files_and_merge_in_key_order(tmp_path) -> None:
    store = SweepStore(tmp_path)
    store.rows_dir.mkdir(parents=True)
    for seed, job_id in ((2, "b"), (1, "a")):
        store.write_row({"job_id": job_id, "scenario": "s", "grid_id": "leader.gap=30",
                         "leader.gap": 30, "controller": "c", "seed": seed, "status": "ok",
                         "outcome": "completed", "error": "", "min_ttc_leader_s": float(seed),
                         "traceback": ""})
    (store.rows_dir / ".x.json.123.tmp").write_text("{half a row")  # an interrupted write
    assert store.statuses() == {"a": "ok", "b": "ok"}
    store.merge()
    runs = pd.read_csv(store.runs_csv)
    assert list(runs["seed"]) == [1, 2]
    assert list(runs.columns[:7]) == ["job_id", "scenario", "grid_id", "leader.gap",
                                      "controller", "seed", "status"]
    assert "traceback" not in runs.columns
    atomic_write_text(tmp_path / "f.txt", "one")
    atomic_write_text(tmp_path / "f.txt", "two")
    assert (tmp_path / "f.txt").read_text() == "two"
    assert not list(tmp_path.glob(".f.txt.*"))
    assert rows_frame([]).empty


def test_resuming_with_a_changed_scenario_is_refused(tmp_path) -> None:
    spec = SweepSpec(("case2_36kmh",), (0,))
    SweepStore(tmp_path).prepare(plan_sweep(spec), ["sumo-lc", "sweep"])
    changed = SweepSpec(("case2_36kmh",), (0,), overrides=("leader.gap=31",))
    with pytest.raises(SweepError, match="resolves differently"):
        SweepStore(tmp_path).prepare(plan_sweep(changed), ["sumo-lc", "sweep"])
    SweepStore(tmp_path).prepare(plan_sweep(SweepSpec(("case2_36kmh",), (0, 1))), ["again"])
    assert len((tmp_path / "command.txt").read_text().splitlines()) == 2
    assert json.loads((tmp_path / "sweep.json").read_text())["seeds"] == "0-1"


# ------------------------------------------------------------------------ real sweeps


def test_twenty_seeds_two_controllers_then_everything_is_skipped(tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    assert _sweep(out, "--controller", "bezier-variable", "--controller", "sumo-lc2013",
                  seeds="0-19") == 0
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 40 and set(runs["status"]) == {"ok"}
    assert runs.groupby("controller")["seed"].apply(sorted).map(list).to_dict() == {
        "bezier-variable": list(range(20)), "sumo-lc2013": list(range(20))}
    assert len(list((out / "rows").glob("*.json"))) == 40
    assert (out / "scenarios" / "case2_36kmh__base.toml").is_file()
    assert "--seeds 0-19" in (out / "command.txt").read_text()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "rows").iterdir()}
    capsys.readouterr()
    assert _sweep(out, "--controller", "bezier-variable", "--controller", "sumo-lc2013",
                  seeds="0-19") == 0
    assert "0 run, 40 already done" in capsys.readouterr().out
    assert {p.name: p.stat().st_mtime_ns for p in (out / "rows").iterdir()} == stamps
    assert len(pd.read_csv(out / "runs.csv")) == 40


def test_infeasible_plans_are_rows_real_failures_are_recorded(tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    grid = ["--grid", "road.network=two_lane.net.xml,missing.net.xml",
            "--grid", "leader.gap=12,30"]
    code = main(["sweep", "--scenario", "case1_72kmh", "--seeds", "0-1", "--jobs", "2",
                 "--out", str(out), "--progress", "off", *FAST, *grid])
    assert code == 1
    runs = pd.read_csv(out / "runs.csv", keep_default_na=False)
    assert len(runs) == 8
    failed = runs[runs["status"] == "failed"]
    assert set(failed["road.network"]) == {"missing.net.xml"} and len(failed) == 4
    assert all("SumoStartError" in e and "missing.net.xml" in e for e in failed["error"])
    ok = runs[runs["status"] == "ok"].set_index("leader.gap")
    assert set(ok.loc[12, "outcome"]) == {"infeasible_plan"}
    assert set(ok.loc[30, "outcome"]) == {"completed"}
    row = json.loads((out / "rows" / f"{failed['job_id'].iloc[0]}.json").read_text())
    assert "Traceback" in row["traceback"]
    capsys.readouterr()
    assert main(["sweep", "--scenario", "case1_72kmh", "--seeds", "0-1", "--jobs", "2",
                 "--out", str(out), "--progress", "off", *FAST, *grid, "--retry-failed"]) == 1
    assert "4 run, 4 already done, 4 failed" in capsys.readouterr().out


def test_a_worker_that_dies_fails_its_job_only(tmp_path) -> None:
    plan = plan_sweep(SweepSpec(("case2_36kmh",), tuple(range(5)),
                                overrides=("simulation.fcd=false",)))
    results = []
    killer: threading.Timer | None = None
    for result in LocalExecutor(1).run(plan.jobs):
        results.append(result)
        if len(results) == 1:  # the worker now runs job 2 (about 0.6 s): kill it mid-run
            pid = int(result.worker.rpartition(":")[2])
            killer = threading.Timer(0.25, os.kill, (pid, signal.SIGKILL))
            killer.start()
    assert killer is not None
    killer.join()
    assert [r.job_id for r in results] == [j.job_id for j in plan.jobs]
    assert [r.status for r in results] == ["ok", "failed", "ok", "ok", "ok"]
    assert "WorkerDied" in results[1].error and "signal 9" in results[1].error
    assert results[0].worker != results[2].worker  # a new worker took over


def _cli_command(out: Path, seeds: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from sumo_lc.cli.main import main; "
            "sys.exit(main(sys.argv[1:]))", "sweep", "--scenario", "case2_36kmh",
            "--seeds", seeds, "--controller", "bezier-variable", "--controller",
            "sumo-lc2013", "--jobs", "2", "--out", str(out), "--progress", "off", *FAST]


def test_sigint_keeps_finished_rows_and_the_sweep_resumes(tmp_path) -> None:
    out = tmp_path / "sweep"
    proc = subprocess.Popen(_cli_command(out, "0-14"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "rows").glob("*.json"))) >= 4:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Resume with" in err
    kept = pd.read_csv(out / "runs.csv")
    assert stdout.startswith(f"{len(kept)} run, 0 already done")  # the summary tells the truth
    assert 4 <= len(kept) < 30
    assert len(list((out / "rows").glob("*.json"))) == len(kept)
    assert not [p for p in (out / "rows").iterdir() if p.suffix != ".json"]
    assert set(kept["status"]) == {"ok"}
    for worker in set(kept["worker"]):  # no worker outlives the sweep
        pid = int(worker.rpartition(":")[2])
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(
            f"/proc/{pid}/stat").read_text().split()[2]
    resumed = subprocess.run(_cli_command(out, "0-14"), capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{30 - len(kept)} run, {len(kept)} already done, 0 failed" in resumed.stdout
    final = pd.read_csv(out / "runs.csv")
    assert len(final) == 30
    before = kept.set_index("job_id")["finished_at_utc"]
    assert (final.set_index("job_id").loc[before.index, "finished_at_utc"] == before).all()


# ------------------------------------------------------------------------ Dask


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    yield cluster
    cluster.close()


def test_local_and_dask_executors_give_identical_rows(tmp_path, dask_cluster) -> None:
    args = ["--controller", "bezier-variable", "--controller", "sumo-sl2015",
            "--set", "traffic.flow_lane1_vph=1200", "--set", "simulation.warmup=30"]
    assert _sweep(tmp_path / "local", *args, seeds="0-2") == 0
    assert _sweep(tmp_path / "dask", *args, "--executor", "dask", "--scheduler",
                  dask_cluster.scheduler_address, seeds="0-2") == 0
    local = pd.read_csv(tmp_path / "local" / "runs.csv")
    dask = pd.read_csv(tmp_path / "dask" / "runs.csv")
    assert len(local) == 6
    pd.testing.assert_frame_equal(_deterministic(local), _deterministic(dask))
    workers = {w.rpartition(":")[2] for w in dask["worker"]}
    assert workers <= {str(p) for p in _worker_pids(dask_cluster)}
    # resumable the same way, here on a LocalCluster of its own (no --scheduler)
    assert _sweep(tmp_path / "dask", *args, "--executor", "dask", seeds="0-3") == 0
    resumed = pd.read_csv(tmp_path / "dask" / "runs.csv")
    assert len(resumed) == 8
    assert set(resumed[resumed["seed"] == 3]["worker"]).isdisjoint(dask["worker"])


def _worker_pids(cluster) -> set[int]:
    from distributed import Client

    with Client(cluster) as client:
        return set(client.run(os.getpid).values())


def test_dask_workers_with_several_threads_are_refused(tmp_path) -> None:
    distributed = pytest.importorskip("distributed")
    from sumo_lc.sweep.dask_executor import DaskExecutor

    plan = plan_sweep(SweepSpec(("case2_36kmh",), (0,)))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=":0") as cluster:
        store = SweepStore(tmp_path)
        store.prepare(plan, ["test"])
        with pytest.raises(SweepError, match="--nthreads 1"):
            run_sweep(plan, DaskExecutor(cluster.scheduler_address, 1), store, progress=False)
    assert store.statuses() == {}
