"""Benchmark: wall time of the whole plan (P1 geometry, GA of Eq. 20-23, both SQPs of Eq. 35 and
41) for the paper's cases, against a baseline measured in the same run. Goal: median < 20 ms.

Run: ``python benchmarks/bench_plan.py`` (about 40 s; ``--runs`` sets the runs per case).
Ours and the baseline alternate run by run, so that load elsewhere on the machine hits both.
Writes one markdown table, one row per case, to ``docs/results/plan.md``
(:func:`doc_table.write_table`):

* ours: ``sumo_lc.plan(scenario)`` as shipped, timed ``--runs`` times after 3 warm-ups;
  median, p95, p99 and max [ms], the median time inside the GA and inside the two SQPs
  (measured by wrapping ``ga.minimise`` and ``velocity.optimise``, a microsecond each) and the
  J1 the GA reaches and its number of J1 evaluations;
* baseline: the same plan with the GA replaced by ``scipy.optimize.differential_evolution``
  on the same two genes (x23, lam), box and objective (J1 with the same normalised
  violations of Eq. 22-23, an infeasible individual scored 1e6 (1 + violation), which ranks
  like Deb's rules), scipy's defaults (popsize 15, tol 0.01, best1bin) but ``polish=False``
  and ``vectorized=True`` with deferred updating, so that it gets one NumPy call per
  generation just like our GA: the comparison is of the algorithms, not of Python loops.
  Everything else (P1, both SQPs) is unchanged. Its J1 shows whether it is as good.

The GA is seeded (``planner.ga_seed``), so every run of a case computes the same plan: the
spread is timing noise (the scheduler, the allocator), not the optimiser's luck.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import platform
import time
from collections.abc import Callable, Iterator
from typing import Any
from unittest import mock

import numpy as np
import scipy
from doc_table import options_note, write_table
from scipy.optimize import differential_evolution

import sumo_lc
from sumo_lc.config.scenario import Scenario
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import ga, lane_change, velocity

CASES: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("case 1, 72 km/h, variable", "case1_72kmh", {}),
    ("case 1, 72 km/h, constant", "case1_72kmh", {"planner.velocity_mode": "constant"}),
    ("case 2, 36 km/h, variable", "case2_36kmh", {}),
    ("case 2, 36 km/h, constant", "case2_36kmh", {"planner.velocity_mode": "constant"}),
    ("case 3, D = 25 m", "case3_gap25", {}),
    ("case 3, D = 30 m", "case3_gap30", {}),
    ("case 3, D = 35 m", "case3_gap35", {}),
    ("case 3, leader 30 km/h", "case3_leader30kmh", {}),
    ("case 3, leader 40 km/h", "case3_leader40kmh", {}),
    ("case 3, leader 50 km/h", "case3_leader50kmh", {}),
)
GOAL_MS = 20.0
_INFEASIBLE_SCORE = 1e6


def de_minimise(
    objective: ga.Objective,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    population: int,
    generations: int,
    mutation: float,
    seed: int,
    elite: int = 2,
    seeds: np.ndarray | None = None,
) -> ga.GaResult:
    """Drop-in for :func:`sumo_lc.planning.ga.minimise` by scipy's differential evolution.

    The GA's own settings (population, generations, mutation, elite, seeds) are ignored:
    differential evolution runs with scipy's defaults (see the module docstring).
    """
    evaluations = 0

    def score(x: np.ndarray) -> np.ndarray:  # x: (genes, S) with vectorized=True
        nonlocal evaluations
        pop = np.atleast_2d(x.T)
        cost, violation = objective(pop)
        evaluations += len(pop)
        return np.where(violation > 0, _INFEASIBLE_SCORE * (1.0 + violation), cost)

    result = differential_evolution(
        score, list(zip(lower, upper, strict=True)), seed=seed, polish=False,
        vectorized=True, updating="deferred")
    cost, violation = objective(result.x[None, :])
    return ga.GaResult(genes=np.asarray(result.x), cost=float(cost[0]),
                       violation=float(violation[0]), evaluations=evaluations)


@dataclasses.dataclass
class _Stopwatch:
    """Accumulates the time spent inside wrapped functions during one plan."""

    ga_s: float = 0.0
    sqp_s: float = 0.0
    evaluations: int = 0
    """J1 evaluations of the last GA (or baseline) call."""

    def wrap(self, fn: Callable[..., Any], field: str) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
            finally:
                setattr(self, field, getattr(self, field) + time.perf_counter() - t0)
            if isinstance(out, ga.GaResult):
                self.evaluations = out.evaluations
            return out

        return timed


@contextlib.contextmanager
def _instrumented(watch: _Stopwatch, minimise: Callable[..., Any]) -> Iterator[None]:
    with (mock.patch.object(lane_change.ga, "minimise", watch.wrap(minimise, "ga_s")),
          mock.patch.object(velocity, "optimise", watch.wrap(velocity.optimise, "sqp_s"))):
        yield


@dataclasses.dataclass(frozen=True)
class Timing:
    """Wall times of repeated plans of one case [s] and what the optimiser reached."""

    total_s: np.ndarray
    ga_s: np.ndarray
    sqp_s: np.ndarray
    j1: float
    evaluations: int
    infeasible: str | None = None

    def stats_ms(self) -> tuple[float, float, float, float]:
        ms = 1e3 * self.total_s
        return (float(np.median(ms)), float(np.percentile(ms, 95)),
                float(np.percentile(ms, 99)), float(ms.max()))


@dataclasses.dataclass(frozen=True)
class _OnePlan:
    total_s: float
    ga_s: float
    sqp_s: float
    j1: float
    evaluations: int


def time_one_plan(scenario: Scenario, minimise: Callable[..., Any]) -> _OnePlan:
    """Plan ``scenario`` once with ``minimise`` in place of the GA; raises if infeasible."""
    watch = _Stopwatch()
    with _instrumented(watch, minimise):
        t0 = time.perf_counter()
        plan = sumo_lc.plan(scenario)
        elapsed = time.perf_counter() - t0
    return _OnePlan(elapsed, watch.ga_s, watch.sqp_s, plan.lane_change_choice.cost,
                    watch.evaluations)


def time_plans(
    scenario: Scenario, runs: int, methods: dict[str, Callable[..., Any]], warmup: int = 3
) -> dict[str, Timing]:
    """Plan ``scenario`` ``warmup + runs`` times with each method, the methods alternating run
    by run (so that a burst of load elsewhere hits both alike); time the last ``runs``."""
    samples: dict[str, list[_OnePlan]] = {name: [] for name in methods}
    failed: dict[str, str] = {}
    for k in range(warmup + runs):
        for name, minimise in methods.items():
            if name in failed:
                continue
            try:
                one = time_one_plan(scenario, minimise)
            except InfeasiblePlanError as err:
                failed[name] = err.condition
                continue
            if k >= warmup:
                samples[name].append(one)
    out = {}
    for name, runs_ in samples.items():
        if name in failed:
            nan = np.array([np.nan])
            out[name] = Timing(nan, nan, nan, float("nan"), 0, infeasible=failed[name])
            continue
        out[name] = Timing(
            total_s=np.array([r.total_s for r in runs_]), ga_s=np.array([r.ga_s for r in runs_]),
            sqp_s=np.array([r.sqp_s for r in runs_]), j1=runs_[-1].j1,
            evaluations=runs_[-1].evaluations)
    return out


def _cells(t: Timing) -> str:
    if t.infeasible:
        return f"infeasible ({t.infeasible}) | | | |"
    return " | ".join(f"{v:.2f}" for v in t.stats_ms())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200,
                        help="timed runs per case and method (after 3 warm-up runs)")
    args = parser.parse_args(argv)
    methods = {"ours": ga.minimise, "baseline": de_minimise}
    print(f"sumo_lc plan timing: {args.runs} runs per case and method, alternating; "
          f"Python {platform.python_version()}, NumPy {np.__version__}, SciPy "
          f"{scipy.__version__}, {os.cpu_count()} cores; times in ms; goal median "
          f"< {GOAL_MS:g} ms\n")
    header = ("case", "ours median", "p95", "p99", "max", "GA median", "SQPs median", "J1",
              "J1 evals", "DE baseline median", "p95", "p99", "max", "J1", "J1 evals",
              "median DE / ours")
    rows = []
    medians = []
    for label, name, overrides in CASES:
        scenario = sumo_lc.load_scenario(name, overrides)
        timings = time_plans(scenario, args.runs, methods)
        ours, base = timings["ours"], timings["baseline"]
        ratio = (base.stats_ms()[0] / ours.stats_ms()[0]
                 if not (ours.infeasible or base.infeasible) else float("nan"))
        medians.append(ours.stats_ms()[0])
        rows.append([label, _cells(ours), f"{1e3 * np.median(ours.ga_s):.2f}",
                     f"{1e3 * np.median(ours.sqp_s):.2f}", f"{ours.j1:.4f}", ours.evaluations,
                     _cells(base), f"{base.j1:.4f}", base.evaluations, f"{ratio:.2f}"])
        print(f"{label}: done", flush=True)
    worst = max(medians)
    verdict = "met" if worst < GOAL_MS else "NOT met"
    summary = f"Largest median of ours: {worst:.2f} ms: goal < {GOAL_MS:g} ms {verdict}."
    write_table("plan", header, rows, notes=f"Times in ms, {args.runs} runs per case and "
                f"method, alternating. {summary} {options_note(parser, args)}")
    print(f"\n{summary}")
    return 0 if worst < GOAL_MS else 1


if __name__ == "__main__":
    raise SystemExit(main())
