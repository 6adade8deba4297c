"""Benchmark: wall time of a re-plan from the reference state (``sumo_lc.planning.replan``) at
many instants of the paper's cases, against the full plan measured in the same run. Goal:
median < 5 ms and p99 < 15 ms over all re-plans.

Run: ``python benchmarks/bench_replan.py`` (about 40 s; ``--period`` sets the re-plan period,
``--repeats`` how often each case's chain is timed). For each case of ``bench_plan.CASES``:

* chained re-plans, the closed loop's use: from the paper's plan at the trigger, a re-plan
  every ``--period`` s from the reference being followed (``StartState.on``; the leader
  drives on at its speed and is passed as the situation while the ego is before that plan's
  joint), until the change ends; each re-plan is warm-started by the plan it starts from, and
  an infeasible one (counted, and timed) leaves that plan in force. These are the numbers of
  the goal;
* first re-plans: from the paper's plan itself at every multiple of ``--period``, the first
  re-plan after the trigger (on P1 its GA runs cold: a single curve from there ends far from
  the plan's P2);
* baseline: the full plan of the case (``plan_manoeuvre`` at the trigger, as shipped), timed
  after every re-plan, so that load elsewhere on the machine hits both alike.

Writes one markdown table to ``docs/results/replan.md`` (:func:`doc_table.write_table`), one
row per case and one for all cases together: the number of
re-plans, how many were one curve / P1 + P2 / infeasible, median, p95, p99 and max [ms] of
the chained re-plans adopted (feasible), median and max of the infeasible ones (a
constraint or the guard that a re-plan ends no later than the plan it continues refused
them), the median of the first re-plans and of the full plan, and the ratio of the medians
(full plan / adopted re-plan). The goal holds for the adopted re-plans and for every call.
The GA is seeded: every repeat computes the same plans, and the spread is timing noise.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import time

import numpy as np
import scipy
from bench_plan import CASES
from doc_table import options_note, write_table

import sumo_lc
from sumo_lc.config.scenario import Scenario
from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.planning.planner import CurveSequence, plan_manoeuvre
from sumo_lc.planning.replan import StartState, replan

GOAL_MEDIAN_MS = 5.0
GOAL_P99_MS = 15.0
_STEP_S = 0.02


@dataclasses.dataclass
class CaseTimes:
    """Wall times of one case [s] and what the re-plans built."""

    chained_s: list[float] = dataclasses.field(default_factory=list)
    adopted_s: list[float] = dataclasses.field(default_factory=list)
    refused_s: list[float] = dataclasses.field(default_factory=list)
    first_s: list[float] = dataclasses.field(default_factory=list)
    plan_s: list[float] = dataclasses.field(default_factory=list)
    one_curve: int = 0
    two_curves: int = 0
    infeasible: int = 0


def _timed_plan(situation: Situation, config: PlannerConfig, times: CaseTimes) -> None:
    t0 = time.perf_counter()
    plan_manoeuvre(situation, config)
    times.plan_s.append(time.perf_counter() - t0)


def _replan_at(plan: CurveSequence, time_s: float, leader_x_m: float, situation: Situation,
               config: PlannerConfig) -> tuple[CurveSequence | None, float, StartState]:
    """Re-plan from ``plan``'s reference at ``time_s``, the leader's rear at ``leader_x_m``
    in ``plan``'s frame; returns the re-plan (None if infeasible), its wall time, the state."""
    state = StartState.on(plan.sample(_STEP_S), time_s)
    seen = None
    if time_s <= plan.collision_avoidance_time_s:
        seen = dataclasses.replace(situation, ego_speed_mps=state.speed_mps,
                                   gap_m=leader_x_m - state.x_m - situation.cg_to_front_m)
    t0 = time.perf_counter()
    try:
        new = replan(state, situation.lane_width_m, seen, config, plan)
    except InfeasiblePlanError:
        new = None
    return new, time.perf_counter() - t0, state


def time_case(scenario: Scenario, period_s: float, repeats: int) -> CaseTimes:
    """Chained and first re-plans of one case, each followed by a full plan (see module)."""
    situation, config = scenario.situation, scenario.planner
    paper = plan_manoeuvre(situation, config)
    leader_at_trigger = situation.gap_m + situation.cg_to_front_m
    times = CaseTimes()
    for repeat in range(repeats):
        previous: CurveSequence = paper
        leader_x, on_previous_s = leader_at_trigger, 0.0
        while previous.manoeuvre_time_s > on_previous_s + period_s:
            leader_x += situation.leader_speed_mps * period_s
            on_previous_s += period_s
            new, elapsed, state = _replan_at(previous, on_previous_s, leader_x, situation,
                                             config)
            _timed_plan(situation, config, times)
            times.chained_s.append(elapsed)
            (times.adopted_s if new is not None else times.refused_s).append(elapsed)
            if repeat == 0:
                times.one_curve += new is not None and len(new.curves) == 1
                times.two_curves += new is not None and len(new.curves) == 2
                times.infeasible += new is None
            if new is not None:  # else the closed loop keeps following the previous plan
                previous, leader_x, on_previous_s = new, leader_x - state.x_m, 0.0
        for k in range(1, int(paper.manoeuvre_time_s / period_s)):
            t = k * period_s
            _, elapsed, _ = _replan_at(paper, t, leader_at_trigger
                                       + situation.leader_speed_mps * t, situation, config)
            times.first_s.append(elapsed)
            _timed_plan(situation, config, times)
    return times


def _stats_ms(samples: list[float]) -> tuple[float, float, float, float]:
    ms = 1e3 * np.asarray(samples)
    return (float(np.median(ms)), float(np.percentile(ms, 95)), float(np.percentile(ms, 99)),
            float(ms.max()))


HEADER = ("case", "re-plans", "one curve", "P1 + P2", "infeasible", "median", "p95", "p99",
          "max", "infeasible: median / max", "first re-plans median", "full plan median",
          "full / re-plan")


def _row(label: str, t: CaseTimes) -> list[object]:
    median, p95, p99, worst = _stats_ms(t.adopted_s)
    refused = _stats_ms(t.refused_s) if t.refused_s else (math.nan,) * 4
    first, full = 1e3 * np.median(t.first_s), 1e3 * np.median(t.plan_s)
    return [label, t.one_curve + t.two_curves + t.infeasible, t.one_curve, t.two_curves,
            t.infeasible, f"{median:.2f}", f"{p95:.2f}", f"{p99:.2f}", f"{worst:.2f}",
            f"{refused[0]:.2f} / {refused[3]:.2f}", f"{first:.2f}", f"{full:.2f}",
            f"{full / median:.1f}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--period", type=float, default=0.1, help="re-plan period [s]")
    parser.add_argument("--repeats", type=int, default=5,
                        help="timed repeats of each case's chain and first re-plans")
    args = parser.parse_args(argv)
    print(f"sumo_lc re-plan timing: a re-plan every {args.period:g} s along each paper case, "
          f"{args.repeats} repeats, each re-plan followed by a full plan; Python "
          f"{platform.python_version()}, NumPy {np.__version__}, SciPy {scipy.__version__}, "
          f"{os.cpu_count()} cores; times in ms; goal median < {GOAL_MEDIAN_MS:g} ms, p99 < "
          f"{GOAL_P99_MS:g} ms\n")
    rows = []
    pooled = CaseTimes()
    for label, name, overrides in CASES:
        times = time_case(sumo_lc.load_scenario(name, overrides), args.period, args.repeats)
        rows.append(_row(label, times))
        print(f"{label}: done", flush=True)
        for field in dataclasses.fields(CaseTimes):
            setattr(pooled, field.name, getattr(pooled, field.name) + getattr(times, field.name))
    rows.append(_row("all cases", pooled))
    median, _, p99, _ = _stats_ms(pooled.adopted_s)
    every = _stats_ms(pooled.chained_s)
    met = median < GOAL_MEDIAN_MS and max(p99, every[2]) < GOAL_P99_MS
    summary = (f"Adopted re-plans: median {median:.2f} ms, p99 {p99:.2f} ms; every call, the "
               f"infeasible included: median {every[0]:.2f} ms, p99 {every[2]:.2f} ms: goal "
               f"(median < {GOAL_MEDIAN_MS:g} ms, p99 < {GOAL_P99_MS:g} ms) "
               f"{'met' if met else 'NOT met'}.")
    write_table("replan", HEADER, rows,
                notes=f"Times in ms; a re-plan every {args.period:g} s along each case, "
                f"{args.repeats} repeats. {summary} {options_note(parser, args)}")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
