"""The one table of labels and units (sumo_lc.kpi.labels) covers every KPI, every timeseries
column and every scenario key, so that no figure needs to write its own."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.config.fields import spec_of
from sumo_lc.config.sections import SECTIONS
from sumo_lc.control.tracking import TIMESERIES_COLUMNS
from sumo_lc.kpi import labels
from sumo_lc.kpi.run import RunKpis

SUFFIX_UNITS = {"_mps3": "m/s^3", "_mps2": "m/s^2", "_mps": "m/s", "_s": "s", "_m": "m"}


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(RunKpis)])
def test_every_run_kpi_has_a_label_and_a_unit(name):
    assert name in labels.KPIS, f"RunKpis.{name} has no entry in sumo_lc.kpi.labels.KPIS"
    q = labels.quantity(name)
    assert q.label.strip()
    suffix = next((s for s in SUFFIX_UNITS if name.endswith(s)), None)
    if suffix is not None:  # the unit agrees with the name's SI suffix
        assert q.unit == SUFFIX_UNITS[suffix], name


def test_no_label_for_a_kpi_that_is_gone():
    names = {f.name for f in dataclasses.fields(RunKpis)}
    assert set(labels.KPIS) == names


def test_every_timeseries_column_has_a_label(short_runs):
    columns = set(pd.read_csv(short_runs["dense"] / "timeseries.csv", nrows=1).columns)
    assert set(TIMESERIES_COLUMNS) <= columns
    missing = sorted(c for c in columns if c not in labels.TIMESERIES)
    assert not missing, f"timeseries columns without a label: {missing}"
    assert set(labels.TIMESERIES) == columns  # and none for a column that is gone


def test_scenario_keys_take_unit_and_doc_from_their_declaration():
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            spec = spec_of(f)
            key = f"{section}.{f.name}"
            assert labels.is_known(key)
            if spec is not None:
                assert labels.unit(key) == spec.unit
                assert labels.doc(key) == " ".join(spec.doc.split())
    assert labels.axis_label("traffic.flow_lane1_vph") == "traffic.flow_lane1_vph [veh/h]"
    assert labels.axis_label("leader.gap") == "leader.gap [m]"


def test_axis_labels():
    assert labels.axis_label("min_ttc_leader_s") == "min TTC to the leader [s]"
    assert labels.axis_label("collision_rate") == "collision rate [-]"
    assert labels.axis_label("controller") == "controller"  # text: no unit
    assert re.fullmatch(r".+ \[m/s\^2\]", labels.axis_label("max_abs_ay_r79_mps2"))
    # a column the table does not know: itself, with the unit its suffix says
    assert not labels.is_known("some_new_thing_s")
    assert labels.axis_label("some_new_thing_s") == "some_new_thing_s [s]"


def test_docs_columns_page_is_the_generated_table():
    """Regenerate with ``python -c "from sumo_lc.kpi.labels import columns_page;
    print(columns_page(), end='')" > docs/generated/columns.md``."""
    page = Path(__file__).resolve().parents[2] / "docs" / "generated" / "columns.md"
    text = page.read_text(encoding="utf-8")
    assert text == labels.columns_page()
    for name in [*labels.KPIS, *labels.TIMESERIES]:
        assert f"| `{name}` |" in text
