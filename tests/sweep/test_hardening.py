"""Sweeps that must not lie (issue 13): a full disk, corrupt row files, two sweeps in one
folder, failed rows left from before, duplicate grid values, huge seed ranges, and workers
outliving a killed sweep. Canned executors (no SUMO) except where a real sweep is the point."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import socket
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Iterable, Iterator
from pathlib import Path

import pandas as pd
import pytest
from cli.bad_inputs import SWEEP, CannotPrepare, finished_sweep, small_sweep_plan, tmpfs

import sumo_lc.sweep.store as store_module
from sumo_lc.cli import sweep as cli_sweep
from sumo_lc.cli.main import main
from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.sweep.runner import JobResult, failed_result, pending_jobs, run_sweep
from sumo_lc.sweep.spec import (
    MAX_JOBS,
    GridAxis,
    Job,
    SweepError,
    SweepSpec,
    parse_grid_axis,
    parse_seeds,
    plan_sweep,
)
from sumo_lc.sweep.store import CorruptRow, SweepLockedError, SweepStore

PAD = "x" * 1500
"""Ballast in each canned row, so that a small disk fills after a few rows."""


def canned(job: Job) -> JobResult:
    """An ok result that depends on the job only."""
    return JobResult(job.job_id, RowStatus.OK,
                     {"outcome": Outcome.COMPLETED.value, "min_ttc_leader_s": 1.0 + job.seed,
                      "pad": PAD}, job_wall_time_s=0.01, worker="canned:1")


@dataclasses.dataclass
class Canned:
    """An executor answering every job at once with :func:`canned` (records what it ran)."""

    ran: list[str] = dataclasses.field(default_factory=list)

    def run(self, jobs: Iterable[Job]) -> Iterator[JobResult]:
        for job in jobs:
            self.ran.append(job.job_id)
            yield canned(job)


def _with_canned(monkeypatch: pytest.MonkeyPatch) -> Canned:
    executor = Canned()
    monkeypatch.setattr(cli_sweep, "_executor", lambda args, jobs: executor)
    return executor


def _said(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("sumo-lc:")]


# ------------------------------------------------------------------ a full disk (item 8)


def _sweep_argv(out: Path, seeds: str) -> list[str]:
    return ["sweep", "--scenario", "case2_36kmh", "--seeds", seeds, "--jobs", "1",
            "--progress", "off", "--out", str(out)]


def _check_rows(rows: Path) -> int:
    """Every file in rows/ is a whole row of its own job; how many there are."""
    names = sorted(p.name for p in rows.iterdir())
    assert all(n.endswith(".json") and not n.startswith(".") for n in names), names
    for name in names:
        assert json.loads((rows / name).read_text())["job_id"] == name.removesuffix(".json")
    return len(names)


def test_a_full_disk_keeps_every_finished_row_and_says_why(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 64 KB tmpfs fills after a few rows: exit 1, one line naming the file and the cause,
    every row written is whole; once there is room the same command finishes the rest."""
    _with_canned(monkeypatch)
    disk = tmp_path / "disk"
    out = disk / "sweep"
    try:
        with tmpfs(disk, size="64k"):
            code = main(_sweep_argv(out, "0-39"))
            stdout, err = capsys.readouterr()
            kept = _check_rows(out / "rows")
            subprocess.run(["mount", "-o", "remount,size=8m", str(disk)], check=True)
            again = main(_sweep_argv(out, "0-39"))
            stdout2, _ = capsys.readouterr()
            final = _check_rows(out / "rows")
    except CannotPrepare as why:
        pytest.skip(str(why))
    assert code == 1
    said = _said(err)
    assert len(said) == 1 and "Traceback" not in err, err
    assert "cannot write the row: No space left on device" in said[0]
    assert f"{out / 'rows'}/" in said[0] and "rerun the same command to resume" in said[0]
    assert 0 < kept < 40 and stdout.startswith(f"{kept} run, 0 already done")
    assert again == 0 and stdout2.startswith(f"{40 - kept} run, {kept} already done")
    assert final == 40


def test_a_failing_write_mid_sweep_is_one_line_without_a_tmpfs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same without root: the 4th write of a row fails with ENOSPC."""
    _with_canned(monkeypatch)
    real = store_module.atomic_write_text
    calls = {"rows": 0}

    def fill_up(path: Path, text: str) -> None:
        if path.parent.name == "rows":
            calls["rows"] += 1
            if calls["rows"] > 3:
                raise OSError(errno.ENOSPC, "No space left on device")
        real(path, text)

    monkeypatch.setattr(store_module, "atomic_write_text", fill_up)
    out = tmp_path / "sweep"
    assert main(_sweep_argv(out, "0-9")) == 1
    stdout, err = capsys.readouterr()
    said = _said(err)
    assert len(said) == 1 and "No space left on device" in said[0] and "rows/" in said[0]
    assert _check_rows(out / "rows") == 3 and stdout.startswith("3 run, 0 already done")
    assert len(pd.read_csv(out / "runs.csv")) == 3  # merged: the rows that exist


# ------------------------------------------------------------------ corrupt rows (item 9)


CORRUPT = {
    "truncated": b'{"job_id": "',
    "empty object": b"{}",
    "a list": b"[1,2]",
    "not UTF-8": b"\xff\xfe{}",
    "another job's row": None,  # filled in below: the other job's row under this name
    "no valid status": None,
}


def _corrupt_one(folder: Path, kind: str) -> tuple[SweepStore, Path, bytes]:
    """A finished two-job sweep in ``folder`` whose first row is damaged as ``kind``."""
    finished_sweep(folder)
    store = SweepStore(folder)
    first, second = (store.row_path(j.job_id) for j in small_sweep_plan().jobs)
    data = CORRUPT[kind]
    if kind == "another job's row":
        data = second.read_bytes()
    elif kind == "no valid status":
        row = json.loads(first.read_text())
        data = json.dumps({**row, "status": "maybe"}).encode()
    assert data is not None
    first.write_bytes(data)
    (folder / "runs.csv").unlink()
    return store, first, data


@pytest.mark.parametrize("kind", list(CORRUPT))
def test_report_names_a_corrupt_row_sets_it_aside_and_counts_it_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    _, bad, data = _corrupt_one(tmp_path / "sweep", kind)
    assert main(["report", str(tmp_path / "sweep"), "--no-plots",
                 "--bootstrap-resamples", "20"]) == 0
    said = _said(capsys.readouterr().err)
    assert len(said) == 1 and said[0].startswith(f"sumo-lc: warning: {bad}: corrupt row file")
    assert said[0].endswith(f"set aside as {bad.name}.corrupt; its job counts as missing")
    assert not bad.exists() and Path(f"{bad}.corrupt").read_bytes() == data  # not deleted
    assert len(pd.read_csv(tmp_path / "sweep" / "runs.csv")) == 1
    assert pd.read_csv(tmp_path / "sweep" / "summary.csv")["n"].tolist() == [1]


@pytest.mark.parametrize("retry", [False, True], ids=["resume", "retry-failed"])
def test_resume_and_retry_rerun_the_job_of_a_corrupt_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    retry: bool,
) -> None:
    _, bad, _ = _corrupt_one(tmp_path / "sweep", "truncated")
    executor = _with_canned(monkeypatch)
    argv = [*SWEEP, "--out", str(tmp_path / "sweep"), *(["--retry-failed"] if retry else [])]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert executor.ran == [bad.name.removesuffix(".json")]
    assert out.startswith("1 run, 1 already done, 0 failed, 0 missing")
    assert len(_said(err)) == 1 and "corrupt row file" in err
    assert json.loads(bad.read_text())["status"] == "ok" and Path(f"{bad}.corrupt").is_file()


def test_a_second_corrupt_copy_does_not_overwrite_the_first(tmp_path: Path) -> None:
    store = SweepStore(tmp_path, on_corrupt=lambda c: found.append(c))
    found: list[CorruptRow] = []
    store.rows_dir.mkdir()
    path = store.row_path("abc")
    for data in (b"{", b"["):
        path.write_bytes(data)
        assert store.status_of("abc") is None
    assert [c.moved_to.name for c in found if c.moved_to] == ["abc.json.corrupt",
                                                            "abc.json.corrupt.2"]
    assert Path(f"{path}.corrupt").read_bytes() == b"{"


# ------------------------------------------------------------------ one sweep per folder (10)


def test_a_second_sweep_in_a_locked_folder_says_who_holds_it(tmp_path: Path) -> None:
    tmp_path.joinpath("sweep").mkdir()
    store = SweepStore(tmp_path / "sweep")
    with (store.locked(["sumo-lc", "sweep", "--seeds", "0-9"]),
          pytest.raises(SweepLockedError) as caught,
          SweepStore(tmp_path / "sweep").locked(["again"])):
        pass
    message = str(caught.value)
    assert f"pid {os.getpid()} on {socket.gethostname()}, started 20" in message
    assert "sumo-lc sweep --seeds 0-9" in message and "use another --out" in message
    with store.locked(["later"]):  # released at the end of the block
        pass


def test_the_lock_dies_with_its_process(tmp_path: Path) -> None:
    (tmp_path / "sweep").mkdir()
    code = ("import sys, time\nfrom pathlib import Path\n"
            "from sumo_lc.sweep.store import SweepStore\n"
            "with SweepStore(Path(sys.argv[1])).locked(['holder']):\n"
            "    print('held', flush=True)\n    time.sleep(600)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "sweep")],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with (pytest.raises(SweepLockedError, match=f"pid {holder.pid} on"),
              SweepStore(tmp_path / "sweep").locked(["second"])):
            pass
    finally:
        holder.kill()  # kill -9: no chance to clean up
        holder.wait(timeout=30)
    with SweepStore(tmp_path / "sweep").locked(["third"]):
        pass


@pytest.mark.slow  # a real sweep (the logic is tested on a fake executor)
def test_two_identical_real_sweeps_run_every_job_once(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    argv = [sys.executable, "-c", "import sys; from sumo_lc.cli.main import main; "
            "sys.exit(main(sys.argv[1:]))", "sweep", "--scenario", "case2_36kmh", "--seeds",
            "0-3", "--jobs", "1", "--progress", "off", "--set", "simulation.fcd=false",
            "--out", str(out)]
    first = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        lock = out / "sweep.lock"
        while time.monotonic() < deadline and not (lock.is_file() and lock.read_text()):
            time.sleep(0.05)  # until the first sweep holds the lock and says who it is
        second = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    finally:
        stdout, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert second.returncode == 2
    said = _said(second.stderr)
    assert len(said) == 1
    assert f"another sweep is running in this folder (pid {first.pid} " in said[0]
    assert "Traceback" not in second.stderr
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 4 and runs["job_id"].is_unique
    assert stdout.startswith("4 run, 0 already done")


# ------------------------------------------------------------------ failed rows remain (11)


def test_a_plain_rerun_with_failed_rows_says_so_and_exits_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    finished_sweep(tmp_path / "sweep", failed_seeds=(0, 1))
    executor = _with_canned(monkeypatch)
    argv = [*SWEEP, "--out", str(tmp_path / "sweep")]
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert executor.ran == []
    assert out.startswith("0 run, 2 already done (2 of them failed), 0 failed, 0 missing")
    said = _said(err)
    assert len(said) == 1 and said[0].startswith("sumo-lc: 2 failed row(s) remain")
    assert "--retry-failed" in said[0]
    assert main([*argv, "--retry-failed"]) == 0  # now they succeed
    assert capsys.readouterr().out.startswith("2 run, 0 already done, 0 failed")


def test_the_outcome_counts_the_failed_rows_kept(tmp_path: Path) -> None:
    plan = small_sweep_plan()
    store = SweepStore(tmp_path)
    store.prepare(plan, ["test"])
    first = run_sweep(plan, _FailSeed(1), store, progress=False)
    assert (first.ran, first.failed, first.failed_kept, first.failed_rows) == (2, 1, 0, 1)
    second = run_sweep(plan, _FailSeed(1), store, progress=False)
    assert (second.ran, second.skipped, second.failed_kept, second.failed_rows) == (0, 2, 1, 1)


@dataclasses.dataclass
class _FailSeed:
    seed: int

    def run(self, jobs: Iterable[Job]) -> Iterator[JobResult]:
        for job in jobs:
            yield (failed_result(job, "RuntimeError: boom") if job.seed == self.seed
                   else canned(job))


# ------------------------------------------------------------------ duplicate grid values (12)


@pytest.mark.parametrize(("text", "message"), [
    ("leader.gap=25,25", "25 is given twice"),
    ("leader.gap=25,25.0", "25 and 25.0 are the same value"),
    ("leader.gap=25,30,25.0", "25 and 25.0 are the same value"),
    ("planner.velocity_mode=constant,constant", "constant is given twice"),
    ("simulation.ssm=true,true", "true is given twice"),
])
def test_duplicate_grid_values_are_refused(text: str, message: str) -> None:
    with pytest.raises(SweepError, match="^--grid " + text.replace(".", r"\.") + ": ") as e:
        parse_grid_axis(text)
    assert message in str(e.value) and "give each value once" in str(e.value)


def test_values_of_different_types_are_not_duplicates() -> None:
    assert GridAxis("k", (1, True)).values == (1, True)
    assert GridAxis("k", ("1", 1)).values == ("1", 1)


def test_a_duplicate_grid_is_one_line_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*SWEEP, "--grid", "leader.gap=25,25", "--out", str(tmp_path / "s")]) == 2
    assert len(_said(capsys.readouterr().err)) == 1 and not (tmp_path / "s").exists()


# ------------------------------------------------------------------ memory (item 6)


def test_a_billion_seeds_are_four_numbers() -> None:
    tracemalloc.start()
    seeds = parse_seeds("0-999999999")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 100_000
    assert (len(seeds), seeds[0], seeds[-1], seeds[123_456_789]) == (
        10**9, 0, 999_999_999, 123_456_789)
    assert str(seeds) == "0-999999999" and 5 in seeds and 10**9 not in seeds
    assert parse_seeds("5-9,0-2,3") == (0, 1, 2, 3, 5, 6, 7, 8, 9)


def test_a_sweep_over_the_limit_is_refused_with_its_size() -> None:
    with pytest.raises(SweepError, match=r"^the sweep cannot start: 1,000,002 jobs \(500,001 "
                                         r"seed\(s\) x 1 scenario x grid point\(s\) x 2 "):
        plan_sweep(SweepSpec(("case2_36kmh",), parse_seeds("0-500000"),
                             ("bezier-variable", "sumo-sl2015")))


def test_a_million_jobs_are_planned_and_counted_in_little_memory(tmp_path: Path) -> None:
    spec = SweepSpec(("case2_36kmh",), parse_seeds("0-499999"),
                     ("bezier-variable", "sumo-sl2015"))
    plan = plan_sweep(spec)  # the controllers are built once before tracing
    tracemalloc.start()
    plan = plan_sweep(spec)
    store = SweepStore(tmp_path)
    store.prepare(plan, ["test"])
    todo = pending_jobs(plan, store, retry_failed=False)
    first_jobs = [job for _, job in zip(range(3), todo, strict=False)]
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(plan.jobs) == len(todo) == MAX_JOBS
    assert peak < 8 * 2**20, f"{peak / 2**20:.1f} MB"  # 1 MB of marks, no Job objects
    assert [(j.seed, j.controller) for j in first_jobs] == [
        (0, "bezier-variable"), (0, "sumo-sl2015"), (1, "bezier-variable")]
    last = plan.jobs[-1]
    assert (last.seed, last.controller) == (499_999, "sumo-sl2015")


def test_pending_jobs_look_job_by_job_with_rows_on_disk(tmp_path: Path) -> None:
    finished_sweep(tmp_path / "sweep", failed_seeds=(1,))
    store = SweepStore(tmp_path / "sweep")
    plan = small_sweep_plan()
    assert list(pending_jobs(plan, store, retry_failed=False)) == []
    retry = pending_jobs(plan, store, retry_failed=True)
    assert [j.seed for j in retry] == [1] and len(retry) == 1
    store.row_path(plan.jobs[0].job_id).unlink()
    assert [j.seed for j in pending_jobs(plan, store, retry_failed=True)] == [0, 1]


# ------------------------------------------------------------------ a killed sweep (item 4)


@pytest.mark.slow  # a real sweep (the logic is tested on a fake executor)
def test_workers_of_a_killed_sweep_exit_without_a_traceback(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    argv = [sys.executable, "-c", "import sys; from sumo_lc.cli.main import main; "
            "sys.exit(main(sys.argv[1:]))", "sweep", "--scenario", "case2_36kmh", "--seeds",
            "0-9", "--jobs", "2", "--progress", "off", "--set", "simulation.fcd=false",
            "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not list((out / "rows").glob("*.json")):
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.kill()  # kill -9 of the main process: its workers are mid-job
    _, err = proc.communicate(timeout=180)  # EOF once every worker has closed stderr
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_merging_in_chunks_gives_the_same_table(tmp_path: Path) -> None:
    """runs.csv built a few rows at a time equals the table of all rows at once (columns
    missing from a chunk, NaN, bools, strings)."""
    store = SweepStore(tmp_path)
    store.rows_dir.mkdir()
    for i in range(7):
        row = {"job_id": f"j{i}", "scenario": "s", "grid_id": f"leader.gap={20 + i}",
               "leader.gap": 20 + i, "controller": "c", "seed": i % 3,
               "status": "ok" if i % 2 else "failed", "outcome": "", "error": "",
               "a": float("nan") if i < 3 else i / 3, "flag": i == 4, "traceback": "T" * 50,
               "job_wall_time_s": 0.5, "worker": "w", "finished_at_utc": "t"}
        if i % 3 == 0:
            row["only_some"] = i
        store.write_row(row)
    whole = store_module.rows_frame(store.rows()).to_csv(index=False)
    chunked = store_module.frame_of_chunks(store.row_chunks(size=2)).to_csv(index=False)
    assert chunked == whole
    store.merge()
    assert (tmp_path / "runs.csv").read_text() == whole
