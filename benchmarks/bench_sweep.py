"""Sweep throughput: runs per minute, parallel efficiency and per-job overhead.

    python benchmarks/bench_sweep.py        # 200 jobs of traffic_dense, 1 and 2 workers
    python benchmarks/bench_sweep.py --jobs 1,2 --n 200 --controller bezier-variable
    python benchmarks/bench_sweep.py --estimate-controllers 4 --estimate-seeds 1000

For each worker count W the same N jobs (N seeds of one scenario, one controller by default)
run through the real sweep machinery (LocalExecutor, durable row files, merge) into a
temporary folder. Reported:

* runs per minute, and parallel efficiency ``T(1) / (W T(W))``;
* worker start-up (spawn, imports, ControllerCache): paid once per worker, not per job;
* per-job time split: the control loop (``loop_wall_time_s``), the rest of ``run_scenario``
  (route file, SUMO start and insertion, KPIs: ``wall_time_s - loop_wall_time_s``), the
  worker's own overhead (``job_wall_time_s - wall_time_s``) and the sweep machinery seen by
  the parent (dispatch, pickling, fsync'ed row files, idle tail:
  ``(W T(W) - sum job_wall_time_s) / N``);
* the cost of a sweep of ``--estimate-seeds`` seeds x ``--estimate-controllers`` controllers
  of the scenario on this machine, from the mean job time per controller measured on
  ``--estimate-sample`` seeds, and its disk footprint.

Writes the table of the timed sweeps, with the start-up and the estimate as notes, to
``docs/results/sweep.md`` (:func:`doc_table.write_table`). The machine's load average is
given before and after: other processes on the cores distort every number.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

import pandas as pd
from doc_table import load_average, options_note, write_table

from sumo_lc.sweep.local_executor import LocalExecutor, start_workers
from sumo_lc.sweep.runner import run_sweep
from sumo_lc.sweep.spec import SweepSpec, plan_sweep
from sumo_lc.sweep.store import SweepStore

ALL_CONTROLLERS = ("bezier-variable", "bezier-constant", "quintic", "sumo-lc2013", "sumo-sl2015")


@dataclasses.dataclass(frozen=True)
class Measured:
    """One timed sweep."""

    workers: int
    n_jobs: int
    elapsed_s: float
    failed: int
    loop_s: float
    run_rest_s: float
    worker_rest_s: float
    job_s: float
    bytes_per_row: float

    @property
    def runs_per_min(self) -> float:
        return 60.0 * self.n_jobs / self.elapsed_s

    @property
    def machinery_s(self) -> float:
        """Per job: worker-seconds of the sweep not spent inside a job."""
        return (self.workers * self.elapsed_s - self.job_s * self.n_jobs) / self.n_jobs


def timed_sweep(scenario: str, seeds: range, controllers: tuple[str, ...], workers: int,
                overrides: tuple[str, ...], root: Path) -> tuple[Measured, pd.DataFrame]:
    """Run the sweep in a fresh folder under ``root``; time it."""
    plan = plan_sweep(SweepSpec((scenario,), tuple(seeds), controllers, (), overrides))
    store = SweepStore(root / f"w{workers}_{len(plan.jobs)}_{time.monotonic_ns()}")
    store.prepare(plan, ["bench_sweep"])
    start = time.perf_counter()
    outcome = run_sweep(plan, LocalExecutor(workers), store, progress=False)
    elapsed = time.perf_counter() - start
    runs = pd.read_csv(store.runs_csv)
    ok = runs[runs["status"] == "ok"]
    size = sum(p.stat().st_size for p in store.rows_dir.glob("*.json"))
    return Measured(
        workers=workers, n_jobs=len(plan.jobs), elapsed_s=elapsed, failed=outcome.failed,
        loop_s=float(ok["loop_wall_time_s"].mean()),
        run_rest_s=float((ok["wall_time_s"] - ok["loop_wall_time_s"]).mean()),
        worker_rest_s=float((ok["job_wall_time_s"] - ok["wall_time_s"]).mean()),
        job_s=float(runs["job_wall_time_s"].mean()),
        bytes_per_row=size / max(1, len(runs))), runs


def worker_startup_s(repeats: int = 3) -> float:
    """Mean time to spawn one worker until it has imported everything and built its cache."""
    ctx = mp.get_context("spawn")
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        (worker,) = start_workers(ctx, 1)
        times.append(time.perf_counter() - start)
        worker.stop(terminate=False)
    return sum(times) / len(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="traffic_dense")
    parser.add_argument("--n", type=int, default=200, help="jobs per timed sweep")
    parser.add_argument("--jobs", default="1,2", help="worker counts to time")
    parser.add_argument("--controller", action="append", help="default bezier-variable")
    parser.add_argument("--set", dest="overrides", action="append",
                        default=["simulation.fcd=false"])
    parser.add_argument("--estimate-seeds", type=int, default=1000)
    parser.add_argument("--estimate-controllers", type=int, default=len(ALL_CONTROLLERS),
                        choices=range(1, len(ALL_CONTROLLERS) + 1))
    parser.add_argument("--estimate-sample", type=int, default=25,
                        help="seeds per controller measured for the estimate (0: skip)")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args(argv)
    controllers = tuple(args.controller or ("bezier-variable",))
    workers = [int(w) for w in args.jobs.split(",")]
    overrides = tuple(args.overrides)
    out: dict[str, object] = {"scenario": args.scenario, "cores": os.cpu_count(),
                              "load_before": os.getloadavg()}
    print(f"load average before: {os.getloadavg()}")
    startup = worker_startup_s()
    out["worker_startup_s"] = startup
    print(f"worker start-up (spawn + imports + ControllerCache): {startup:.2f} s, once per "
          "worker")
    seeds = range(max(1, args.n // len(controllers)))
    results: dict[int, Measured] = {}
    rows: list[list[object]] = []
    notes = [f"Scenario {args.scenario}, controllers {', '.join(controllers)}, "
             f"`--set {' --set '.join(overrides)}`; load average before: {load_average()}.",
             f"Worker start-up (spawn, imports, ControllerCache): {startup:.2f} s, once per "
             "worker."]
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        for w in workers:
            m, _ = timed_sweep(args.scenario, seeds, controllers, w, overrides, Path(tmp))
            results[w] = m
            eff = (results[workers[0]].elapsed_s * workers[0] / (w * m.elapsed_s)
                   if workers[0] in results else float("nan"))
            print(f"W={w}: {m.n_jobs} jobs in {m.elapsed_s:.1f} s = {m.runs_per_min:.0f} "
                  f"runs/min, efficiency {eff:.1%}, failed {m.failed}")
            print(f"   per job: loop {m.loop_s:.3f} s, rest of run_scenario (routes, SUMO "
                  f"start, insertion, KPIs) {m.run_rest_s:.3f} s, worker overhead "
                  f"{m.worker_rest_s * 1e3:.1f} ms, sweep machinery {m.machinery_s * 1e3:.1f} "
                  f"ms (worker-seconds per job outside jobs), row file {m.bytes_per_row:.0f} B")
            rows.append([w, m.n_jobs, f"{m.elapsed_s:.1f} s", f"{m.runs_per_min:.0f}",
                         f"{eff:.0%}", f"{m.loop_s:.3f}", f"{m.run_rest_s:.3f}",
                         f"{m.worker_rest_s * 1e3:.1f}", f"{m.machinery_s * 1e3:.1f}",
                         m.failed])
            out[f"W{w}"] = {**dataclasses.asdict(m), "runs_per_min": m.runs_per_min,
                            "efficiency": eff, "machinery_s": m.machinery_s}
        if args.estimate_sample > 0:
            chosen = ALL_CONTROLLERS[:args.estimate_controllers]
            w = max(workers)
            m, runs = timed_sweep(args.scenario, range(args.estimate_sample), chosen, w,
                                  overrides, Path(tmp))
            per_controller = runs.groupby("controller")["job_wall_time_s"].mean()
            eff = min(1.0, out[f"W{w}"]["efficiency"]) if f"W{w}" in out else 1.0
            work = args.estimate_seeds * float(per_controller.sum())
            total = work / (w * eff) + startup
            print(f"mean job time per controller ({args.estimate_sample} seeds): "
                  + ", ".join(f"{c} {t:.3f} s" for c, t in per_controller.items()))
            print(f"estimate: {args.estimate_seeds} seeds x {len(chosen)} controllers = "
                  f"{args.estimate_seeds * len(chosen)} jobs of {args.scenario} on {w} "
                  f"workers: {total / 60:.1f} min ({work / 60:.1f} worker-min), "
                  f"{args.estimate_seeds * len(chosen) * m.bytes_per_row / 1e6:.1f} MB of rows")
            out["estimate"] = {"seeds": args.estimate_seeds, "controllers": list(chosen),
                               "per_controller_s": per_controller.to_dict(),
                               "workers": w, "total_min": total / 60}
            notes.append(
                f"Mean job time per controller ({args.estimate_sample} seeds): "
                + ", ".join(f"{c} {t:.2f} s" for c, t in per_controller.items())
                + f"; so {args.estimate_seeds} seeds x {len(chosen)} controllers "
                f"({args.estimate_seeds * len(chosen)} jobs) of {args.scenario} on {w} workers "
                f"would take about {total / 60:.0f} min ({work / 60:.0f} worker-min, "
                f"{args.estimate_seeds * len(chosen) * m.bytes_per_row / 1e6:.1f} MB of rows; "
                "estimated from the measured job times).")
    out["load_after"] = os.getloadavg()
    print(f"load average after: {os.getloadavg()}")
    notes.append(f"Load average after: {load_average()}. {options_note(parser, args)}")
    write_table("sweep", ("workers", "jobs", "wall time", "runs per minute",
                          "parallel efficiency", "control loop per job [s]",
                          "rest of the run per job [s]", "worker overhead per job [ms]",
                          "sweep machinery per job [ms]", "failed"), rows,
                notes="\n\n".join(notes))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
