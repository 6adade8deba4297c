"""The report's tables, markdown and files from hand-made runs tables (no SUMO, no sweep).

The runs table below has known values, so every expected number is written down: means,
standard deviations, percentiles, Wilson intervals (cross-checked with scipy), paired
differences and the counts, for three grid points given out of order.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.kpi.run import RunKpis
from sumo_lc.report.frames import (
    MAIN_KPIS,
    Report,
    controller_order,
    in_reading_order,
    kpi_columns,
    main_kpis,
)
from sumo_lc.report.markdown import fmt, summary_markdown
from sumo_lc.report.output import write_report
from sumo_lc.report.plots import TTC_KPI
from sumo_lc.report.stats import bootstrap_mean_interval
from sumo_lc.report.tables import build_report, paired, summarize

FLOW = "traffic.flow_lane1_vph"
INF, NAN = math.inf, math.nan
BV, LC, MINE = "bezier-variable", "sumo-lc2013", "my-planner"
OK, FAILED = RowStatus.OK, RowStatus.FAILED
C, X, T, G = Outcome.COMPLETED, Outcome.COLLISION, Outcome.TIMEOUT, Outcome.NO_GAP


def row(flow: int, controller: str, seed: int, status: RowStatus = OK,
        outcome: Outcome | None = C, ttc: float = NAN, ay: float = NAN,
        duration: float = NAN, fallbacks: int = 0) -> dict[str, object]:
    """One row as ``runs.csv`` has it: keys, grid value, status, outcome, KPIs, bookkeeping."""
    ok = status == OK
    return {"job_id": f"{flow}-{controller}-{seed}", "scenario": "s",
            "grid_id": f"{FLOW}={flow}", FLOW: flow, "controller": controller, "seed": seed,
            "status": status.value, "outcome": outcome.value if ok and outcome else "",
            "error": "" if ok else "RuntimeError: boom",
            "min_ttc_leader_s": ttc if ok else NAN, "max_abs_ay_r79_mps2": ay if ok else NAN,
            "lane_change_duration_s": duration if ok else NAN,
            "mpc_fallbacks": fallbacks if ok else NAN,
            "job_wall_time_s": 1.0, "worker": "host:1", "finished_at_utc": "2024-01-01"}


ROWS = [
    # flow 1200 first and 600 last: the report must read them as 0, 600, 1200
    row(1200, BV, 0, FAILED),
    # flow 0: the main case. bezier-variable: 5 ok runs, one infinite TTC.
    row(0, BV, 0, ttc=1.0, ay=1.0, duration=3.0),
    row(0, BV, 1, ttc=2.0, ay=1.0, duration=3.0),
    row(0, BV, 2, ttc=3.0, ay=1.0, duration=4.0),
    row(0, BV, 3, outcome=T, ttc=4.0, ay=1.0),
    row(0, BV, 4, outcome=X, ttc=INF, ay=2.0, fallbacks=3),
    # sumo-lc2013: seed 2 failed, four completed runs
    row(0, LC, 0, ttc=0.5, ay=16.0, duration=3.0),
    row(0, LC, 1, ttc=1.5, ay=16.0, duration=3.0),
    row(0, LC, 2, FAILED),
    row(0, LC, 3, ttc=2.5, ay=16.0, duration=3.0),
    row(0, LC, 4, ttc=3.5, ay=16.0, duration=3.0),
    # flow 600: a controller unknown to the project sorts after the known ones
    row(600, MINE, 0, outcome=G, ttc=INF, ay=0.0),
    row(600, MINE, 1, outcome=G, ttc=INF, ay=0.0),
    row(600, BV, 0, ttc=2.0, ay=1.5, duration=3.5),
    row(600, BV, 1, ttc=2.0, ay=1.5, duration=3.5),
]
KPIS = ("min_ttc_leader_s", "max_abs_ay_r79_mps2", "lane_change_duration_s", "mpc_fallbacks")


@pytest.fixture(scope="module")
def runs() -> pd.DataFrame:
    return pd.DataFrame(ROWS)


@pytest.fixture(scope="module")
def report(runs: pd.DataFrame) -> Report:
    return build_report(runs, seed=7, n_resamples=400)


def _summary_row(report: Report, flow: int, controller: str) -> pd.Series:
    s = report.summary
    found = s[(s[FLOW] == flow) & (s["controller"] == controller)]
    assert len(found) == 1
    return found.iloc[0]


def _paired_row(report: Report, flow: int, kpi: str) -> pd.Series:
    p = report.paired
    found = p[(p[FLOW] == flow) & (p["kpi"] == kpi)]
    assert len(found) == 1
    return found.iloc[0]


def _wilson(k: int, n: int) -> tuple[float, float]:
    ci = binomtest(k, n).proportion_ci(method="wilson")
    return ci.low, ci.high


# ------------------------------------------------------------------------ columns and order


def test_columns_kpis_and_grid_keys(runs: pd.DataFrame, report: Report) -> None:
    assert report.kpis == KPIS
    # booleans, grid values and text are not KPIs
    assert kpi_columns(runs.assign(flag=True, note="x", **{"leader.gap": 30})) == KPIS
    # nor the run's text columns when every row leaves them empty (read back as NaN floats)
    empty = {c: np.nan for c in ("world", "collision_partner", "collision_check",
                                 "outcome_detail")}
    assert kpi_columns(runs.assign(**empty)) == KPIS
    assert report.grid_keys == (FLOW,)
    assert main_kpis(report) == MAIN_KPIS[:3]
    assert main_kpis(report, limit=10) == (*MAIN_KPIS[:3], "mpc_fallbacks")


def test_the_main_kpis_are_run_kpis() -> None:
    fields = {f.name for f in dataclasses.fields(RunKpis)}
    assert set(MAIN_KPIS) <= fields
    assert TTC_KPI in fields


def test_controller_order_puts_the_paper_method_first() -> None:
    assert controller_order(["sumo-sl2015", "zzz", BV, "aaa", BV]) == [
        BV, "sumo-sl2015", "aaa", "zzz"]
    # the report knows the built-ins without importing the controllers


def test_grid_points_and_controllers_are_read_in_order(report: Report) -> None:
    s = report.summary
    assert list(zip(s[FLOW], s["controller"], strict=True)) == [
        (0, BV), (0, LC), (600, BV), (600, MINE), (1200, BV)]
    assert report.runs[FLOW].tolist() == [0] * 10 + [600] * 4 + [1200]
    first = report.runs.iloc[:10]
    assert first["controller"].tolist() == [BV] * 5 + [LC] * 5
    assert first["seed"].tolist() == [0, 1, 2, 3, 4] * 2
    shuffled = in_reading_order(pd.DataFrame(ROWS[::-1]))
    pd.testing.assert_frame_equal(shuffled, report.runs)


# ------------------------------------------------------------------------ summary


def test_counts_and_rates(report: Report) -> None:
    bv = _summary_row(report, 0, BV)
    assert (bv["n"], bv["n_ok"], bv["n_failed"]) == (5, 5, 0)
    assert (bv["n_collision"], bv["n_completion"]) == (1, 3)
    assert bv["collision_rate"] == pytest.approx(0.2)
    assert bv["completion_rate"] == pytest.approx(0.6)
    assert (bv["collision_rate_low"], bv["collision_rate_high"]) == pytest.approx(
        _wilson(1, 5), abs=1e-12)
    assert (bv["collision_rate_low"], bv["collision_rate_high"]) == pytest.approx(
        (0.03622, 0.62447), abs=1e-5)
    assert (bv["completion_rate_low"], bv["completion_rate_high"]) == pytest.approx(
        _wilson(3, 5), abs=1e-12)

    lc = _summary_row(report, 0, LC)
    assert (lc["n"], lc["n_ok"], lc["n_failed"]) == (5, 4, 1)  # failed: not in the rates
    assert (lc["n_collision"], lc["collision_rate"], lc["collision_rate_low"]) == (0, 0.0, 0.0)
    assert lc["collision_rate_high"] == pytest.approx(_wilson(0, 4)[1], abs=1e-12)
    assert (lc["completion_rate"], lc["completion_rate_high"]) == (1.0, 1.0)
    assert lc["completion_rate_low"] == pytest.approx(0.51011, abs=1e-5)

    only_failed = _summary_row(report, 1200, BV)
    assert (only_failed["n"], only_failed["n_ok"], only_failed["n_failed"]) == (1, 0, 1)
    for column in ("collision_rate", "collision_rate_low", "completion_rate_high",
                   "min_ttc_leader_s_mean"):
        assert math.isnan(only_failed[column]), column
    assert only_failed["min_ttc_leader_s_n"] == 0


def test_kpi_moments_over_finite_values(report: Report) -> None:
    bv = _summary_row(report, 0, BV)  # TTC 1, 2, 3, 4 and one infinite (never closing in)
    assert (bv["min_ttc_leader_s_n"], bv["min_ttc_leader_s_n_inf"]) == (4, 1)
    assert bv["min_ttc_leader_s_mean"] == pytest.approx(2.5)
    assert bv["min_ttc_leader_s_std"] == pytest.approx(math.sqrt(5 / 3))  # ddof = 1
    assert bv["min_ttc_leader_s_median"] == pytest.approx(2.5)
    assert bv["min_ttc_leader_s_p5"] == pytest.approx(1.15)  # linear interpolation
    assert bv["min_ttc_leader_s_p95"] == pytest.approx(3.85)
    assert (bv["lane_change_duration_s_n"], bv["lane_change_duration_s_n_inf"]) == (3, 0)
    assert bv["lane_change_duration_s_mean"] == pytest.approx(10 / 3)  # NaN runs left out
    assert bv["mpc_fallbacks_mean"] == pytest.approx(0.6)

    lc = _summary_row(report, 0, LC)  # the failed seed is not a KPI value
    assert lc["min_ttc_leader_s_n"] == 4
    assert (lc["min_ttc_leader_s_mean"], lc["min_ttc_leader_s_median"]) == pytest.approx(
        (2.0, 2.0))
    assert (lc["min_ttc_leader_s_p5"], lc["min_ttc_leader_s_p95"]) == pytest.approx((0.65, 3.35))
    assert lc["max_abs_ay_r79_mps2_std"] == 0.0

    mine = _summary_row(report, 600, MINE)  # only infinite values: no moments
    assert (mine["min_ttc_leader_s_n"], mine["min_ttc_leader_s_n_inf"]) == (0, 2)
    assert math.isnan(mine["min_ttc_leader_s_mean"])
    assert math.isnan(mine["min_ttc_leader_s_p95"])
    one = summarize(pd.DataFrame([row(0, BV, 0, ttc=1.0)])).iloc[0]
    assert one["min_ttc_leader_s_mean"] == 1.0 and math.isnan(one["min_ttc_leader_s_std"])


# ------------------------------------------------------------------------ paired


def test_paired_differences_on_the_same_seeds(report: Report) -> None:
    p = report.paired
    assert set(zip(p[FLOW], p["controller_a"], p["controller_b"], strict=True)) == {
        (0, BV, LC), (600, BV, MINE)}
    ttc = _paired_row(report, 0, "min_ttc_leader_s")
    # both ok: seeds 0, 1, 3, 4; both finite: 0, 1, 3 -> 1 - 0.5, 2 - 1.5, 4 - 2.5
    diff = [0.5, 0.5, 1.5]
    ci = bootstrap_mean_interval(diff, seed=7, n_resamples=400)
    assert ttc["n_pairs"] == 3
    assert ttc["mean_diff"] == pytest.approx(2.5 / 3)
    assert ttc["median_diff"] == pytest.approx(0.5)
    assert (ttc["mean_a"], ttc["mean_b"]) == pytest.approx((7 / 3, 1.5))
    assert (ttc["diff_low"], ttc["diff_high"]) == (ci.low, ci.high)
    assert 0.5 <= ttc["diff_low"] < ttc["mean_diff"] < ttc["diff_high"] <= 1.5

    collision = _paired_row(report, 0, "collision")  # 0/1 per run, seeds 0, 1, 3, 4
    assert (collision["n_pairs"], collision["mean_diff"]) == (4, 0.25)
    completed = _paired_row(report, 0, "completed")  # timeout and collision are not completed
    assert (completed["n_pairs"], completed["mean_diff"]) == (4, -0.5)
    ay = _paired_row(report, 0, "max_abs_ay_r79_mps2")
    assert ay["mean_diff"] == pytest.approx(-14.75)  # seeds 0, 1, 3, 4

    never = _paired_row(report, 600, "min_ttc_leader_s")  # my-planner's TTC is always inf
    assert never["n_pairs"] == 0
    assert math.isnan(never["mean_diff"]) and math.isnan(never["diff_low"])
    equal = _paired_row(report, 600, "max_abs_ay_r79_mps2")  # constant differences: no width
    assert (equal["mean_diff"], equal["diff_low"], equal["diff_high"]) == (1.5, 1.5, 1.5)


def test_paired_is_reproducible_and_seeded(runs: pd.DataFrame, report: Report) -> None:
    pd.testing.assert_frame_equal(paired(runs, seed=7, n_resamples=400), report.paired)
    rng = np.random.default_rng(0)
    many = pd.DataFrame([row(0, c, seed, ttc=float(v)) for c in (BV, LC)
                         for seed, v in enumerate(rng.uniform(0.5, 3.0, 30))])
    ttc = {s: paired(many, seed=s, n_resamples=400).set_index("kpi").loc["min_ttc_leader_s"]
           for s in (7, 8)}
    assert ttc[7]["n_pairs"] == 30 and ttc[7]["mean_diff"] == ttc[8]["mean_diff"]
    assert (ttc[7]["diff_low"], ttc[7]["diff_high"]) != (ttc[8]["diff_low"], ttc[8]["diff_high"])
    assert ttc[7]["diff_low"] < ttc[7]["mean_diff"] < ttc[7]["diff_high"]


def test_a_csv_round_trip_gives_the_same_report(runs: pd.DataFrame, report: Report) -> None:
    """runs.csv as read back (failed rows' empty outcome becomes NaN) reports the same."""
    text = io.StringIO()
    runs.to_csv(text, index=False)
    again = build_report(pd.read_csv(io.StringIO(text.getvalue())), seed=7, n_resamples=400)
    pd.testing.assert_frame_equal(again.summary, report.summary, check_dtype=False)
    pd.testing.assert_frame_equal(again.paired, report.paired, check_dtype=False)


def test_only_failed_rows_give_empty_rates_and_no_pairs() -> None:
    runs = pd.DataFrame([row(0, BV, 0, FAILED), row(0, LC, 0, FAILED)])
    report = build_report(runs, n_resamples=50)
    assert report.summary["n_failed"].tolist() == [1, 1]
    assert report.paired.empty
    assert "2 runs, 2 failed jobs" in summary_markdown(report)


# ------------------------------------------------------------------------ markdown and files


def test_cell_format() -> None:
    assert [fmt(x) for x in (0.0, 1 / 3, 1234.5, NAN, INF, -INF, np.float64(2.0), 7, "a")] == [
        "0", "0.333", "1.23e+03", "–", "inf", "-inf", "2", "7", "a"]


def test_summary_markdown_has_the_numbers(report: Report) -> None:
    md = summary_markdown(report, title="Sweep report: demo", description=["Seeds 0-4."],
                          command_lines=["2024-01-01T00:00:00+00:00  sumo-lc sweep --seeds 0-4"],
                          scenarios={"s__flow_0": "[ego]\nspeed = 20.0\n"})
    lines = md.splitlines()
    assert lines[:4] == ["# Sweep report: demo", "", "Seeds 0-4.", ""]
    assert "15 runs, 2 failed jobs (left out of rates and KPIs)." in md
    assert ("| scenario | grid point | controller | n ok | collision rate | completion rate "
            "| min_ttc_leader_s | max_abs_ay_r79_mps2 | lane_change_duration_s |") in lines
    assert (f"| s | {FLOW}=0 | bezier-variable | 5/5 | 0.2 [0.0362, 0.624] "
            "| 0.6 [0.231, 0.882] | 2.5 ± 1.29, 2.5 [1.15, 3.85] | 1.2 ± 0.447, 1 [1, 1.8] "
            "| 3.33 ± 0.577, 3 [3, 3.9] (n = 3) |") in lines  # two runs changed no lane
    # groups whose seeds all gave one run are marked: their intervals count it many times
    assert any(ln.startswith(f"| s | {FLOW}=600 | bezier-variable | 2/2 (seed-invariant) |")
               for ln in lines)
    assert (f"| s | {FLOW}=0 | sumo-lc2013 | 4/5 | 0 [0, 0.49] | 1 [0.51, 1] "
            "| 2 ± 1.29, 2 [0.65, 3.35] | 16 ± 0, 16 [16, 16] | 3 ± 0, 3 [3, 3] |") in lines
    assert (f"| s | {FLOW}=1200 | bezier-variable | 0/1 | – [–, –] | – [–, –] "
            "| – ± –, – [–, –] | – ± –, – [–, –] | – ± –, – [–, –] |") in lines
    table = [ln for ln in lines if ln.startswith("| s |")]
    assert [ln.split(" | ")[1:3] for ln in table[:5]] == [
        [f"{FLOW}=0", BV], [f"{FLOW}=0", LC], [f"{FLOW}=600", BV], [f"{FLOW}=600", MINE],
        [f"{FLOW}=1200", BV]]
    assert f"| s | {FLOW}=0 | bezier-variable − sumo-lc2013 | collision | 4 | 0.25 [" in md
    assert f"| s | {FLOW}=0 | bezier-variable − sumo-lc2013 | mpc_fallbacks |" not in md
    assert "```\n2024-01-01T00:00:00+00:00  sumo-lc sweep --seeds 0-4\n```" in md
    assert "<details><summary>s__flow_0</summary>\n\n```toml\n[ego]\nspeed = 20.0\n```" in md


PNG = b"\x89PNG\r\n\x1a\n"


def test_write_report_writes_tables_markdown_and_plots(report: Report, tmp_path: Path) -> None:
    out = tmp_path / "new" / "report"
    written = write_report(report, out, title="t", command_lines=["cmd"],
                           scenarios={"s__base": "x = 1\n"})
    names = sorted(str(p.relative_to(out)) for p in written)
    assert names == ["paired.csv", "plots/collision_rate.png", "plots/kpi_boxplots.png",
                     "plots/kpi_vs_traffic_flow_lane1_vph.png", "plots/min_ttc_cdf.png",
                     "report.html", "summary.csv", "summary.md"]
    for path in written:
        assert path.stat().st_size > 0, path
        if path.suffix == ".png":
            assert path.read_bytes()[:8] == PNG, path
    summary = pd.read_csv(out / "summary.csv")
    pd.testing.assert_frame_equal(summary, report.summary, check_dtype=False)
    assert len(pd.read_csv(out / "paired.csv")) == len(report.paired)
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert md.startswith("# t\n") and "```\ncmd\n```" in md and "x = 1" in md
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_write_report_without_plots(report: Report, tmp_path: Path) -> None:
    written = write_report(report, tmp_path, plots=False)
    assert sorted(p.name for p in written) == ["paired.csv", "report.html", "summary.csv",
                                                "summary.md"]
    assert not (tmp_path / "plots").exists()


def test_controllers_of_different_traffic_worlds_are_not_paired() -> None:
    rows = [{"job_id": f"{c}{s}", "scenario": "s", "grid_id": "base", "controller": c,
             "seed": s, "status": "ok", "outcome": "completed", "world": world,
             "max_abs_ay_r79_mps2": 1.0 + s}
            for c, world in (("bezier-variable", "sublane-sl2015"),
                             ("quintic", "sublane-sl2015"),
                             ("sumo-lc2013", "lc2013-no-sublane"))
            for s in range(3)]
    paired = build_report(pd.DataFrame(rows), seed=1, n_resamples=50).paired
    pairs = set(zip(paired["controller_a"], paired["controller_b"], strict=True))
    assert pairs == {("bezier-variable", "quintic")}


def test_off_road_runs_are_counted_with_a_wilson_interval(report: Report) -> None:
    offroad = Outcome.OFF_ROAD
    runs = pd.DataFrame([row(0, BV, 0, outcome=offroad), row(0, BV, 1, outcome=offroad),
                         row(0, BV, 2), row(0, BV, 3, outcome=X), row(0, BV, 4, FAILED)])
    s = summarize(runs).iloc[0]
    assert (s["n_ok"], s["n_off_road"], s["n_collision"], s["n_completion"]) == (4, 2, 1, 1)
    assert s["off_road_rate"] == pytest.approx(0.5)
    assert (s["off_road_rate_low"], s["off_road_rate_high"]) == pytest.approx(
        _wilson(2, 4), abs=1e-12)
    bv = _summary_row(report, 0, BV)  # no off-road run: none counted, the interval from 0
    assert (bv["n_off_road"], bv["off_road_rate"], bv["off_road_rate_low"]) == (0, 0.0, 0.0)
    assert bv["off_road_rate_high"] == pytest.approx(_wilson(0, 5)[1], abs=1e-12)
