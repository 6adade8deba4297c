"""Real sweeps in SUMO: the ``sumo-lc sweep`` entry point end to end, a worker killed mid-job,
Ctrl-C and SIGTERM on a running sweep, and the Dask executor. The bookkeeping itself (resume,
retry, interrupts, ordering) is tested without SUMO in test_runner.py."""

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
from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.sweep.local_executor import LocalExecutor
from sumo_lc.sweep.runner import run_sweep
from sumo_lc.sweep.spec import SweepError, SweepSpec, plan_sweep
from sumo_lc.sweep.store import SweepStore

pytestmark = pytest.mark.slow  # real sweeps of several runs each: pytest -m slow

FAST = ["--set", "simulation.fcd=false"]
"""Every sweep here: no FCD files (nothing replays runs)."""
WALL_CLOCK = ("wall_time", "solve_time", "plan_time", "real_time", "worker", "finished_at")
"""Columns (by substring) that measure the machine, not the run: left out when comparing."""
TWO = ["--controller", "bezier-variable", "--controller", "sumo-lc2013"]
LC_PARTNER = "bezier-variable@lc2013-no-sublane"


def _deterministic(frame: pd.DataFrame) -> pd.DataFrame:
    machine = [c for c in frame.columns if any(w in c for w in WALL_CLOCK)]
    return frame.drop(columns=machine).reset_index(drop=True)


@pytest.mark.parametrize("n_seeds", [
    3, pytest.param(20, marks=pytest.mark.slow, id="20-seeds")])
def test_a_sweep_then_everything_is_skipped_then_its_report(tmp_path: Path, sweep_cli, n_seeds: int,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sweep"
    seeds = f"0-{n_seeds - 1}"
    assert sweep_cli(out, *TWO, seeds=seeds) == 0
    runs = pd.read_csv(out / "runs.csv")
    # bezier-variable also runs in sumo-lc2013's world, to pair with it
    assert len(runs) == 3 * n_seeds and set(runs["status"]) == {RowStatus.OK.value}
    assert set(runs["outcome"]) == {Outcome.COMPLETED.value}
    assert runs.groupby("controller")["seed"].apply(sorted).map(list).to_dict() == {
        "bezier-variable": list(range(n_seeds)), LC_PARTNER: list(range(n_seeds)),
        "sumo-lc2013": list(range(n_seeds))}
    assert set(runs.loc[runs["controller"] == LC_PARTNER, "world"]) == {"lc2013-no-sublane"}
    assert len(list((out / "rows").glob("*.json"))) == 3 * n_seeds
    for controller in ("bezier-variable", "sumo-lc2013"):  # each as it ran
        text = (out / "scenarios" / f"case2_36kmh__base__{controller}.toml").read_text()
        assert f'controller = "{controller}"' in text
    assert f"--seeds {seeds}" in (out / "command.txt").read_text()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "rows").iterdir()}
    capsys.readouterr()
    assert sweep_cli(out, *TWO, seeds=seeds) == 0
    assert f"0 run, {3 * n_seeds} already done" in capsys.readouterr().out
    assert {p.name: p.stat().st_mtime_ns for p in (out / "rows").iterdir()} == stamps
    assert len(pd.read_csv(out / "runs.csv")) == 3 * n_seeds
    # and its report (the numbers are tested on hand-made tables in tests/report)
    assert main(["report", str(out), "--no-plots", "--bootstrap-resamples", "50"]) == 0
    summary = pd.read_csv(out / "summary.csv")
    assert summary["controller"].tolist() == ["bezier-variable", LC_PARTNER, "sumo-lc2013"]
    assert summary["n_ok"].tolist() == [n_seeds] * 3
    paired = pd.read_csv(out / "paired.csv")
    same_world = paired[(paired["controller_a"] == LC_PARTNER)
                        & (paired["controller_b"] == "sumo-lc2013")
                        & (paired["kpi"] == "lane_change_duration_s")]
    assert not same_world.empty and set(same_world["n_pairs"]) == {n_seeds}
    # the two of different worlds are not paired, and the report says why
    assert paired[(paired["controller_a"] == "bezier-variable")
                  & (paired["controller_b"] == "sumo-lc2013")].empty
    printed = capsys.readouterr().out
    assert ("missing pairs: case2_36kmh at base: bezier-variable ran in sublane-sl2015, "
            "sumo-lc2013 in lc2013-no-sublane") in printed
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert f"| case2_36kmh | base | bezier-variable | {n_seeds}/{n_seeds}" in md  # (seed-invariant)


@pytest.mark.slow  # a real sweep (the logic is tested on a fake executor)
def test_infeasible_plans_are_rows_real_failures_are_recorded(
    tmp_path: Path, sweep_cli, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    grid = ["--grid", "road.network=two_lane.net.xml,missing.net.xml",
            "--grid", "leader.gap=12,30"]
    assert sweep_cli(out, *grid, scenario="case1_72kmh", seeds="0-1") == 1
    runs = pd.read_csv(out / "runs.csv", keep_default_na=False)
    assert len(runs) == 8
    failed = runs[runs["status"] == RowStatus.FAILED]
    assert set(failed["road.network"]) == {"missing.net.xml"} and len(failed) == 4
    assert all("SumoStartError" in e and "missing.net.xml" in e for e in failed["error"])
    ok = runs[runs["status"] == RowStatus.OK].set_index("leader.gap")
    assert set(ok.loc[12, "outcome"]) == {Outcome.INFEASIBLE_PLAN.value}
    assert set(ok.loc[30, "outcome"]) == {Outcome.COMPLETED.value}
    row = json.loads((out / "rows" / f"{failed['job_id'].iloc[0]}.json").read_text())
    assert "Traceback" in row["traceback"]
    capsys.readouterr()
    assert sweep_cli(out, *grid, "--retry-failed", scenario="case1_72kmh", seeds="0-1") == 1
    assert "4 run, 4 already done, 4 failed" in capsys.readouterr().out


@pytest.mark.slow  # kills a real SUMO worker (the bookkeeping is tested on a fake executor)
def test_a_worker_that_dies_fails_its_job_only() -> None:
    plan = plan_sweep(SweepSpec(("case2_36kmh",), tuple(range(3)),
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
    assert [r.status for r in results] == [RowStatus.OK, RowStatus.FAILED, RowStatus.OK]
    assert "WorkerDied" in results[1].error and "signal 9" in results[1].error
    assert results[0].worker != results[2].worker  # a new worker took over


SEEDS = "0-3"
N_JOBS = 12
"""4 seeds x (the two controllers of TWO and sumo-lc2013's same-world partner, LC_PARTNER)."""


def _cli_command(out: Path) -> list[str]:
    return [sys.executable, "-c", "import sys; from sumo_lc.cli.main import main; "
            "sys.exit(main(sys.argv[1:]))", "sweep", "--scenario", "case2_36kmh",
            "--seeds", SEEDS, *TWO, "--jobs", "2", "--out", str(out), "--progress", "off",
            *FAST]


def _interrupt_after_rows(out: Path, sig: signal.Signals, rows: int = 2
                          ) -> tuple[subprocess.CompletedProcess[str], pd.DataFrame]:
    """Start a sweep in a subprocess, send ``sig`` once ``rows`` rows exist; its result and
    the rows it kept (checked to be whole, ok, and left by no surviving worker)."""
    proc = subprocess.Popen(_cli_command(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "rows").glob("*.json"))) >= rows:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Resume with" in err
    kept = pd.read_csv(out / "runs.csv")
    assert stdout.startswith(f"{len(kept)} run, 0 already done")  # the summary tells the truth
    assert rows <= len(kept) < N_JOBS
    assert len(list((out / "rows").glob("*.json"))) == len(kept)
    assert not [p for p in (out / "rows").iterdir() if p.suffix != ".json"]
    assert set(kept["status"]) == {RowStatus.OK.value}
    for worker in set(kept["worker"]):  # no worker outlives the sweep
        pid = int(worker.rpartition(":")[2])
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(
            f"/proc/{pid}/stat").read_text().split()[2]
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, err), kept


@pytest.mark.slow  # real workers; the interrupt bookkeeping runs on a fake executor
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_sweep_and_keeps_finished_rows(tmp_path: Path,
                                                          sig: signal.Signals) -> None:
    _interrupt_after_rows(tmp_path / "sweep", sig)


@pytest.mark.slow
def test_an_interrupted_sweep_resumes(tmp_path: Path) -> None:
    """Ctrl-C, then the same command in a new process runs exactly the missing jobs (the
    resume logic itself is tested without SUMO in test_runner.py)."""
    out = tmp_path / "sweep"
    _, kept = _interrupt_after_rows(out, signal.SIGINT)
    resumed = subprocess.run(_cli_command(out), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{N_JOBS - len(kept)} run, {len(kept)} already done, 0 failed" in resumed.stdout
    final = pd.read_csv(out / "runs.csv")
    assert len(final) == N_JOBS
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


@pytest.mark.slow
def test_local_and_dask_executors_give_identical_rows(tmp_path: Path, sweep_cli,
                                                      dask_cluster) -> None:
    args = ["--controller", "bezier-variable", "--controller", "sumo-sl2015",
            "--set", "traffic.flow_lane1_vph=1200", "--set", "simulation.warmup=30"]
    assert sweep_cli(tmp_path / "local", *args, seeds="0-2") == 0
    assert sweep_cli(tmp_path / "dask", *args, "--executor", "dask", "--scheduler",
                     dask_cluster.scheduler_address, seeds="0-2") == 0
    local = pd.read_csv(tmp_path / "local" / "runs.csv")
    dask = pd.read_csv(tmp_path / "dask" / "runs.csv")
    assert len(local) == 6
    pd.testing.assert_frame_equal(_deterministic(local), _deterministic(dask))
    workers = {w.rpartition(":")[2] for w in dask["worker"]}
    assert workers <= {str(p) for p in _worker_pids(dask_cluster)}
    # resumable the same way, here on a LocalCluster of its own (no --scheduler)
    assert sweep_cli(tmp_path / "dask", *args, "--executor", "dask", seeds="0-3") == 0
    resumed = pd.read_csv(tmp_path / "dask" / "runs.csv")
    assert len(resumed) == 8
    assert set(resumed[resumed["seed"] == 3]["worker"]).isdisjoint(dask["worker"])


def _worker_pids(cluster) -> set[int]:
    distributed = pytest.importorskip("distributed")
    with distributed.Client(cluster) as client:
        return set(client.run(os.getpid).values())


def test_dask_workers_with_several_threads_are_refused(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from sumo_lc.sweep.dask_executor import DaskExecutor  # needs distributed to import

    plan = plan_sweep(SweepSpec(("case2_36kmh",), (0,)))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=":0") as cluster:
        store = SweepStore(tmp_path)
        store.prepare(plan, ["test"])
        with pytest.raises(SweepError, match="--nthreads 1"):
            run_sweep(plan, DaskExecutor(cluster.scheduler_address, 1), store, progress=False)
    assert store.statuses() == {}

