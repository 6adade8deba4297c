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
