"""Sweep memory against sweep size: planning and pending jobs, 1e2 .. 1e6 jobs, no SUMO.

    python benchmarks/bench_sweep_memory.py                 # 1e2, 1e3, ..., 1e6 jobs
    python benchmarks/bench_sweep_memory.py --sizes 100,1000000 --run-up-to 10000

Each point runs in a fresh Python process and reports the growth of its peak RSS
(``ru_maxrss``) over the same process after the imports and a one-job warm-up plan (so the
libraries and the controller build are not counted), and the wall time, of:

* ``plan``: :func:`~sumo_lc.sweep.spec.plan_sweep` of ``case2_36kmh`` x N seeds (parsed from
  ``0-(N-1)``, a :class:`~sumo_lc.sweep.spec.SeedSet`) and ``len(plan.jobs)``;
* ``pending``: the same, then the sweep folder prepared, the pending jobs computed
  (:func:`~sumo_lc.sweep.runner.pending_jobs`, empty folder) and every pending job pulled
  and hashed (``job_id``) as an executor pulls them;
* ``eager``: for comparison, every :class:`Job` in a tuple plus a ``job_id -> Job`` table;
* ``run``: a whole :func:`~sumo_lc.sweep.runner.run_sweep` with a canned executor (no SUMO:
  each job answers at once), durable row files, merge into ``runs.csv``; only up to
  ``--run-up-to`` jobs (each row is an fsync'ed file).

Writes its table to ``docs/results/sweep_memory.md`` (:func:`doc_table.write_table`).
The row files and the merged table (``runs.csv``, the report) do grow with the number of
finished jobs: they hold the results. ``MAX_JOBS`` (a million) bounds them.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from doc_table import load_average, options_note, write_table

DEFAULT_SIZES = (100, 1_000, 10_000, 100_000, 1_000_000)
MODES = ("plan", "pending", "eager", "run")


def _rss_mb() -> float:
    """Peak RSS of this process so far [MB] (ru_maxrss is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure_here(n_jobs: int, mode: str) -> dict[str, float]:
    """One point in this process: ``{"rss_mb", "time_s"}`` (growth of the peak RSS [MB])."""
    from sumo_lc.kpi.outcomes import Outcome, RowStatus
    from sumo_lc.sweep.runner import JobResult, pending_jobs, run_sweep
    from sumo_lc.sweep.spec import Job, SweepSpec, parse_seeds, plan_sweep
    from sumo_lc.sweep.store import SweepStore

    def spec(n: int) -> SweepSpec:
        return SweepSpec(("case2_36kmh",), parse_seeds(f"0-{n - 1}"),
                         overrides=("simulation.fcd=false",))

    class Canned:
        """Answers each job at once with a fixed ok result."""

        def run(self, jobs: Iterable[Job]) -> Iterator[JobResult]:
            for job in jobs:
                yield JobResult(job.job_id, RowStatus.OK,
                                {"outcome": Outcome.COMPLETED.value, "min_ttc_leader_s": 1.0},
                                job_wall_time_s=0.0, worker="canned:1")

    plan_sweep(spec(1))  # imports, scenario loading and the controller build, not counted
    base = _rss_mb()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-memory-") as tmp:
        plan = plan_sweep(spec(n_jobs))
        assert len(plan.jobs) == n_jobs
        if mode == "pending":
            store = SweepStore(Path(tmp))
            store.prepare(plan, ["bench"])
            todo = pending_jobs(plan, store, retry_failed=False)
            n = sum(1 for job in todo if job.job_id)
            assert n == n_jobs
        elif mode == "eager":
            jobs = tuple(plan.jobs)
            by_id = {job.job_id: job for job in jobs}
            assert len(by_id) == n_jobs
        elif mode == "run":
            store = SweepStore(Path(tmp))
            store.prepare(plan, ["bench"])
            outcome = run_sweep(plan, Canned(), store, progress=False)
            assert outcome.ran == n_jobs
    return {"rss_mb": _rss_mb() - base, "time_s": time.perf_counter() - t0}


def measure(n_jobs: int, mode: str, timeout_s: float) -> dict[str, float] | None:
    """:func:`measure_here` in a fresh child process; ``None`` if it failed or timed out."""
    cmd = [sys.executable, __file__, "--one", str(n_jobs), mode]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                              check=False)
    except subprocess.TimeoutExpired:
        return None
    if done.returncode != 0:
        print(done.stderr[-2000:], file=sys.stderr)
        return None
    return json.loads(done.stdout.splitlines()[-1])


def _cell(r: dict[str, float] | None) -> str:
    return "-" if r is None else f"{r['rss_mb']:.1f} MB, {r['time_s']:.2f} s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)),
                        help="sweep sizes [jobs], comma-separated")
    parser.add_argument("--run-up-to", type=int, default=10_000,
                        help="largest size measured with a whole canned run_sweep")
    parser.add_argument("--timeout", type=float, default=600.0, help="per point [s]")
    parser.add_argument("--one", nargs=2, metavar=("N", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure_here(int(args.one[0]), args.one[1])))
        return 0
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    load_before = load_average()
    rows = []
    for n in sizes:
        cells = [_cell(measure(n, mode, args.timeout))
                 if mode != "run" or n <= args.run_up_to else "-" for mode in MODES]
        rows.append([f"{n:,}", *cells])
        print(f"{n:,} jobs: done", file=sys.stderr, flush=True)
    write_table("sweep_memory", ("jobs", "plan", "plan + pending + pull every job",
                                 "eager: every Job and a job_id table",
                                 "whole run, canned executor"), rows,
                notes=f"Growth of peak RSS and wall time, a fresh process per point. Load "
                f"average before: {load_before}. {options_note(parser, args)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
