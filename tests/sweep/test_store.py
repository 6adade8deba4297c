"""The sweep folder: atomic row files, the merged runs.csv, and refusing a changed scenario."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.kpi.outcomes import RowStatus
from sumo_lc.sweep.spec import SweepError, SweepSpec, plan_sweep
from sumo_lc.sweep.store import SweepStore, atomic_write_text, rows_frame


def test_rows_are_atomic_files_and_merge_in_key_order(tmp_path: Path) -> None:
    store = SweepStore(tmp_path)
    store.rows_dir.mkdir(parents=True)
    for seed, job_id, status in ((2, "b", RowStatus.OK), (1, "a", RowStatus.FAILED)):
        store.write_row({"job_id": job_id, "scenario": "s", "grid_id": "leader.gap=30",
                         "leader.gap": 30, "controller": "c", "seed": seed, "status": status,
                         "outcome": "completed", "error": "", "min_ttc_leader_s": float(seed),
                         "traceback": ""})
    (store.rows_dir / ".x.json.123.tmp").write_text("{half a row")  # an interrupted write
    assert store.statuses() == {"a": RowStatus.FAILED, "b": RowStatus.OK}
    assert all(type(s) is RowStatus for s in store.statuses().values())
    assert json.loads((store.rows_dir / "b.json").read_text())["status"] == "ok"
    store.merge()
    runs = pd.read_csv(store.runs_csv)
    assert list(runs["seed"]) == [1, 2]
    assert list(runs["status"]) == ["failed", "ok"]  # the CSV holds the enum's values
    assert list(runs.columns[:7]) == ["job_id", "scenario", "grid_id", "leader.gap",
                                      "controller", "seed", "status"]
    assert "traceback" not in runs.columns
    atomic_write_text(tmp_path / "f.txt", "one")
    atomic_write_text(tmp_path / "f.txt", "two")
    assert (tmp_path / "f.txt").read_text() == "two"
    assert not list(tmp_path.glob(".f.txt.*"))
    assert rows_frame([]).empty


def test_a_folder_without_rows_is_not_a_sweep(tmp_path: Path) -> None:
    with pytest.raises(SweepError, match="not a sweep folder"):
        SweepStore(tmp_path).load_runs()
    assert SweepStore(tmp_path).statuses() == {}
    assert SweepStore(tmp_path).merge() is None


def test_resuming_with_a_changed_scenario_is_refused(tmp_path: Path) -> None:
    spec = SweepSpec(("case2_36kmh",), (0,))
    SweepStore(tmp_path).prepare(plan_sweep(spec), ["sumo-lc", "sweep"])
    changed = SweepSpec(("case2_36kmh",), (0,), overrides=("leader.gap=31",))
    with pytest.raises(SweepError, match="resolves differently"):
        SweepStore(tmp_path).prepare(plan_sweep(changed), ["sumo-lc", "sweep"])
    SweepStore(tmp_path).prepare(plan_sweep(SweepSpec(("case2_36kmh",), (0, 1))), ["again"])
    assert len((tmp_path / "command.txt").read_text().splitlines()) == 2
    assert json.loads((tmp_path / "sweep.json").read_text())["seeds"] == "0-1"


def _row(job_id: str, **more: object) -> dict[str, object]:
    return {"job_id": job_id, "scenario": "s", "grid_id": "base", "controller": "c", "seed": 0,
            "status": "ok", "outcome": "completed", "error": "", "max_abs_ay_mps2": 1.0,
            **more}


def test_sweep_files_get_the_umask_mode(tmp_path: Path) -> None:
    import os

    from sumo_lc.report.output import _write_text

    old = os.umask(0o022)
    try:
        store = SweepStore(tmp_path)
        store.rows_dir.mkdir(parents=True)
        store.write_row(_row("a"))
        store.merge()
        _write_text(tmp_path / "summary.csv", "x\n")
        for path in (store.row_path("a"), store.runs_csv, tmp_path / "summary.csv"):
            assert path.stat().st_mode & 0o777 == 0o644, path
    finally:
        os.umask(old)


def test_a_row_with_a_non_numeric_kpi_is_damaged_not_trusted(tmp_path: Path) -> None:
    seen = []
    store = SweepStore(tmp_path, on_corrupt=seen.append)
    store.rows_dir.mkdir(parents=True)
    store.write_row(_row("a"))
    store.write_row(_row("b", seed=1, max_abs_ay_mps2="oops"))
    assert [r["job_id"] for r in store.rows()] == ["a"]
    assert len(seen) == 1 and "its max_abs_ay_mps2 is 'oops', not a number" in seen[0].reason
    assert "max_abs_ay_mps2" in rows_frame(store.rows()).columns


def test_a_report_says_when_rows_are_missing_or_the_sweep_runs(tmp_path: Path) -> None:
    from sumo_lc.cli.report import completeness

    store = SweepStore(tmp_path)
    (tmp_path / "sweep.json").write_text(json.dumps({"n_jobs": 40}))
    assert completeness(store, 40) == ""
    assert completeness(store, 10) == ("10 of its 40 jobs have a row (30 missing: rerun the "
                                       "sweep command to finish it)")
    with store.locked(["sumo-lc", "sweep"]):
        assert completeness(store, 40) == "the sweep is still running in this folder"
    assert completeness(store, 40) == ""
