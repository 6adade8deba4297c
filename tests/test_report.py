"""``sumo-lc report``: every number recomputed independently from runs.csv of a real sweep."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from sumo_lc.cli.main import main
from sumo_lc.report.stats import bootstrap_mean_interval
from sumo_lc.report.tables import build_report, controller_order, kpi_columns, paired, summarize
from sumo_lc.sweep.local_executor import LocalExecutor
from sumo_lc.sweep.runner import run_sweep
from sumo_lc.sweep.spec import SweepSpec, parse_grid_axis, plan_sweep
from sumo_lc.sweep.store import SweepStore

CONTROLLERS = ("bezier-variable", "sumo-sl2015")


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    """A real sweep with background traffic, so that seeds differ: 6 seeds x 2 flows x 2
    controllers = 24 runs."""
    out = tmp_path_factory.mktemp("report") / "sweep"
    spec = SweepSpec(("case2_36kmh",), tuple(range(6)), CONTROLLERS,
                     (parse_grid_axis("traffic.flow_lane1_vph=0,1200"),),
                     ("simulation.fcd=false", "simulation.warmup=40",
                      "traffic.flow_lane0_vph=600"))
    plan = plan_sweep(spec)
    store = SweepStore(out)
    store.prepare(plan, ["test"])
    outcome = run_sweep(plan, LocalExecutor(2), store, progress=False)
    assert outcome.ran == 24
    return out


def test_summary_equals_a_recomputation_from_runs_csv(sweep_dir: Path) -> None:
    report = build_report(sweep_dir)
    runs = pd.read_csv(sweep_dir / "runs.csv")
    assert len(report.summary) == 4
    assert report.grid_keys == ("traffic.flow_lane1_vph",)
    for _, row in report.summary.iterrows():
        group = runs[(runs["grid_id"] == row["grid_id"])
                     & (runs["controller"] == row["controller"])]
        ok = group[group["status"] == "ok"]
        assert (row["n"], row["n_ok"]) == (len(group), len(ok))
        for prefix, outcome in (("collision", "collision"), ("completion", "completed")):
            k = int((ok["outcome"] == outcome).sum())
            ref = binomtest(k, len(ok)).proportion_ci(method="wilson")
            assert row[f"n_{prefix}"] == k
            assert row[f"{prefix}_rate"] == pytest.approx(k / len(ok))
            assert row[f"{prefix}_rate_low"] == pytest.approx(ref.low, abs=1e-12)
            assert row[f"{prefix}_rate_high"] == pytest.approx(ref.high, abs=1e-12)
        for kpi in ("min_ttc_leader_s", "max_abs_ay_mps2", "lane_change_duration_s",
                    "min_ttc_target_lane_s", "simulated_time_s"):
            values = [v for v in ok[kpi] if math.isfinite(v)]
            assert row[f"{kpi}_n"] == len(values)
            assert row[f"{kpi}_n_inf"] == sum(1 for v in ok[kpi] if math.isinf(v))
            if not values:
                assert math.isnan(row[f"{kpi}_mean"])
                continue
            assert row[f"{kpi}_mean"] == pytest.approx(sum(values) / len(values))
            if len(values) > 1:
                assert row[f"{kpi}_std"] == pytest.approx(np.std(values, ddof=1))
            assert row[f"{kpi}_median"] == pytest.approx(np.median(values))
            assert row[f"{kpi}_p5"] == pytest.approx(np.percentile(values, 5))
            assert row[f"{kpi}_p95"] == pytest.approx(np.percentile(values, 95))


def test_paired_differences_equal_a_recomputation(sweep_dir: Path) -> None:
    report = build_report(sweep_dir, seed=11, n_resamples=500)
    runs = pd.read_csv(sweep_dir / "runs.csv")
    ttc = report.paired[report.paired["kpi"] == "min_ttc_leader_s"]
    assert len(ttc) == 2
    assert set(ttc["controller_a"]) == {"bezier-variable"}
    for _, row in ttc.iterrows():
        ok = runs[(runs["grid_id"] == row["grid_id"]) & (runs["status"] == "ok")]
        a = dict(zip(ok[ok["controller"] == "bezier-variable"]["seed"],
                     ok[ok["controller"] == "bezier-variable"]["min_ttc_leader_s"],
                     strict=True))
        b = dict(zip(ok[ok["controller"] == "sumo-sl2015"]["seed"],
                     ok[ok["controller"] == "sumo-sl2015"]["min_ttc_leader_s"], strict=True))
        seeds = sorted(s for s in a.keys() & b.keys()
                       if math.isfinite(a[s]) and math.isfinite(b[s]))
        diff = [a[s] - b[s] for s in seeds]
        ci = bootstrap_mean_interval(diff, seed=11, n_resamples=500)
        assert row["n_pairs"] == len(seeds)
        assert row["mean_diff"] == pytest.approx(np.mean(diff))
        assert row["median_diff"] == pytest.approx(np.median(diff))
        assert (row["diff_low"], row["diff_high"]) == pytest.approx((ci.low, ci.high))
    again = build_report(sweep_dir, seed=11, n_resamples=500).paired
    pd.testing.assert_frame_equal(report.paired, again)


def test_cli_report_writes_tables_and_plots(sweep_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    assert main(["report", str(sweep_dir), "--out", str(out)]) == 0
    for name in ("summary.csv", "summary.md", "paired.csv", "plots/collision_rate.png",
                 "plots/kpi_boxplots.png", "plots/min_ttc_cdf.png",
                 "plots/kpi_vs_traffic_flow_lane1_vph.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    md = (out / "summary.md").read_text()
    assert "| case2_36kmh | traffic.flow_lane1_vph=1200 | sumo-sl2015 |" in md
    assert "bezier-variable − sumo-sl2015" in md
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 4
    assert main(["report", str(tmp_path / "nope")]) == 2


def _row(seed: int, controller: str, status: str = "ok", outcome: str = "completed",
         ttc: float = 1.0) -> dict[str, object]:
    return {"job_id": f"{controller}{seed}", "scenario": "s", "grid_id": "base",
            "controller": controller, "seed": seed, "status": status,
            "outcome": outcome if status == "ok" else "", "error": "",
            "min_ttc_leader_s": ttc if status == "ok" else math.nan, "job_wall_time_s": 1.0}


def test_failed_jobs_are_left_out_and_infinite_values_counted() -> None:
    runs = pd.DataFrame([
        _row(0, "sumo-lc2013", outcome="collision", ttc=0.5),
        _row(1, "sumo-lc2013", ttc=math.inf),
        _row(2, "sumo-lc2013", status="failed"),
        _row(0, "bezier-variable", ttc=2.0),
        _row(1, "bezier-variable", ttc=3.0),
        _row(2, "bezier-variable", ttc=4.0),
    ])
    assert kpi_columns(runs) == ("min_ttc_leader_s",)
    s = summarize(runs).set_index("controller")
    assert list(s.index) == ["bezier-variable", "sumo-lc2013"]
    lc = s.loc["sumo-lc2013"]
    assert (lc["n"], lc["n_ok"], lc["n_failed"], lc["n_collision"]) == (3, 2, 1, 1)
    assert lc["collision_rate"] == 0.5
    assert (lc["min_ttc_leader_s_n"], lc["min_ttc_leader_s_n_inf"]) == (1, 1)
    assert lc["min_ttc_leader_s_mean"] == 0.5 and math.isnan(lc["min_ttc_leader_s_std"])
    p = paired(runs, n_resamples=100).set_index("kpi")
    assert p.loc["min_ttc_leader_s", "n_pairs"] == 1  # seed 1 is inf, seed 2 failed
    assert p.loc["min_ttc_leader_s", "mean_diff"] == 1.5
    assert p.loc["collision", "n_pairs"] == 2 and p.loc["collision", "mean_diff"] == -0.5


def test_controller_order_puts_the_paper_method_first() -> None:
    assert controller_order(["sumo-sl2015", "zzz", "bezier-variable", "aaa"]) == [
        "bezier-variable", "sumo-sl2015", "aaa", "zzz"]


def test_grid_points_are_read_in_numeric_order():
    import pandas as pd

    from sumo_lc.report.tables import in_reading_order

    runs = pd.DataFrame({
        "scenario": ["s"] * 6, "traffic.flow_lane1_vph": [0, 1200, 600, 1200, 600, 0],
        "grid_id": [f"traffic.flow_lane1_vph={v}" for v in (0, 1200, 600, 1200, 600, 0)],
        "controller": ["sumo-lc2013", "bezier-variable"] * 3, "seed": [0] * 6})
    ordered = in_reading_order(runs)
    assert ordered["traffic.flow_lane1_vph"].tolist() == [0, 0, 600, 600, 1200, 1200]
    assert ordered["controller"].tolist()[:2] == ["bezier-variable", "sumo-lc2013"]
