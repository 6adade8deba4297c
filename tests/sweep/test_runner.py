"""``run_sweep``'s bookkeeping with a fake executor (canned results, no SUMO, no workers):
rows, ordering, failed jobs, resume, ``retry_failed``, interrupts and executor errors."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.config.scenario import Scenario
from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.sweep.runner import (
    Executor,
    JobResult,
    SweepOutcome,
    failed_result,
    pending_jobs,
    run_sweep,
)
from sumo_lc.sweep.spec import GridCase, GridPoint, Job, SweepPlan, SweepSpec
from sumo_lc.sweep.store import SweepStore

CONTROLLERS = ("bezier-variable", "sumo-lc2013")
SEEDS = (0, 1, 2)
GRID = GridPoint((("leader.gap", 30),))


def _plan(scenario: Scenario, seeds: Sequence[int] = SEEDS) -> SweepPlan:
    """A plan made by hand as ``plan_sweep`` makes it: seed-major, one grid point."""
    spec = SweepSpec((scenario.name,), tuple(seeds), CONTROLLERS)
    jobs = tuple(Job(scenario.name, GRID, c, s, scenario) for s in seeds for c in CONTROLLERS)
    return SweepPlan(spec, (GridCase(scenario.name, GRID, scenario),), jobs)


def ok_result(job: Job) -> JobResult:
    """A finished run: its outcome and KPIs depend on the job only (deterministic)."""
    return JobResult(job.job_id, RowStatus.OK,
                     {"scenario": job.scenario_name, "seed": job.seed,
                      "controller": job.controller, "outcome": Outcome.COMPLETED.value,
                      "min_ttc_leader_s": 1.0 + job.seed, "mpc_fallbacks": 0},
                     job_wall_time_s=0.25, worker="fake:1")


@dataclasses.dataclass
class FakeExecutor:
    """An :class:`Executor` that answers each job with ``answer(job)``, in ``order`` (plan
    order, or reversed: workers finish in any order), optionally raising ``stop`` after
    ``stop_after`` results. Records every call's jobs and whether its iterator was closed."""

    answer: Callable[[Job], JobResult] = ok_result
    reverse: bool = False
    stop_after: int | None = None
    stop: BaseException = dataclasses.field(default_factory=KeyboardInterrupt)
    calls: list[list[Job]] = dataclasses.field(default_factory=list)
    closed: int = 0

    def run(self, jobs: Iterable[Job]) -> Iterator[JobResult]:
        jobs = list(jobs)  # as a real executor would, though one at a time
        self.calls.append(jobs)
        try:
            for i, job in enumerate(reversed(jobs) if self.reverse else jobs):
                if self.stop_after is not None and i == self.stop_after:
                    raise self.stop
                yield self.answer(job)
        finally:
            self.closed += 1


def _store(tmp_path: Path, plan: SweepPlan) -> SweepStore:
    store = SweepStore(tmp_path / "sweep")
    store.prepare(plan, ["sumo-lc", "sweep", "--test"])
    return store


@pytest.fixture(scope="module")
def scenario(load_case) -> Scenario:
    return load_case("case2_36kmh", "simulation.fcd=false")


def test_the_fake_is_an_executor() -> None:
    executor: Executor = FakeExecutor()
    assert list(executor.run([])) == []


def test_every_job_becomes_one_row_sorted_by_key(scenario: Scenario, tmp_path: Path) -> None:
    plan = _plan(scenario)
    store = _store(tmp_path, plan)
    executor = FakeExecutor(reverse=True)
    outcome = run_sweep(plan, executor, store, progress=False)
    assert dataclasses.replace(outcome, wall_time_s=0.0) == SweepOutcome(
        total=6, skipped=0, ran=6, failed=0, interrupted=False, wall_time_s=0.0)
    assert outcome.missing == 0
    assert executor.calls == [list(plan.jobs)]  # the plan's (seed-major) order
    assert executor.closed == 1
    runs = pd.read_csv(store.runs_csv)
    assert list(zip(runs["controller"], runs["seed"], strict=True)) == [
        (c, s) for c in CONTROLLERS for s in SEEDS]
    assert list(runs.columns[:9]) == ["job_id", "scenario", "grid_id", "leader.gap",
                                      "controller", "seed", "status", "outcome", "error"]
    assert list(runs.columns[-3:]) == ["job_wall_time_s", "worker", "finished_at_utc"]
    assert set(runs["status"]) == {RowStatus.OK.value}
    assert set(runs["outcome"]) == {Outcome.COMPLETED.value}
    assert runs["min_ttc_leader_s"].tolist() == [1.0, 2.0, 3.0] * 2
    assert sorted(runs["job_id"]) == sorted(j.job_id for j in plan.jobs)
    assert store.statuses() == dict.fromkeys((j.job_id for j in plan.jobs), RowStatus.OK)


def _fails_on_seed(seed: int) -> Callable[[Job], JobResult]:
    def answer(job: Job) -> JobResult:
        if job.seed != seed:
            return ok_result(job)
        return dataclasses.replace(failed_result(job, "RuntimeError: boom", 0.1, "fake:2"),
                                   traceback="Traceback (most recent call last): ...")
    return answer


def test_failed_jobs_are_rows_with_their_error(scenario: Scenario, tmp_path: Path) -> None:
    plan = _plan(scenario)
    store = _store(tmp_path, plan)
    outcome = run_sweep(plan, FakeExecutor(_fails_on_seed(1)), store, progress=False)
    assert (outcome.ran, outcome.failed, outcome.interrupted) == (6, 2, False)
    runs = pd.read_csv(store.runs_csv, keep_default_na=False)
    failed = runs[runs["status"] == RowStatus.FAILED]
    assert failed["seed"].tolist() == [1, 1]
    assert set(failed["error"]) == {"RuntimeError: boom"}
    assert set(failed["outcome"]) == {""} and set(failed["min_ttc_leader_s"]) == {""}
    assert "traceback" not in runs.columns  # kept in the row file only
    row = json.loads((store.rows_dir / f"{failed['job_id'].iloc[0]}.json").read_text())
    assert row["traceback"].startswith("Traceback") and row["status"] == "failed"


def test_an_interrupt_keeps_the_rows_and_the_rerun_does_the_rest(
    scenario: Scenario, tmp_path: Path
) -> None:
    plan = _plan(scenario)
    store = _store(tmp_path, plan)
    first = FakeExecutor(stop_after=2)
    outcome = run_sweep(plan, first, store, progress=False)
    assert (outcome.ran, outcome.skipped, outcome.failed, outcome.missing) == (2, 0, 0, 4)
    assert outcome.interrupted
    assert first.closed == 1  # the executor was stopped
    kept = pd.read_csv(store.runs_csv)  # merged at the interrupt
    assert len(kept) == 2 and set(kept["job_id"]) == {j.job_id for j in plan.jobs[:2]}
    stamps = {p.name: p.stat().st_mtime_ns for p in store.rows_dir.iterdir()}

    second = FakeExecutor()
    outcome = run_sweep(plan, second, store, progress=False)
    assert second.calls == [list(plan.jobs[2:])]  # only the missing jobs, in plan order
    assert (outcome.ran, outcome.skipped, outcome.missing, outcome.interrupted) == (
        4, 2, 0, False)
    assert {p.name: p.stat().st_mtime_ns for p in store.rows_dir.iterdir()
            if p.name in stamps} == stamps  # finished rows are never rewritten
    assert len(pd.read_csv(store.runs_csv)) == 6

    third = FakeExecutor()
    outcome = run_sweep(plan, third, store, progress=False)
    assert third.calls == []  # nothing to do: the executor is not even started
    assert (outcome.ran, outcome.skipped) == (0, 6)


def test_retry_failed_reruns_the_failed_jobs_only(scenario: Scenario, tmp_path: Path) -> None:
    plan = _plan(scenario)
    store = _store(tmp_path, plan)
    run_sweep(plan, FakeExecutor(_fails_on_seed(2)), store, progress=False)
    failed_ids = [j.job_id for j in plan.jobs if j.seed == 2]
    assert list(pending_jobs(plan, store, retry_failed=False)) == []
    assert [j.job_id for j in pending_jobs(plan, store, retry_failed=True)] == failed_ids

    again = FakeExecutor(_fails_on_seed(2))
    outcome = run_sweep(plan, again, store, progress=False)
    assert again.calls == [] and (outcome.ran, outcome.failed) == (0, 0)

    retry = FakeExecutor()  # now they succeed
    outcome = run_sweep(plan, retry, store, retry_failed=True, progress=False)
    assert [[j.job_id for j in call] for call in retry.calls] == [failed_ids]
    assert (outcome.ran, outcome.skipped, outcome.failed) == (2, 4, 0)
    runs = pd.read_csv(store.runs_csv)
    assert len(runs) == 6 and set(runs["status"]) == {RowStatus.OK.value}


def test_an_executor_error_propagates_after_the_rows_are_merged(
    scenario: Scenario, tmp_path: Path
) -> None:
    plan = _plan(scenario)
    store = _store(tmp_path, plan)
    broken = FakeExecutor(stop_after=3, stop=ConnectionError("scheduler gone"))
    with pytest.raises(ConnectionError, match="scheduler gone"):
        run_sweep(plan, broken, store, progress=False)
    assert broken.closed == 1
    assert len(pd.read_csv(store.runs_csv)) == 3
    assert len(pending_jobs(plan, store, retry_failed=False)) == 3


def test_a_result_belongs_to_its_job(scenario: Scenario) -> None:
    a, b = _plan(scenario).jobs[:2]
    with pytest.raises(ValueError, match="does not belong"):
        ok_result(a).to_row(b)
    row = ok_result(a).to_row(a)
    assert (row["job_id"], row["controller"], row["seed"], row["leader.gap"]) == (
        a.job_id, a.controller, a.seed, 30)
    assert row["status"] == RowStatus.OK and row["outcome"] == Outcome.COMPLETED
    assert list(row)[:9] == ["job_id", "scenario", "grid_id", "leader.gap", "controller",
                             "seed", "status", "outcome", "error"]
