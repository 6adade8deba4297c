"""``report.html`` in a real headless browser: it loads without console errors, fetches
nothing from the network, and every embedded plot renders.

Chromium from the system packages (Debian: ``apt-get install chromium``), driven by
Playwright (``pip install playwright``; its own browser download is not needed). Skipped,
saying why, where either is missing.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.report.output import REPORT_HTML, write_report
from sumo_lc.report.tables import build_report

pytestmark = pytest.mark.slow  # a headless browser: pytest -m slow

FLOW = "traffic.flow_lane1_vph"
BROWSER_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
CANDIDATES = ("/usr/bin/chromium", "/usr/lib/chromium/chromium", "chromium",
              "chromium-browser", "google-chrome")


def _browser() -> str | None:
    for name in CANDIDATES:
        found = shutil.which(name) if "/" not in name else (name if Path(name).is_file()
                                                            else None)
        if found:
            return found
    return None


def _runs() -> pd.DataFrame:
    rows = []
    for flow in (0, 600, 1200):
        for controller, ttc in (("bezier-variable", 1.0), ("quintic", 1.8)):
            for seed in range(3):
                rows.append({
                    "job_id": f"{flow}-{controller}-{seed}", "scenario": "traffic_dense",
                    "grid_id": f"{FLOW}={flow}", FLOW: flow, "controller": controller,
                    "seed": seed, "status": RowStatus.OK.value,
                    "outcome": (Outcome.COLLISION if seed == 2 and flow == 1200
                                else Outcome.COMPLETED).value,
                    "error": "", "world": "sublane-sl2015",
                    "min_ttc_leader_s": ttc + 0.2 * seed + flow / 2000,
                    "max_abs_ay_mps2": 1.5 + 0.1 * seed,
                    "lane_change_duration_s": 3.0 + 0.2 * seed, "job_wall_time_s": 1.0})
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def page_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    report = build_report(_runs(), seed=3, n_resamples=200)
    written = write_report(report, out, title="Sweep report: <test> & co",
                           description=["Three flows, two controllers."],
                           command_lines=["sumo-lc sweep --scenario traffic_dense --seeds 0-2"],
                           scenarios={"traffic_dense__flow=0": "[traffic]\nflow_lane1_vph = 0\n"})
    assert out / REPORT_HTML in written
    return out / REPORT_HTML


def test_the_page_is_self_contained(page_file):
    text = page_file.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert "http://" not in text and "https://" not in text and "<script" not in text
    assert text.count('<img src="data:image/png;base64,') == 4
    assert "Sweep report: &lt;test&gt; &amp; co" in text  # escaped
    for part in ("Per scenario, grid point and controller", "Paired differences",
                 "95 % interval", "min TTC to the leader [s]", "sumo-lc sweep --scenario",
                 "<details><summary>traffic_dense__flow=0</summary>", "flow_lane1_vph = 0"):
        assert part in text, part


def test_the_page_renders_in_a_headless_browser(page_file, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="Playwright is not installed (pip install playwright)")
    executable = _browser()
    if executable is None:
        pytest.skip("no Chromium installed (apt-get install chromium); tried "
                    + ", ".join(CANDIDATES))
    outside: list[str] = []
    errors: list[str] = []
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=executable, headless=True,
            args=BROWSER_FLAGS, viewport={"width": 1200, "height": 900})
        try:
            page = context.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: outside.append(r.url)
                    if not r.url.startswith(("file:", "data:")) else None)
            page.goto(page_file.as_uri(), wait_until="load")
            widths = page.evaluate("Array.from(document.images).map(i => i.complete ? "
                                   "i.naturalWidth : 0)")
            tables = page.evaluate("document.querySelectorAll('table').length")
            title = page.title()
        finally:
            context.close()
    assert not errors, errors
    assert not outside, outside
    assert len(widths) == 4 and all(w > 0 for w in widths), widths
    assert tables == 2
    assert title == "Sweep report: <test> & co"
