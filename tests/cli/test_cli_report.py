"""``sumo-lc report`` on a hand-made sweep folder (row files, sweep.json, command.txt,
scenarios/): the command reads the folder, the report gets tables and text. No SUMO."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.cli.main import main
from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.sweep.store import COMMAND_TXT, SCENARIOS_DIR, SWEEP_JSON, SweepStore

CONTROLLERS = ("bezier-variable", "sumo-sl2015")


def _row(controller: str, seed: int, status: RowStatus, outcome: Outcome | None,
         ttc: float) -> dict[str, object]:
    return {"job_id": f"{controller}-{seed}", "scenario": "case2_36kmh",
            "grid_id": "leader.gap=30", "leader.gap": 30, "controller": controller,
            "seed": seed, "status": status, "outcome": outcome or "",
            "error": "" if status == RowStatus.OK else "RuntimeError: boom",
            "min_ttc_leader_s": ttc, "max_abs_ay_mps2": 1.0 + seed,
            "job_wall_time_s": 0.5, "worker": "host:1", "finished_at_utc": "2024-01-01",
            "traceback": "Traceback..." if status == RowStatus.FAILED else ""}


@pytest.fixture
def sweep_dir(tmp_path: Path) -> Path:
    """A sweep folder as ``sumo-lc sweep`` leaves it, without runs.csv (rows only)."""
    root = tmp_path / "sweep"
    store = SweepStore(root)
    store.rows_dir.mkdir(parents=True)
    (root / SCENARIOS_DIR).mkdir()
    for seed in range(3):
        store.write_row(_row(CONTROLLERS[0], seed, RowStatus.OK, Outcome.COMPLETED, 1.0 + seed))
        failed = seed == 2
        store.write_row(_row(CONTROLLERS[1], seed,
                             RowStatus.FAILED if failed else RowStatus.OK,
                             None if failed else Outcome.COLLISION,
                             math.nan if failed else 0.5))
    (root / SWEEP_JSON).write_text(json.dumps({
        "scenarios": ["case2_36kmh"], "seeds": "0-2", "n_seeds": 3,
        "controllers": list(CONTROLLERS), "n_jobs": 6}))
    (root / COMMAND_TXT).write_text("2024-01-01T00:00:00+00:00  sumo-lc sweep --seeds 0-2\n")
    (root / SCENARIOS_DIR / "case2_36kmh__leader.gap=30.toml").write_text("[leader]\ngap = 30\n")
    return root


def test_report_reads_the_folder_and_writes_elsewhere(sweep_dir: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report"
    assert main(["report", str(sweep_dir), "--out", str(out), "--no-plots",
                 "--bootstrap-resamples", "50"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(out / n) for n in ("summary.csv", "paired.csv", "summary.md",
                                              "report.html")]
    assert (sweep_dir / "runs.csv").is_file()  # the store merged the rows
    assert not (sweep_dir / "summary.csv").exists()
    summary = pd.read_csv(out / "summary.csv").set_index("controller")
    assert summary.loc["bezier-variable", ["n", "n_ok", "n_completion"]].tolist() == [3, 3, 3]
    assert summary.loc["sumo-sl2015", ["n", "n_ok", "n_failed", "n_collision"]].tolist() == [
        3, 2, 1, 2]
    assert summary.loc["bezier-variable", "min_ttc_leader_s_mean"] == 2.0
    paired = pd.read_csv(out / "paired.csv").set_index("kpi")
    assert paired.loc["min_ttc_leader_s", ["n_pairs", "mean_diff"]].tolist() == [2, 1.0]
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert md.startswith("# Sweep report: sweep\n")
    assert ("Scenarios case2_36kmh; seeds 0-2 (3); controllers bezier-variable, sumo-sl2015; "
            "6 jobs.") in md
    assert "2024-01-01T00:00:00+00:00  sumo-lc sweep --seeds 0-2" in md
    assert "<summary>case2_36kmh__leader.gap=30</summary>" in md and "gap = 30" in md
    assert "| case2_36kmh | leader.gap=30 | sumo-sl2015 | 2/3 | 1 [0.342, 1] |" in md


def test_report_defaults_to_the_sweep_folder_with_plots(sweep_dir: Path) -> None:
    assert main(["report", str(sweep_dir), "--bootstrap-resamples", "50"]) == 0
    for name in ("summary.csv", "paired.csv", "summary.md", "plots/collision_rate.png",
                 "plots/kpi_boxplots.png", "plots/min_ttc_cdf.png"):
        assert (sweep_dir / name).stat().st_size > 0, name
    # a single grid value: no KPI-against-key plot
    assert not list((sweep_dir / "plots").glob("kpi_vs_*.png"))


def test_report_of_no_sweep_is_a_one_line_error(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "no such sweep folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a sweep folder" in err
